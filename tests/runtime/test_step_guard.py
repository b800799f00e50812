"""The shared public step (codegen/templates/_step_guard.c.j2): statuses the caller can see.

For every strategy: windows that conflict (-7, the command keeping position and torque),
runtime limits that empty the hard bounds (-4), negative stiffness or gains (-5), NULL
arguments (-6). The post-check's own branches (-8 clipping, -3, -2, the fallback) are driven
directly: a harness includes the generated C file and calls its static ``guard_output`` with
outputs no strategy produces on purpose. The codes agree across the header, the manifest and
the README.
"""

from __future__ import annotations

import ctypes
import re

import numpy as np
import pytest

from taskdsl.codegen.build import CFLAGS, compiler, daqp_library, run_compiler
from tests.conftest import ROOT
from tests.runtime.nan_fuzz import fuzz_specs, start_of

SPECS = fuzz_specs()
STRATEGIES = sorted(SPECS)
STATUS = {
    "ACCELERATION_LIMIT_BROKEN": -7,
    "INVALID_LIMITS": -4,
    "NEGATIVE_GAIN": -5,
    "NULL_ARGUMENT": -6,
    "CLIPPED_TO_JOINT_BOUNDS": -8,
    "NONFINITE_COMMAND": -3,
    "NONFINITE_TASK_DATA": -2,
}


def at_rest(strategy, compiled):
    controller, _ = compiled(SPECS[strategy])
    q = start_of(SPECS[strategy])
    controller.params = controller.initial_parameters(q, controller.default_parameters())
    controller.qdot_prev = np.zeros(controller.n)
    return controller, q


def assert_fallback(result) -> None:
    np.testing.assert_array_equal(result.qdot_v, np.clip(0.0, result.joint_velocity_lower, result.joint_velocity_upper))


# -- the codes, one list in three places -------------------------------------------------------------


def header_codes(controller) -> dict[str, int]:
    """The status codes the header names in its X-macro, each checked against its own #define
    (the header also defines sizes and parameter offsets, which are not status codes)."""
    prefix = controller.manifest["prefix"].upper()
    header = (controller.folder / f"{controller.manifest['prefix']}.h").read_text()
    (table,) = re.findall(rf"#define {prefix}_STATUS_CODES\(X\) (.*)\n", header)
    codes = {name: int(value) for name, value in re.findall(r"X\(([A-Z_]+), \(?(-?\d+)\)?\)", table)}
    defined = dict(re.findall(rf"#define {prefix}_([A-Z_]+) \(?(-?\d+)\)?\n", header))
    assert all(int(defined[name]) == value for name, value in codes.items())
    return codes


def test_status_codes_agree_in_header_manifest_and_readme(compiled):
    controller, _ = compiled(SPECS["cascade"])
    codes = header_codes(controller)
    assert set(codes.values()) == {int(k) for k in controller.manifest["status_codes"] if k != "k>0"}
    assert all(codes[name] == value for name, value in STATUS.items())
    readme = (ROOT / "README.md").read_text()
    section = readme[readme.index("## Safety and failure behaviour") :]
    section = section[: section.index("\n## ", 1)]
    assert {int(v) for v in re.findall(r"^\| (-?\d+) \|", section, re.M)} == set(codes.values())


# -- hard limits are hard, and a broken one is never "ok" ---------------------------------------------


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_conflicting_windows_keep_position_and_torque_and_say_so(strategy, compiled):
    """qdot_prev far above the velocity limit: [qdot_prev -+ a_max T] misses the velocity window."""
    controller, q = at_rest(strategy, compiled)
    velocity = controller.parameter("limits.velocity").ravel()
    a_step = controller.parameter("limits.acceleration").ravel() * controller.period
    qdot_prev = 3.0 * velocity + 1.0
    controller.qdot_prev = qdot_prev
    result = controller.step(q, q)
    assert result.status == STATUS["ACCELERATION_LIMIT_BROKEN"]
    # The bounds collapse to the edge of the velocity window nearest to the acceleration window,
    # and the command is that point (kept, not the fallback).
    np.testing.assert_array_equal(result.joint_velocity_lower, result.joint_velocity_upper)
    np.testing.assert_allclose(result.qdot_v, velocity, rtol=1e-12)
    assert np.all(np.abs(result.qdot_v - qdot_prev) > a_step)


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_windows_that_meet_give_ok(strategy, compiled):
    controller, q = at_rest(strategy, compiled)
    result = controller.step(q, q)
    assert result.status == 0, result.level_status
    a_step = controller.parameter("limits.acceleration").ravel() * controller.period
    assert np.all(np.abs(result.qdot_v) <= a_step * (1 + 1e-9))


