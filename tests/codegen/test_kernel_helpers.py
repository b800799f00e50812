"""CasADi's scalar helpers in the generated kernel: static, with fmax/fmin written out inline
and sin/cos inline (taskdsl.codegen.emit.inline_casadi_helpers), its bodies without NULL tests
(taskdsl.codegen.emit.unchecked_kernels), and the kernel's results unchanged by either; its
sin and cos of the configurations read from inputs (taskdsl.levels.hierarchy.trig_as_inputs).

Each test compiles the kernel as CasADi writes it and as taskdsl emits it, with the library's
flags, and compares their outputs on the same inputs: bit for bit on x86-64 (where the
inline min/max are glibc's results exactly, signed zeros included), as values (NaN equal to
NaN, -0 to +0) elsewhere, where C99 leaves the sign of a zero min/max open. The emitted kernel
is built with libm's sin and cos for those comparisons (-DTASKDSL_LIBM_TRIG); its own are held
to an ulp of libm's, and the Table II kernel with them to round-off of CasADi's.
"""

from __future__ import annotations

import ctypes
import platform
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from taskdsl import pipeline
from taskdsl.codegen.build import CFLAGS, compiler
from taskdsl.codegen.emit import _renamed, c_prefix, inline_casadi_helpers, kernel_work_size, unchecked_kernels
from taskdsl.levels.hierarchy import KERNEL_INPUTS
from taskdsl.spec.load import loads_spec
from tests.conftest import SPECS

TABLE2 = SPECS / "table2_point_to_point.yaml"
DBL_MAX = sys.float_info.max
SPECIAL = [0.0, -0.0, 1.0, -1.0, 5e-324, -5e-324, 1e-300, 1e20, -1e20, 1e30, -1e30, 1e300, -1e300, DBL_MAX, -DBL_MAX]
NON_FINITE = [np.inf, -np.inf, np.nan, -np.nan]


class Kernel:
    """A CasADi-generated function compiled into a shared library and called through ctypes."""

    def __init__(
        self, function: ca.Function, source: str, folder: Path, work: int | None = None, defines: tuple[str, ...] = ()
    ) -> None:
        folder.mkdir(parents=True)
        (folder / "kernel.c").write_text(source)
        library = folder / "kernel.so"
        subprocess.run(
            [compiler(), *CFLAGS, *defines, "-shared", str(folder / "kernel.c"), "-o", str(library), "-lm"],
            check=True,
            capture_output=True,
        )
        self.library = ctypes.CDLL(str(library))
        self._call = getattr(self.library, function.name())
        self._function = function
        self._work = function.sz_w() if work is None else work

    def __call__(self, inputs: list[np.ndarray | None], skipped: frozenset[int] = frozenset()) -> list[np.ndarray]:
        """The outputs at ``inputs`` (None: a NULL argument); ``skipped`` outputs get a NULL
        result pointer and come back as they went in (all 7.0)."""
        f = self._function
        inputs = [None if x is None else np.ascontiguousarray(x, dtype=float) for x in inputs]
        outputs = [np.full(f.nnz_out(i), 7.0) for i in range(f.n_out())]
        double_p = ctypes.POINTER(ctypes.c_double)
        pointer = lambda x: double_p() if x is None else x.ctypes.data_as(double_p)  # noqa: E731
        arg = (double_p * max(f.sz_arg(), 1))(*[pointer(x) for x in inputs])
        res = (double_p * max(f.sz_res(), 1))(*[pointer(None if i in skipped else y) for i, y in enumerate(outputs)])
        iw = (ctypes.c_longlong * max(f.sz_iw(), 1))()
        w = (ctypes.c_double * max(self._work, 1))()
        assert self._call(arg, res, iw, w, 0) == 0
        return outputs


def generated(function: ca.Function) -> str:
    generator = ca.CodeGenerator(f"{function.name()}.c")
    generator.add(function)
    return generator.dump()


def assert_same_results(expected: list[np.ndarray], actual: list[np.ndarray]) -> None:
    """Equal values, NaN where NaN; on x86-64 the same bits too (but a NaN's sign and payload:
    which operand's NaN an operation passes on is open, and the compiler may swap the
    operands of a product)."""
    for want, got in zip(expected, actual, strict=True):
        np.testing.assert_array_equal(got, want)
        if platform.machine() in ("x86_64", "AMD64"):
            numbers = ~np.isnan(want)
            np.testing.assert_array_equal(got[numbers].view(np.uint64), want[numbers].view(np.uint64))


