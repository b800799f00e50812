"""strategy: reverse_priority on the planar 6R simulations of Flacco & De Luca (Sec. V).

Rollouts are kinematic (q = q_v, T = 1 ms, the specs' rate). The end-effector target moves
along the paper's rest-to-rest paths (eq. 25, T_AB = 2 s) through the runtime parameters
reach.min = reach.max = X(t), with reach.gain = K_P I = 10 I (eq. 26 without the feed-forward
v(t): the taskdsl task velocity is Lambda (target - sigma)).

Continuity measure: the largest per-step change of the command over a rollout,
max_k ||qdot_k - qdot_{k-1}||_inf in rad/s per 1 ms step.
"""

from __future__ import annotations

import ctypes
import dataclasses

import numpy as np
import pytest

from taskdsl import pipeline
from taskdsl.errors import SpecError
from taskdsl.runtime.reference_rp import ReversePriorityReference, quintic
from taskdsl.spec import dump_spec, loads_spec
from tests.conftest import SPECS

SIM1 = SPECS / "rp_planar6r_sim1.yaml"
SIM2 = SPECS / "rp_planar6r_sim2.yaml"
TABLE2 = SPECS / "table2_point_to_point.yaml"
Q0 = np.deg2rad([0, 0, 0, 0, 10, -30])
KP = 10.0
T_AB = 2.0
_DOUBLE_P = ctypes.POINTER(ctypes.c_double)


@pytest.fixture(scope="module")
def build(tmp_path_factory):
    """build(path, strategy=None) -> (Controller, Hierarchy), compiled once per module."""
    root = tmp_path_factory.mktemp("rp")
    cache: dict = {}

    def get(path, strategy=None):
        key = (str(path), strategy)
        if key not in cache:
            spec = pipeline.load(path)
            if strategy is not None:
                spec = dataclasses.replace(spec, controller=dataclasses.replace(spec.controller, strategy=strategy))
            robot, kinematics = pipeline.bind(spec)
            hierarchy = pipeline.lower(spec, robot, kinematics)
            cache[key] = (pipeline.compile(spec, root / f"{spec.name}_{len(cache)}"), hierarchy)
        return cache[key]

    return get


@dataclasses.dataclass
class Rollout:
    t: np.ndarray
    qdot: np.ndarray  # (steps, n)
    y5: np.ndarray  # Y of the fifth joint
    ee: np.ndarray  # (steps, 2) end effector
    target: np.ndarray  # (steps, 2) X(t)
    h_upper: np.ndarray  # activation of the hard upper bound
    h_lower: np.ndarray  # activation of the soft lower bound

    @property
    def max_jump(self) -> float:
        return float(np.abs(np.diff(self.qdot, axis=0)).max())