EMPTY_BOUNDS = {
    "negative_velocity": ("limits.velocity", -0.1),
    "negative_acceleration": ("limits.acceleration", -1.0),
    "negative_torque": ("limits.torque", -1.0),
    "position_lower_above_upper": ("limits.position_lower", 3.5),
}


@pytest.mark.parametrize("case", sorted(EMPTY_BOUNDS))
@pytest.mark.parametrize("strategy", STRATEGIES)
def test_runtime_limits_that_empty_the_hard_bounds_are_flagged(strategy, case, compiled):
    controller, q = at_rest(strategy, compiled)
    name, value = EMPTY_BOUNDS[case]
    block = controller.parameter(name).ravel().copy()
    block[1] = value  # one joint is enough
    controller.set_parameter(name, block)
    if case == "position_lower_above_upper":
        upper = controller.parameter("limits.position_upper").ravel().copy()
        upper[1] = 3.0
        controller.set_parameter("limits.position_upper", upper)
    result = controller.step(q, q)
    assert result.status == STATUS["INVALID_LIMITS"]
    assert_fallback(result)


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_negative_stiffness_or_gain_is_flagged(strategy, compiled):
    controller, q = at_rest(strategy, compiled)
    good = controller.params.copy()
    stiffness = controller.parameter("controller.stiffness").ravel().copy()
    stiffness[0] = -200.0
    controller.set_parameter("controller.stiffness", stiffness)
    result = controller.step(q, q)
    assert result.status == STATUS["NEGATIVE_GAIN"]
    assert_fallback(result)
    for parameter in controller.manifest["parameters"]:
        if parameter["name"].endswith(".gain"):
            controller.params = good
            gain = controller.parameter(parameter["name"]).copy()
            gain[-1, -1] = -abs(gain[-1, -1]) - 1.0
            controller.set_parameter(parameter["name"], gain)
            result = controller.step(q, q)
            assert result.status == STATUS["NEGATIVE_GAIN"], parameter["name"]
            assert_fallback(result)
    controller.params = good
    assert controller.step(q, q).status == 0


# -- NULL arguments ---------------------------------------------------------------------------------

STEP = ctypes.CFUNCTYPE(ctypes.c_int, *[ctypes.c_void_p] * 6)


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_null_arguments_return_a_status_instead_of_crashing(strategy, compiled):
    controller, q = at_rest(strategy, compiled)
    native = controller.native
    step = STEP(native.function)
    q = np.ascontiguousarray(q)
    out = type(controller._out)()
    arguments = [native.workspace, q.ctypes.data, q.ctypes.data, native.qdot_prev, native.params, ctypes.addressof(out)]
    assert step(*arguments) == 0
    for index in range(6):
        ctypes.memset(ctypes.addressof(out), 0xFF, ctypes.sizeof(out))
        given = list(arguments)
        given[index] = None
        assert step(*given) == STATUS["NULL_ARGUMENT"], index
        if index < 5:  # out was given: zero, with the status
            assert out.status == STATUS["NULL_ARGUMENT"] and all(v == 0.0 for v in out.qdot_v)
    assert controller._step_call(None) == STATUS["NULL_ARGUMENT"]


# -- the post-check's branches, driven directly ---------------------------------------------------------

