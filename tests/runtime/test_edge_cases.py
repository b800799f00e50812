"""Numerical edge cases of the compiled cascade: defined results, visible statuses, never NaN.

Every case is named. "Defined" means: qdot_v and every reported array are finite, qdot_v lies
within the joint safety bounds (1e-9), and the status is the one the README's table promises
("Safety and failure behaviour"): 0 when every level solved, -1 for a non-finite input (and
qdot_v = 0), -2 for non-finite task data (and qdot_v = zero clipped to the joint bounds),
k > 0 for a failed level (the same fallback). Rollouts integrate q = q_v (a kinematic arm)
for a few hundred steps and check this at every step.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from taskdsl.levels import RHO_MIN, evaluate_problem
from taskdsl.spec import ControllerSpec, LimitsSpec, Spec, TaskSpec
from tests.conftest import SPECS

TABLE2 = SPECS / "table2_point_to_point.yaml"
TABLE3 = SPECS / "table3_cup_holding.yaml"
FIG5 = SPECS / "fig5_rho0.yaml"
Q_TABLE3 = np.radians([45, -31, 0, 63, 0, -86, 0])
LIMITS = LimitsSpec(position=((-2.0,), (2.0,)), velocity=(0.5,), acceleration=(10.0,), torque=(15.0,))


def spec(name: str, *tasks: TaskSpec, regularization: float = 0.01) -> Spec:
    return Spec(name=name, tasks=tasks, controller=ControllerSpec(regularization=regularization), limits=LIMITS)


def assert_defined(result, statuses=(0,)) -> None:
    """Finite everywhere, inside the joint bounds, and one of the expected statuses."""
    assert result.status in statuses, (result.status, result.level_status)
    for name in (
        "qdot_v",
        "slack",
        "sigma",
        "sigma_lower",
        "sigma_upper",
        "velocity_lower",
        "velocity_upper",
        "joint_velocity_lower",
        "joint_velocity_upper",
    ):
        assert np.all(np.isfinite(getattr(result, name))), name
    assert np.all(result.qdot_v >= result.joint_velocity_lower - 1e-9)
    assert np.all(result.qdot_v <= result.joint_velocity_upper + 1e-9)
    if result.status == -1:
        assert np.all(result.qdot_v == 0.0)
    elif result.status == 1 or result.status in (-2, -3, -4, -5, -6):  # the fallback: zero clipped (-7, -8 keep
        # the solved command; a failed level k > 1 of the cascade, the answer of the levels above)
        np.testing.assert_array_equal(
            result.qdot_v, np.clip(0.0, result.joint_velocity_lower, result.joint_velocity_upper)
        )


def start(controller, q0) -> None:
    """The spec's parameters (the compiled controllers are shared), initial targets at q0, qdot_prev = 0."""
    controller.params = controller.default_parameters()
    controller.reset(np.asarray(q0, dtype=float))


def rollout(controller, q0, steps: int, statuses=(0,)) -> list:
    """q = q_v from q0 for ``steps`` periods; every step defined. Returns the results."""
    q = np.array(q0, dtype=float)
    start(controller, q)
    results = []
    for _ in range(steps):
        result = controller.step(q, q)
        assert_defined(result, statuses)
        q = q + controller.period * result.qdot_v
        results.append(result)
    return results


# -- singular and near-singular configurations -----------------------------------------------------

REACH_FAR = TaskSpec(name="reach", type="position", frame="tool", target=(0.3, 0.4, 0.5), gain=3.0)
POSE = TaskSpec(name="pose", type="pose", frame="tool", target=(0.4, 0.1, 0.6, 0.3, -0.2, 0.1), gain=2.0)
SINGULAR = {
    "stretched_arm": np.zeros(7),
    "stretched_arm_plus_1e-9": np.full(7, 1e-9),
    "aligned_wrist": np.array([0.3, 0.6, -0.2, -1.2, 0.4, 0.0, 0.5]),  # q6 = 0: joints 5 and 7 align
    "aligned_wrist_plus_1e-8": np.array([0.3, 0.6, -0.2, -1.2, 0.4, 1e-8, 0.5]),
    "elbow_stretched": np.array([0.2, 0.8, 0.0, 0.0, 0.3, -0.9, 0.0]),  # q4 = 0 with the shoulder bent
}


