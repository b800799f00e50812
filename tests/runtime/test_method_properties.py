"""Properties of the method itself, on the compiled controllers.

* the joint safety bounds always hold;
* a lower level never increases a higher level's slack (beyond solver tolerance);
* a feasible equality task converges exponentially with its gain (kinematic rollout q = q_v).
"""

from __future__ import annotations

import numpy as np
import pytest

from taskdsl.levels import evaluate_problem
from taskdsl.spec import ControllerSpec, LimitsSpec, Spec, TaskSpec
from tests.conftest import SPECS

TABLE2 = SPECS / "table2_point_to_point.yaml"
TABLE3 = SPECS / "table3_cup_holding.yaml"


def states(controller, count, seed):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        q = rng.uniform(-1.5, 1.5, controller.n)
        yield q, q + rng.uniform(-0.05, 0.05, controller.n), rng.uniform(-0.3, 0.3, controller.n)


@pytest.mark.parametrize("spec", [TABLE2, TABLE3], ids=lambda p: p.stem)
def test_joint_safety_bounds_always_hold(spec, compiled):
    controller, hierarchy = compiled(spec)
    for q, q_v, qdot_prev in states(controller, 500, 1):
        controller.params = controller.initial_parameters(q)
        controller.qdot_prev = qdot_prev
        result = controller.step(q, q_v)
        assert np.all(result.qdot_v >= result.joint_velocity_lower - 1e-12)
        assert np.all(result.qdot_v <= result.joint_velocity_upper + 1e-12)
        # the bounds themselves keep the limits of Sec. III-D for one period
        period = controller.period
        torque = controller.parameter("limits.torque").ravel()
        stiffness = controller.parameter("controller.stiffness").ravel()
        next_q_v = q_v + period * result.qdot_v
        inside = np.abs(stiffness * (q_v - q)) <= torque
        assert np.all(np.abs(stiffness * (next_q_v - q))[inside] <= torque[inside] + 1e-9)
        assert np.all(np.abs(result.qdot_v) <= controller.parameter("limits.velocity").ravel() + 1e-12)


@pytest.mark.parametrize("spec", [TABLE2, TABLE3], ids=lambda p: p.stem)
def test_lower_levels_keep_the_slacks_of_higher_levels(spec, compiled):
    controller, hierarchy = compiled(spec)
    checked = 0
    for q, q_v, qdot_prev in states(controller, 300, 2):
        controller.params = controller.initial_parameters(q)
        controller.qdot_prev = qdot_prev
        result = controller.step(q, q_v)
        if result.status != 0:
            continue
        checked += 1
        A = evaluate_problem(hierarchy, q, q_v, qdot_prev, controller.params).A
        achieved = A @ result.qdot_v
        violation = achieved - np.clip(achieved, result.velocity_lower, result.velocity_upper)
        # The final command violates every row by at most that row's optimal slack, up to
        # solver tolerance relative to the row's scale: the hard rows are widened by 2e-9 of
        # their bound (1e-6 after a retry) and DAQP's primal tolerance (1e-9) applies to
        # normalized rows.
        retried = any(flag > 10 for flag in result.level_status)
        bound = np.maximum(np.abs(result.velocity_lower), np.abs(result.velocity_upper))
        bound = np.where(bound >= 1e20, 0.0, bound)
        scale = 1 + bound + np.abs(result.slack) + np.abs(A).sum(axis=1) * np.abs(result.qdot_v).max()
        tol = (1e-5 if retried else 1e-8) * scale
        assert np.all(np.abs(violation) <= np.abs(result.slack) + tol)
    assert checked >= 290


def rollout(controller, q0, steps):
    q = np.array(q0, dtype=float)
    controller.reset(q)
    errors = []
    for _ in range(steps):
        result = controller.step(q, q)
        assert result.status == 0
        errors.append(result.tasks["posture"].value - result.tasks["posture"].lower)
        q = q + controller.period * result.qdot_v
    return np.array(errors)


def test_equality_task_converges_exponentially_with_its_gain(tmp_path):
    from taskdsl import pipeline

    gain, rho = 2.0, 1e-4
    spec = Spec(
        name="posture_only",
        controller=ControllerSpec(rate=500.0, regularization=rho),
        limits=LimitsSpec(velocity=(10.0,), acceleration=(1e4,), torque=(1e3,)),
        tasks=(
            TaskSpec("posture", "joint_position", priority=1, target=(0.2, 0.4, -0.3, -1.0, 0.5, 0.6, -0.2), gain=gain),
        ),
    )
    controller = pipeline.compile(spec, tmp_path / "posture")
    errors = rollout(controller, [0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0], 1000)
    norms = np.linalg.norm(errors, axis=1)
    # One QP with rho: qdot = Lambda e / (1 + rho), so e_k = (1 - T gain / (1 + rho))^k e_0.
    expected = norms[0] * (1 - gain / (1 + rho) / controller.rate) ** np.arange(len(norms))
    np.testing.assert_allclose(norms, expected, rtol=1e-6)
    rate = -np.polyfit(np.arange(len(norms)) / controller.rate, np.log(norms), 1)[0]
    assert rate == pytest.approx(gain, rel=0.01)