HARNESS = """#include "{prefix}.c"
/* The post-check alone, for tests: a strategy's status and output in, the checked ones out. */
int guard_under_test(int status, const double *qdot_prev, const double *p, {prefix}_output *out) {{
    return guard_output(status, qdot_prev, p, out);
}}
"""


@pytest.fixture(scope="module")
def guard(compiled, tmp_path_factory):
    """(controller, guard_output(status, qdot_prev, out) -> status) for the cascade's C file."""
    controller, _ = compiled(SPECS["cascade"])
    prefix = controller.manifest["prefix"]
    work = tmp_path_factory.mktemp("guard")
    (work / "guard_harness.c").write_text(HARNESS.format(prefix=prefix))
    folder = controller.folder
    run_compiler(
        [
            compiler(),
            *CFLAGS,
            "-shared",
            "-I",
            str(folder),
            "-I",
            str(folder / "daqp" / "include"),
            "-o",
            "guard.so",
            "guard_harness.c",
            str(folder / f"{prefix}_problem.c"),
            str(daqp_library()),
            "-lm",
        ],
        work,
    )
    library = ctypes.CDLL(str(work / "guard.so"))
    function = library.guard_under_test
    function.argtypes = [ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
    q = start_of(SPECS["cascade"])
    params = controller.initial_parameters(q, controller.default_parameters())

    def run(status, out, qdot_prev):
        qdot_prev = np.ascontiguousarray(qdot_prev, dtype=float)
        return function(status, qdot_prev.ctypes.data, params.ctypes.data, ctypes.addressof(out))

    return controller, run


def solved_output(controller, lower=-1.0, upper=1.0, qdot=0.01):
    out = type(controller._out)()
    for j in range(controller.n):
        out.qdot_lower[j], out.qdot_upper[j], out.qdot_v[j] = lower, upper, qdot
    return out


def test_command_outside_the_joint_bounds_is_clipped_and_flagged(guard):
    controller, run = guard
    out = solved_output(controller)
    out.qdot_v[2] = 1.0 + 1e-3
    assert run(0, out, np.full(controller.n, 0.01)) == STATUS["CLIPPED_TO_JOINT_BOUNDS"]
    assert out.qdot_v[2] == 1.0 and out.status == STATUS["CLIPPED_TO_JOINT_BOUNDS"]
    out = solved_output(controller)
    out.qdot_v[2] = -1.0 - 1e-9  # round-off of a solver: clipped silently
    qdot_prev = np.full(controller.n, 0.01)
    qdot_prev[2] = -1.0
    assert run(0, out, qdot_prev) == 0
    assert out.qdot_v[2] == -1.0


def test_acceleration_window_broken_inside_the_bounds_is_flagged(guard):
    controller, run = guard
    out = solved_output(controller, qdot=0.5)
    assert run(0, out, np.zeros(controller.n)) == STATUS["ACCELERATION_LIMIT_BROKEN"]
    assert all(v == 0.5 for v in out.qdot_v)  # the command is kept


def test_non_finite_command_or_data_become_the_fallback(guard):
    controller, run = guard
    out = solved_output(controller, lower=0.2, upper=0.4, qdot=0.3)
    out.qdot_v[0] = float("nan")
    assert run(0, out, np.full(controller.n, 0.3)) == STATUS["NONFINITE_COMMAND"]
    assert all(v == 0.2 for v in out.qdot_v)  # zero clipped to [0.2, 0.4]
    out = solved_output(controller, qdot=0.01)
    out.sigma[0], out.slack[1] = float("inf"), float("nan")
    assert run(0, out, np.full(controller.n, 0.01)) == STATUS["NONFINITE_TASK_DATA"]
    assert out.sigma[0] == 0.0 and out.slack[1] == 0.0 and all(v == 0.0 for v in out.qdot_v)


def test_a_failed_level_gets_the_fallback_whatever_the_strategy_left(guard):
    controller, run = guard
    out = solved_output(controller, lower=-0.4, upper=-0.1, qdot=0.7)
    assert run(2, out, np.zeros(controller.n)) == 2
    assert all(v == -0.1 for v in out.qdot_v)