@pytest.mark.parametrize("case", sorted(SINGULAR))
@pytest.mark.parametrize("rho", [0.0, 0.01], ids=["rho_0", "rho_0.01"])
def test_singular_configuration(case, rho, compiled):
    controller, _ = compiled(
        spec(f"singular_{int(rho * 100)}", POSE, replace(REACH_FAR, priority=2), regularization=rho)
    )
    results = rollout(controller, SINGULAR[case], 300)
    # rho > 0 keeps the command bounded near the singularity; the joint limits bound it anyway
    assert max(np.abs(r.qdot_v).max() for r in results) <= 0.5 + 1e-9


@pytest.mark.parametrize("case", sorted(SINGULAR))
def test_singular_configuration_with_force_task(case, compiled):
    # Table II's wrench task uses the damped pseudo-inverse of J^T, worst at a singularity.
    controller, _ = compiled(TABLE2)
    rollout(controller, SINGULAR[case], 200)


# -- unreachable and contradictory tasks ----------------------------------------------------------


def test_target_far_outside_the_workspace(compiled):
    far = TaskSpec(name="far", type="position", frame="tool", target=(10.0, -10.0, 10.0), gain=5.0)
    controller, _ = compiled(spec("far_target", far))
    results = rollout(controller, Q_TABLE3, 500)
    assert results[-1].slack.max() > 1.0  # the task stays violated: in slack, not in failure
    final = results[-1].sigma
    assert np.all(np.isfinite(final)) and np.linalg.norm(final) < 1.5  # the arm reaches, it cannot stretch


def test_target_far_outside_the_workspace_below_a_range_task(compiled):
    box = TaskSpec(name="box", type="position", frame="tool", min=(0.2, 0.2, 0.4), max=(0.5, 0.5, 0.7), gain=3.0)
    far = TaskSpec(name="far", type="position", frame="tool", priority=2, target=(-50.0, 0.0, 0.0), gain=5.0)
    controller, _ = compiled(spec("far_below_box", box, far))
    results = rollout(controller, Q_TABLE3, 500)
    tool = results[-1].tasks["box"].value
    assert np.all(tool >= np.array([0.2, 0.2, 0.4]) - 1e-3) and np.all(tool <= np.array([0.5, 0.5, 0.7]) + 1e-3)


@pytest.mark.parametrize("kind", ["opposite_positions", "opposite_joint_targets", "force_against_position"])
def test_contradictory_equal_priority_tasks(kind, compiled):
    if kind == "opposite_positions":
        tasks = (
            TaskSpec(name="left", type="position", frame="tool", target=(0.4, 0.4, 0.6), gain=3.0),
            TaskSpec(name="right", type="position", frame="tool", target=(0.4, -0.4, 0.6), gain=3.0),
        )
    elif kind == "opposite_joint_targets":
        tasks = (
            TaskSpec(name="up", type="joint_position", target=(1.0,), gain=3.0),
            TaskSpec(name="down", type="joint_position", target=(-1.0,), gain=3.0, weight=3.0),
        )
    else:
        tasks = (
            TaskSpec(name="push", type="wrench", frame="tool", subspace=("fx",), min=(5.0,), max=(10.0,), gain=100.0),
            TaskSpec(name="stay", type="position", frame="tool", target="initial", gain=3.0),
        )
    controller, _ = compiled(spec(f"contradiction_{kind}", *tasks))
    results = rollout(controller, Q_TABLE3, 3000 if kind == "opposite_joint_targets" else 300)
    assert np.abs(results[-1].slack).max() > 1e-3  # the conflict ends in slack
    if kind == "opposite_joint_targets":
        # weights 1 : 3 -> the weighted compromise of +1 and -1 rad is -0.5 rad
        np.testing.assert_allclose(results[-1].tasks["up"].value, -0.5, atol=0.05)


@pytest.mark.parametrize("kind", ["equality", "range", "matrix", "force"])
def test_zero_gain_holds_still(kind, compiled):
    task = {
        "equality": TaskSpec(name="hold", type="position", frame="tool", target=(0.8, 0.0, 0.3), gain=0.0),
        "range": TaskSpec(
            name="hold", type="position", frame="tool", min=(0.6, -0.1, 0.2), max=(0.7, 0.1, 0.3), gain=0.0
        ),
        "matrix": TaskSpec(
            name="hold",
            type="joint_position",
            target=(0.5,),
            gain=tuple(tuple(0.0 for _ in range(7)) for _ in range(7)),
        ),
        "force": TaskSpec(name="hold", type="wrench", frame="tool", min=(1.0,), max=(2.0,), gain=0.0),
    }[kind]
    controller, _ = compiled(spec(f"zero_gain_{kind}", task))
    for result in rollout(controller, Q_TABLE3, 50):
        np.testing.assert_allclose(result.velocity_lower, 0.0, atol=1e-12)
        np.testing.assert_allclose(result.velocity_upper, 0.0, atol=1e-12)
        assert np.abs(result.qdot_v).max() <= 1e-6  # sigma_dot = 0 only: stand still