def both_kernels(function: ca.Function, folder: Path, libm_trig: bool = True) -> tuple[Kernel, Kernel, str]:
    """CasADi's kernel and the emitted one (with libm's sin and cos unless ``libm_trig`` is False)."""
    source = generated(function)
    emitted = unchecked_kernels(inline_casadi_helpers(source, f"{function.name()}_sincos"), [function])  # as emitted
    work = kernel_work_size(function)
    defines = ("-DTASKDSL_LIBM_TRIG",) if libm_trig else ()
    return (
        Kernel(function, source, folder / "casadi"),
        Kernel(function, emitted, folder / "emitted", work, defines),
        emitted,
    )


def ulps_apart(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """How many doubles lie between a and b (0 where equal, -0 and +0 included)."""

    def ordered(x: np.ndarray) -> np.ndarray:
        bits = x.view(np.int64)
        return np.where(bits < 0, np.int64(-(2**63)) - bits, bits)

    return np.abs(ordered(a) - ordered(b))


def test_inline_sin_cos_are_within_an_ulp_of_libm(tmp_path):
    """The emitted sin and cos against libm's (CasADi's kernel calls them) on angles across the
    reduced range, near multiples of pi/2, tiny and huge ones (libm's there), and non-finite."""
    x = ca.SX.sym("x")
    function = ca.Function("trig", [x], [ca.sin(x), ca.cos(x), ca.sin(3 * x) * ca.cos(x)], {"cse": True})
    casadi_kernel, emitted_kernel, source = both_kernels(function, tmp_path, libm_trig=False)
    assert "=sin(" not in source and "=cos(" not in source and "td_sin(" in source
    rng = np.random.default_rng(3)
    multiples = np.arange(-4000, 4001) * (np.pi / 2)
    angles = np.concatenate(
        [
            rng.uniform(-4 * np.pi, 4 * np.pi, 20000),
            rng.uniform(-8e5, 8e5, 5000),
            np.nextafter(multiples, np.inf),
            multiples,
            np.nextafter(multiples, -np.inf),
            np.sign(rng.normal(size=2000)) * 10.0 ** rng.uniform(-320, 5.9, 2000),
            [0.0, -0.0, 5e-324, -5e-324, 823549.66458264, -823549.66458264, 823549.6645827, 1e6, -1e300, DBL_MAX],
        ]
    )
    worst = 0
    scalar = np.empty((angles.size, 2))  # the emitted sin and cos of each angle, one call each
    for i, a in enumerate(angles):
        want, got = casadi_kernel([np.array([a])]), emitted_kernel([np.array([a])])
        scalar[i] = got[0][0], got[1][0]
        apart = max(int(ulps_apart(w, g).max()) for w, g in zip(want[:2], got[:2], strict=True))
        worst = max(worst, apart)
        assert apart <= 1, (a, want, got)
        if a == 0.0 or abs(a) >= 823549.6645827:  # the sign of zero, and libm's own results beyond the range
            assert_same_results(want[:2], got[:2])
        np.testing.assert_allclose(got[2], want[2], rtol=1e-15, atol=1e-15)
    assert worst == 1  # not libm's own by accident: the inline functions were compiled and called
    for a in NON_FINITE:
        assert all(np.isnan(y).all() for y in emitted_kernel([np.array([a])]))

    # The exported loop (vectorized) gives each angle's scalar results, bit for bit, at every
    # length and position in the array, libm's beyond the range among the others included.
    sincos = emitted_kernel.library.trig_sincos
    double_p = ctypes.POINTER(ctypes.c_double)
    sincos.argtypes = [double_p, double_p, double_p, ctypes.c_int]
    order = rng.permutation(angles.size)
    start = 0
    for length in [*range(1, 18), 1000, 4096]:
        chosen = order[start : start + length] if start + length <= order.size else order[:length]
        start += length
        x = np.ascontiguousarray(angles[chosen])
        s, c = np.full(length, 7.0), np.full(length, 7.0)
        sincos(*(a.ctypes.data_as(double_p) for a in (x, s, c)), length)
        np.testing.assert_array_equal(s.view(np.uint64), scalar[chosen, 0].view(np.uint64))
        np.testing.assert_array_equal(c.view(np.uint64), scalar[chosen, 1].view(np.uint64))


def test_inline_min_max_give_libm_results_on_every_input(tmp_path):
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    function = ca.Function(
        "min_max",
        [x, y],
        [ca.fmax(x, y), ca.fmin(x, y), ca.fmax(x, 0), ca.fmin(x, 1e15), ca.fmin(ca.fmax(x, -1e20), y), x * x],
        {"cse": True},
    )
    casadi_kernel, emitted_kernel, source = both_kernels(function, tmp_path)
    assert "return fmax(x, y)" not in source and "return fmin(x, y)" not in source
    assert "static casadi_real casadi_fmax(" in source and "static casadi_real casadi_sq(" in source
    values = [*SPECIAL, *NON_FINITE, *np.random.default_rng(0).normal(size=20)]
    for a in values:
        for b in values:
            inputs = [np.array([a]), np.array([b])]
            assert_same_results(casadi_kernel(inputs), emitted_kernel(inputs))


@pytest.fixture(scope="module")
def table2_problem() -> tuple[ca.Function, np.ndarray]:
    spec = pipeline.load(TABLE2)
    robot, kinematics = pipeline.bind(spec)
    hierarchy = pipeline.lower(spec, robot, kinematics)
    # Under the C name emit_sources gives its kernel (hierarchy.kernel: these outputs but the joint
    # bounds, which the C computes itself); the joint bounds add fmax, fmin and floor to test.
    named = _renamed(hierarchy.problem, f"{c_prefix(hierarchy.name)}_problem")
    return named, hierarchy.parameters.defaults()


def test_table2_kernel_gives_the_same_results_with_inline_helpers(table2_problem, tmp_path):
    """Random and hostile states (huge, tiny, signed zeros, the unbounded threshold; a few
    non-finite) through the Table II kernel: joint bounds, task bounds, rho unchanged."""
    problem, defaults = table2_problem
    casadi_kernel, emitted_kernel, source = both_kernels(problem, tmp_path)
    assert "casadi_fmax(" in source and "return fmax(x, y)" not in source
    rng = np.random.default_rng(1)
    sizes = [problem.nnz_in(i) for i in range(problem.n_in())]
    for trial in range(600):
        inputs = [rng.uniform(-3, 3, size) for size in sizes[:-1]]
        inputs.append(defaults * rng.choice([1.0, 0.5, 2.0, -1.0, 0.0], defaults.size))
        hostile = SPECIAL + (NON_FINITE if trial % 10 == 0 else [])
        for x in inputs:
            mask = rng.random(x.size) < 0.15
            x[mask] = rng.choice(hostile, int(mask.sum()))
        assert_same_results(casadi_kernel(inputs), emitted_kernel(inputs))


def test_table2_kernel_with_inline_sin_cos_is_casadis_to_round_off(table2_problem, tmp_path):
    """The kernel as shipped (its own sin and cos) against CasADi's on random states in and
    beyond the joint ranges: the same to round-off, every output (relative to the output's
    largest entry; near singular configurations amplify an ulp of an angle ~1e4 times)."""
    problem, defaults = table2_problem
    casadi_kernel, emitted_kernel, _ = both_kernels(problem, tmp_path, libm_trig=False)
    rng = np.random.default_rng(4)
    sizes = [problem.nnz_in(i) for i in range(problem.n_in())]
    differ = 0
    for _ in range(300):
        inputs = [rng.uniform(-7, 7, size) for size in sizes[:-1]] + [defaults.copy()]
        want, got = casadi_kernel(inputs), emitted_kernel(inputs)
        for w, g in zip(want, got, strict=True):
            scale = 1.0 + np.abs(w).max()
            np.testing.assert_allclose(g, w, rtol=0, atol=1e-10 * scale)
            differ += int((w != g).any())
    assert differ > 0  # the inline sin and cos were the ones compiled


def test_table2_kernel_keeps_casadis_null_convention(table2_problem, tmp_path):
    """The emitted bodies read and write without NULL tests; their entry still reads a NULL
    argument as zeros and leaves a NULL result unwritten, as CasADi's kernel does."""
    problem, defaults = table2_problem
    casadi_kernel, emitted_kernel, source = both_kernels(problem, tmp_path)
    start = source.index("static int casadi_f0(")
    body = source[start : source.index("CASADI_SYMBOL_EXPORT int", start)]
    assert "arg[3][0]" in body and "? arg" not in body and "!=0)" not in body
    rng = np.random.default_rng(2)
    sizes = [problem.nnz_in(i) for i in range(problem.n_in())]
    for _ in range(40):
        inputs: list[np.ndarray | None] = [rng.uniform(-3, 3, size) for size in sizes[:-1]] + [defaults.copy()]
        for i in rng.choice(len(inputs), rng.integers(1, len(inputs)), replace=False):
            inputs[i] = None
        outputs = problem.n_out()
        skipped = frozenset(int(i) for i in rng.choice(outputs, rng.integers(1, outputs), replace=False))
        expected, actual = casadi_kernel(inputs, skipped), emitted_kernel(inputs, skipped)
        assert_same_results(expected, actual)
        assert all((actual[i] == 7.0).all() for i in skipped)


def test_compile_output_kernel_has_its_helpers_inline(tmp_path):
    folder = tmp_path / "table2"
    pipeline.compile(TABLE2, folder)
    prefix = c_prefix(pipeline.load(TABLE2).name)
    source = (folder / f"{prefix}_problem.c").read_text()
    for name in ("sq", "fmax", "fmin"):
        assert f"\nstatic casadi_real casadi_{name}(" in source, name
    assert "\ncasadi_real casadi_" not in source  # no helper left global (called out of line under -fPIC)
    assert "return fmax(" not in source and "return fmin(" not in source  # no libm call
    assert "=sin(" not in source and "=cos(" not in source
    # The kernel's sin and cos of the configurations come in from the C's one loop, exported and
    # declared (the initial function, of q0 only, keeps its own).
    start = source.index(f"/* {prefix}_problem:(")
    kernel = source[start : source.index("CASADI_SYMBOL_EXPORT", start)]
    assert "=td_sin(" not in kernel and "=td_cos(" not in kernel and "=td_sin(" in source[start:]
    assert f"void {prefix}_problem_sincos(const double *x, double *s, double *c, int m) {{" in source
    header = (folder / f"{prefix}_problem.h").read_text()
    assert f"void {prefix}_problem_sincos(const double *x, double *s, double *c, int m);" in header
    core = (folder / f"{prefix}.c").read_text()
    assert f"{prefix}_problem_sincos(q, d->sin_q_q_v, d->cos_q_q_v, NQ);" in core
    assert f"{prefix}_problem_sincos(q_v, d->sin_q_q_v + NQ, d->cos_q_q_v + NQ, NQ);" in core


def _instructions(function: ca.Function, ops: tuple[int, ...]) -> int:
    return sum(function.instruction_id(k) in ops for k in range(function.n_instructions()))


# An expression task whose sin is of an expression (stays in the kernel) and one of a joint (read off).
TRIG_TASKS = """taskdsl: 1
name: trig_tasks
robot: lwr4
tasks:
  - {name: wave, priority: 1, type: expression, expr: "sin(2 * joint2 + 0.5) - cos(joint4)", min: -0.2, max: 0.3}
  - {name: posture, priority: 2, type: joint_position, target: 0, gain: 1}
"""


@pytest.mark.parametrize(
    ("source", "problem_trig", "kernel_trig"),
    # Table II: sin and cos of 13 of the 14 angles; the wave: sin(2 joint2 + 0.5), its derivative
    # cos(2 joint2 + 0.5), cos(joint4), its derivative -sin(joint4).
    [(TABLE2, 26, 0), (TRIG_TASKS, 4, 2)],
    ids=["table2", "expression"],
)
def test_kernel_reads_the_sin_and_cos_of_its_configurations_from_its_inputs(source, problem_trig, kernel_trig):
    """hierarchy.kernel: the problem's instructions replayed with sin and cos of q and q_v entries
    read from its sin/cos inputs, the others kept; the same results as the problem, bit for bit."""
    spec = pipeline.load(source) if isinstance(source, Path) else loads_spec(source, "<t>")
    robot, kinematics = pipeline.bind(spec)
    hierarchy = pipeline.lower(spec, robot, kinematics)
    kernel, problem = hierarchy.kernel, hierarchy.problem
    assert kernel.name_in() == list(KERNEL_INPUTS)
    trig = (ca.OP_SIN, ca.OP_COS)
    assert (_instructions(problem, trig), _instructions(kernel, trig)) == (problem_trig, kernel_trig)
    rng = np.random.default_rng(5)
    n, defaults = hierarchy.n, hierarchy.parameters.defaults()
    for _ in range(200):
        q, q_v = rng.uniform(-7, 7, n), rng.uniform(-7, 7, n)
        inputs = [q, q_v, rng.uniform(-2, 2, n), defaults]
        angles = np.concatenate([q, q_v])
        got = kernel(*inputs, np.sin(angles), np.cos(angles))
        want = problem(*inputs)
        for i, name in enumerate(kernel.name_out()):
            if name in problem.name_out():
                expected = np.array(want[problem.name_out().index(name)])
                np.testing.assert_array_equal(np.array(got[i]).view(np.uint64), expected.view(np.uint64))