def rollout(controller, waypoints, lam: float, blend: float | None = None, settle: float = 1.0) -> Rollout:
    """Follows X_A -> waypoints (T_AB each), then holds the last point for ``settle`` s."""
    c = controller
    c.params = c.default_parameters()
    c.reset(Q0)
    c.set_parameter("reverse_priority.lambda", lam)
    if blend is not None:
        c.set_parameter("reverse_priority.blend", blend)
    c.set_parameter("reach.gain", KP * np.eye(2))
    activation = getattr(c._lib, c.manifest["prefix"] + "_activation")
    h_lo, h_up, hj_lo, hj_up = np.zeros(c.rows), np.zeros(c.rows), np.zeros(c.n), np.zeros(c.n)
    rows = {t["name"]: t["offset"] for t in c.manifest["tasks"]}
    x_a = c.step(Q0, Q0).tasks["reach"].value.copy()
    c.qdot_prev = np.zeros(c.n)
    points = [x_a] + [np.asarray(w, dtype=float) for w in waypoints]
    steps = int(round((T_AB * len(waypoints) + settle) / c.period))
    q = Q0.copy()
    log = {key: [] for key in ("t", "qdot", "y5", "ee", "target", "h_upper", "h_lower")}
    for k in range(steps):
        t = k * c.period
        segment = min(int(t // T_AB), len(waypoints) - 1)
        a, b = points[segment], points[segment + 1]
        target = a + (b - a) * quintic((t - segment * T_AB) / T_AB)
        c.set_parameter("reach.min", target[:, None])
        c.set_parameter("reach.max", target[:, None])
        result = c.step(q, q)
        assert result.status == 0, result.level_status
        activation(
            ctypes.c_void_p(c._workspace),
            h_lo.ctypes.data_as(_DOUBLE_P),
            h_up.ctypes.data_as(_DOUBLE_P),
            hj_lo.ctypes.data_as(_DOUBLE_P),
            hj_up.ctypes.data_as(_DOUBLE_P),
        )
        tasks = result.tasks
        for key, value in (
            ("t", t),
            ("qdot", result.qdot_v),
            ("y5", tasks["y5_upper"].value[0]),
            ("ee", tasks["reach"].value.copy()),
            ("target", target),
            ("h_upper", h_up[rows["y5_upper"]]),
            ("h_lower", h_lo[rows["y5_lower"]]),
        ):
            log[key].append(value)
        q = q + c.period * result.qdot_v
    return Rollout(**{key: np.array(value) for key, value in log.items()})


# -- the paper's simulations ---------------------------------------------------------------
def test_simulation1_both_bounds_hold_and_the_target_is_reached(build):
    controller, _ = build(SIM1)
    run = rollout(controller, [[2.0, -2.0]], lam=0.9)
    assert run.y5.max() <= 0.5 and run.y5.min() >= -0.5  # measured: [-0.431, 0.469]
    assert run.h_upper.max() > 0.5 and run.h_lower.max() > 0.1  # both engaged (Fig. 4); measured 0.81, 0.14
    assert np.linalg.norm(run.ee[-1] - [2.0, -2.0]) < 1e-3


@pytest.mark.parametrize("lam", [0.9, 0.0])
def test_simulation2_hard_bound_never_exceeded_soft_bound_yields(build, lam):
    controller, _ = build(SIM2)
    run = rollout(controller, [[4.0, 3.0], [2.0, -3.0]], lam=lam)
    # Hard upper bound (above the motion task): never exceeded (measured max 0.4981 / 0.4989),
    # so X_B = [4, 3] is not reached (the end effector stops near y = 2.5).
    assert run.y5.max() <= 0.5
    at_b = np.searchsorted(run.t, 2.0)
    assert np.linalg.norm(run.ee[at_b] - [4.0, 3.0]) > 0.4
    assert run.h_upper[at_b] > 0.99
    # Soft lower bound (below the motion task): yields, and X_C = [2, -3] is reached.
    assert run.y5.min() < -0.9
    assert np.linalg.norm(run.ee[-1] - [2.0, -3.0]) < 1e-3


def test_minimum_variation_keeps_the_command_continuous(build):
    """The paper's Fig. 5: blend = false (its scheme); lambda = 0.9 smooths, lambda = 0 jumps."""
    controller, _ = build(SIM1)
    smooth = rollout(controller, [[2.0, -2.0]], lam=0.9, blend=0.0).max_jump
    rough = rollout(controller, [[2.0, -2.0]], lam=0.0, blend=0.0).max_jump
    # measured: 0.27 rad/s per step with lambda = 0.9, 2.68 with lambda = 0 (at the
    # activation of the soft bound, t = 1.38 s)
    assert smooth < 0.35
    assert rough > 2.0 and rough > 5 * smooth


def test_blending_is_continuous_even_without_minimum_variation(build):
    """blend = true (the default): a partly active bound enters the stages above it in
    proportion to h, so even lambda = 0 has no jump (measured 0.098 rad/s per step)."""
    controller, _ = build(SIM1)
    run = rollout(controller, [[2.0, -2.0]], lam=0.0, blend=1.0)
    assert run.max_jump < 0.15
    assert run.y5.max() <= 0.5 and run.y5.min() >= -0.5


# -- the compiled C against the numpy reference --------------------------------------------------
def _random_state(controller, rng):
    n = controller.n
    q = rng.uniform(-1.5, 1.5, n)
    q_v = q + rng.uniform(-0.05, 0.05, n)
    qdot_prev = rng.uniform(-1.0, 1.0, n)
    controller.params = controller.initial_parameters(q)
    controller.set_parameter("reverse_priority.lambda", rng.uniform(0.0, 1.0))
    controller.set_parameter("reverse_priority.blend", float(rng.integers(0, 2)))
    # Bounds of the range tasks around their current value: each side inactive, partly
    # active (inside its buffer) or violated.
    controller.qdot_prev = np.zeros(n)
    now = controller.step(q, q_v).tasks
    for task in controller.manifest["tasks"]:
        if task["name"] + ".activation_buffer" in controller.parameter_names:
            value = now[task["name"]].value
            lower, upper = np.sort(
                [value - rng.uniform(-0.1, 0.2, value.size), value + rng.uniform(-0.1, 0.2, value.size)], axis=0
            )
            controller.set_parameter(task["name"] + ".min", lower[:, None])
            controller.set_parameter(task["name"] + ".max", upper[:, None])
    return q, q_v, qdot_prev, controller.params.copy()


@pytest.mark.parametrize(
    ("path", "strategy", "tolerance"),
    [
        (SIM1, None, 1e-9),
        (SIM2, None, 1e-9),
        # The LWR spec with its contact-force row: that row's Jacobian reaches |A| ~ 6e4, so
        # the Gram matrices are conditioned ~1e9 and C and numpy agree to ~3e-9 (measured).
        (TABLE2, "reverse_priority", 1e-8),
    ],
    ids=["sim1", "sim2", "table2"],
)
def test_compiled_c_matches_the_numpy_reference(build, path, strategy, tolerance):
    controller, hierarchy = build(path, strategy)
    reference = ReversePriorityReference(hierarchy)
    rng = np.random.default_rng(20260501)
    active = 0
    for _ in range(300):
        q, q_v, qdot_prev, params = _random_state(controller, rng)
        controller.qdot_prev = qdot_prev.copy()
        result = controller.step(q, q_v, params)
        expected = reference.solve(q, q_v, qdot_prev, params)
        assert expected.status == 0 and result.status in (0, -7)  # -7: a random qdot_prev the windows cannot meet
        assert result.level_status == expected.level_status
        scale = max(1.0, float(np.abs(expected.qdot_v).max()))
        assert np.abs(result.qdot_v - expected.qdot_v).max() <= tolerance * scale
        np.testing.assert_allclose(result.slack, expected.slack, atol=1e3 * tolerance * scale)
        active += bool(np.any(expected.activation_lower > 0) or np.any(expected.activation_upper > 0))
    assert active > 150  # the states exercise the constraints


# -- interface ---------------------------------------------------------------------------------
def test_level_functions_run_in_any_order(build):
    """level_k returns once levels k..L are done (running lower ones first), so any order works."""
    controller, _ = build(SIM2)
    lib, prefix = controller._lib, controller.manifest["prefix"]
    q, q_v, qdot_prev, params = _random_state(controller, np.random.default_rng(3))
    evaluate = getattr(lib, f"{prefix}_evaluate")
    evaluate.argtypes = [ctypes.c_void_p, _DOUBLE_P, _DOUBLE_P, _DOUBLE_P, _DOUBLE_P]
    levels = [getattr(lib, f"{prefix}_level_{k}") for k in (1, 2, 3)]
    for level in levels:
        level.argtypes = [ctypes.c_void_p]
    workspace = ctypes.c_void_p(controller._workspace)
    for order in ([2, 1, 0], [0, 1, 2], [0]):
        arrays = [np.ascontiguousarray(x, dtype=float) for x in (q, q_v, qdot_prev, params)]
        assert evaluate(workspace, *(x.ctypes.data_as(_DOUBLE_P) for x in arrays)) == 0
        assert all(levels[k](workspace) in (1, 2) for k in order)


def test_non_finite_input_gives_the_safe_fallback_and_no_nan(build):
    controller, _ = build(SIM1)
    controller.reset(Q0)
    q = Q0.copy()
    q[2] = np.nan
    result = controller.step(q, Q0)
    assert result.status == -1 and np.all(np.isfinite(result.qdot_v)) and np.all(result.qdot_v == 0)


def test_shipped_lwr_specs_compile_and_step_with_reverse_priority(build):
    for path in (TABLE2, SPECS / "table3_cup_holding.yaml"):
        controller, hierarchy = build(path, "reverse_priority")
        q0 = np.array([25, -18, 0, 100, 45, 38, -38]) * np.pi / 180
        controller.reset(q0)
        q = q0.copy()
        for _ in range(200):
            result = controller.step(q, q)
            assert result.status == 0 and np.all(np.isfinite(result.qdot_v))
            assert np.all(result.qdot_v <= result.joint_velocity_upper + 1e-12)
            assert np.all(result.qdot_v >= result.joint_velocity_lower - 1e-12)
            q = q + controller.period * result.qdot_v
        assert len(result.level_status) == len(hierarchy.levels)


# -- spec settings -----------------------------------------------------------------------------
SETTINGS = (
    """taskdsl: 1
name: t
controller:
  strategy: reverse_priority
  reverse_priority: {lambda: 0.8, damping: 0.316, threshold: 0.1, """
    """activation_buffer: 5 cm, joint_buffer: 5 deg/s, blend: false}
tasks:
  - {name: a, type: joint_position, target: 0}
"""
)


def test_settings_load_dump_and_become_parameters(build, tmp_path):
    spec = loads_spec(SETTINGS)
    settings = spec.controller.reverse_priority
    assert (settings.lambda_, settings.activation_buffer, settings.blend) == (0.8, 0.05, False)
    assert settings.joint_buffer == pytest.approx(np.deg2rad(5))
    assert loads_spec(dump_spec(spec)) == spec
    path = tmp_path / "t.yaml"
    path.write_text(SETTINGS)
    controller, _ = build(path)
    assert controller.parameter("reverse_priority.lambda")[0, 0] == 0.8
    assert controller.parameter("reverse_priority.blend")[0, 0] == 0.0


@pytest.mark.parametrize(
    ("old", "new", "where", "message"),
    [
        ("lambda: 0.8", "lambda: 1.5", "5:30", "reverse_priority lambda must be in [0, 1]"),
        ("threshold: 0.1", "threshold: 0", "5:62", "reverse_priority threshold (epsilon) must be > 0"),
        ("blend: false", "blend: 2", "5:122", "reverse_priority blend must be true or false"),
        (
            "lambda: 0.8",
            "lamda: 0.8",
            "5:22",
            "unknown key 'lamda' in controller reverse_priority; did you mean 'lambda'?",
        ),
        (
            "joint_buffer: 5 deg/s",
            "joint_buffer: 5 cm",
            "5:106",
            "reverse_priority joint_buffer: unit 'cm' measures length",
        ),
    ],
)
def test_bad_settings_are_located_errors(old, new, where, message):
    with pytest.raises(SpecError) as error:
        loads_spec(SETTINGS.replace(old, new), "x.yaml")
    assert f"x.yaml:{where}: {message}" in str(error.value)