# -- regularization ---------------------------------------------------------------------------------


@pytest.mark.parametrize("runtime_rho", [0.0, 1e-12, -1.0], ids=["rho_0", "rho_1e-12", "rho_negative"])
def test_rho_below_the_minimum_runs_as_rho_min(runtime_rho, compiled):
    controller, hierarchy = compiled(FIG5)
    q = np.radians([44, -31, 34, 49, 78, 71, -105])
    start(controller, q)
    controller.set_parameter("controller.regularization", runtime_rho)
    assert evaluate_problem(hierarchy, q, q, np.zeros(7), controller.params).rho == RHO_MIN
    assert_defined(controller.step(q, q))


def test_rho_zero_spec_rollout(compiled):
    controller, hierarchy = compiled(FIG5)
    assert controller.default_parameters()[controller._params_by_name["controller.regularization"]["offset"]] == 0.0
    rollout(controller, np.radians([44, -31, 34, 49, 78, 71, -105]), 300)


# -- non-finite inputs --------------------------------------------------------------------------------

NONFINITE = {
    "q_nan": ("q", 2, math.nan),
    "q_inf": ("q", 0, math.inf),
    "q_v_minus_inf": ("q_v", 6, -math.inf),
    "q_v_nan": ("q_v", 3, math.nan),
    "qdot_prev_nan": ("qdot_prev", 1, math.nan),
    "gain_nan": ("reach.gain", 0, math.nan),
    "stiffness_inf": ("controller.stiffness", 4, math.inf),
    "rho_nan": ("controller.regularization", 0, math.nan),
    "target_inf": ("reach.min", 1, math.inf),
}


@pytest.mark.parametrize("case", sorted(NONFINITE))
def test_nonfinite_input_gives_status_minus_1(case, compiled):
    controller, _ = compiled(TABLE2)
    where, index, value = NONFINITE[case]
    q = np.radians([44, -31, 34, 49, 78, 71, -105])
    start(controller, q)
    q_v, qdot_prev = q.copy(), np.zeros(7)
    params = controller.params.copy()
    if where == "q":
        q = q.copy()
        q[index] = value
    elif where == "q_v":
        q_v[index] = value
    elif where == "qdot_prev":
        qdot_prev[index] = value
    else:
        offset = controller._params_by_name[where]["offset"]
        params[offset + index] = value
    controller.qdot_prev = qdot_prev
    result = controller.step(q, q_v, params)
    assert_defined(result, statuses=(-1,))
    # the next, finite step recovers
    controller.qdot_prev = np.zeros(7)
    assert_defined(
        controller.step(np.radians([44, -31, 34, 49, 78, 71, -105]), np.radians([44, -31, 34, 49, 78, 71, -105]))
    )


# -- expressions undefined at a configuration ---------------------------------------------------------

UNDEFINED = {
    # (formula, configuration where it is undefined, one where it is defined)
    "sqrt_of_negative": ("sqrt(position(tool).z - 2)", Q_TABLE3, None),
    "log_of_negative": ("log(q[1])", np.array([0.0, -0.5, 0, 0.5, 0, 0.5, 0]), np.array([0.0, 0.5, 0, 0.5, 0, 0.5, 0])),
    "acos_out_of_range": ("acos(2 * rotation(tool)[2, 2] - 3)", Q_TABLE3, None),
    "division_by_zero": (
        "1 / joint3",
        np.array([0.1, 0.5, 0.0, 0.5, 0, 0.5, 0]),
        np.array([0.1, 0.5, 0.3, 0.5, 0, 0.5, 0]),
    ),
    "sqrt_derivative_at_zero": (
        "sqrt(joint3 ^ 2)",
        np.array([0.1, 0.5, 0.0, 0.5, 0, 0.5, 0]),
        np.array([0.1, 0.5, 0.3, 0.5, 0, 0.5, 0]),
    ),
}


@pytest.mark.parametrize("case", sorted(UNDEFINED))
def test_expression_undefined_at_a_configuration(case, compiled):
    formula, undefined_at, defined_at = UNDEFINED[case]
    task = TaskSpec(name="formula", type="expression", expr=formula, min=(0.1,), max=(0.5,), gain=1.0)
    posture = TaskSpec(name="posture", type="joint_position", priority=2, target=(0.0,), gain=0.5)
    controller, _ = compiled(spec(f"undefined_{case}", task, posture))
    start(controller, undefined_at)
    result = controller.step(undefined_at, undefined_at)
    assert_defined(result, statuses=(-2, 0))  # -2 for NaN task data; 0 if a finite value is computed
    if defined_at is not None:
        start(controller, defined_at)
        assert_defined(controller.step(defined_at, defined_at))


# -- states the joint bounds must catch ---------------------------------------------------------------


@pytest.mark.parametrize("case", ["q_beyond_position_limit", "q_v_beyond_torque_window", "fast_previous_command"])
def test_state_outside_the_joint_windows(case, compiled):
    controller, _ = compiled(TABLE3)
    q, q_v = Q_TABLE3.copy(), Q_TABLE3.copy()
    start(controller, q)
    qdot_prev = np.zeros(7)
    if case == "q_beyond_position_limit":
        q[1] = q_v[1] = np.radians(125)  # the limit is 120 deg
    elif case == "q_v_beyond_torque_window":
        q_v[3] += 0.2  # K (q_v - q) = 40 Nm > 15 Nm: pushed
    else:
        qdot_prev[:] = 3.0  # far above the 20 deg/s velocity limit
    controller.qdot_prev = qdot_prev
    result = controller.step(q, q_v)
    # Position, torque and velocity win over the acceleration window, and the status says so.
    assert_defined(result, statuses=(-7,))
    assert np.all(np.abs(result.qdot_v) <= np.radians(20) + 1e-9)


# -- absurd but accepted spec numbers -----------------------------------------------------------------

# (A gain of 1e300 is a located spec error, for YAML and Python specs alike: tests/spec/test_python_specs.py.)
ABSURD = {
    "weight_1e300": TaskSpec(name="t", type="joint_position", target=(0.1,), weight=1e300),
    "weight_1e-300": TaskSpec(name="t", type="joint_position", target=(0.1,), weight=1e-300),
    "target_1e300": TaskSpec(name="t", type="joint_position", target=(1e300,)),
    "range_1e300_wide": TaskSpec(name="t", type="position", frame="tool", min=(-1e300,), max=(1e300,)),
}


@pytest.mark.parametrize("case", sorted(ABSURD))
def test_absurd_finite_numbers_give_a_visible_status(case, compiled):
    controller, _ = compiled(spec(f"absurd_{case.replace('-', '_')}", ABSURD[case]))
    for _result in rollout(controller, Q_TABLE3, 20, statuses=(0, -2, 1)):
        pass


# -- known bugs -----------------------------------------------------------------------------------------


def test_finite_but_huge_input_never_gives_nan(compiled):
    controller, _ = compiled(TABLE3)
    rng = np.random.default_rng(2)  # found by codegen/harness/random_steps.c, replayed here
    params = controller.initial_parameters(Q_TABLE3) * rng.uniform(0.5, 2.0, controller.params.size)
    controller.qdot_prev = rng.uniform(-0.5, 0.5, 7)
    q_v = Q_TABLE3.copy()
    q_v[1] = 1e300
    result = controller.step(Q_TABLE3, q_v, params)
    assert np.all(np.isfinite(result.qdot_v)), (result.status, result.qdot_v)


def test_negative_runtime_limit_keeps_the_joint_bounds_ordered(compiled):
    controller, _ = compiled(TABLE3)
    start(controller, Q_TABLE3)
    controller.set_parameter("limits.acceleration", -1.0)
    result = controller.step(Q_TABLE3, Q_TABLE3)
    assert np.all(result.joint_velocity_lower <= result.joint_velocity_upper)


def test_set_parameter_takes_a_flat_vector(compiled):
    controller, _ = compiled(TABLE2)
    controller.set_parameter("reach.min", [0.8, 0.0, 0.3])
    np.testing.assert_array_equal(controller.parameter("reach.min").ravel(), [0.8, 0.0, 0.3])
