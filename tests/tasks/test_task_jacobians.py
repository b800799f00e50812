"""Every task family's Jacobian against finite differences of its value (at q_v)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from taskdsl import pipeline
from taskdsl.spec import Spec, TaskSpec
from taskdsl.tasks.cartesian import exp_rotation, rotation_error

TASKS = [
    TaskSpec("joints", "joint_position", priority=1, target=0.0, gain=1.0),
    TaskSpec("torques", "joint_torque", priority=1, target=0.0, gain=1.0),
    TaskSpec("where", "position", priority=2, frame="tool", target=(0.5, 0.0, 0.5), gain=1.0),
    TaskSpec("pose", "pose", priority=2, frame="link5", min=(-1.0,) * 6, max=(1.0,) * 6, gain=1.0),
    TaskSpec("push", "wrench", priority=3, frame="tool", min=(-1.0,) * 6, max=(1.0,) * 6, gain=1.0),
    TaskSpec("height", "expression", priority=3, expr="position(tool).z - position(link4).z", min=(0.1,), gain=1.0),
    TaskSpec(
        "spread",
        "expression",
        priority=4,
        expr="norm(position(tool) - position(link2)) * 2 + sin(joint3) ^ 2",
        max=(2.0,),
        gain=1.0,
    ),
]


@pytest.fixture(scope="module")
def lowered():
    spec = Spec(name="jacobians", tasks=tuple(TASKS))
    robot, kinematics = pipeline.bind(spec)
    return robot, pipeline.lower(spec, robot, kinematics)


def _value_and_jacobian(hierarchy, q, q_v):
    out = hierarchy.problem(q, q_v, np.zeros(hierarchy.n), hierarchy.parameters.defaults())
    return np.array(out[5]).ravel(), np.array(out[0])


def test_jacobians_match_finite_differences_except_rotation_rows(lowered):
    robot, hierarchy = lowered
    rng = np.random.default_rng(3)
    rotation_rows = {t.offset + 3 + i for t in hierarchy.tasks if t.type == "pose" for i in range(3)}
    for _ in range(20):
        q = rng.uniform(-1.5, 1.5, hierarchy.n)
        q_v = q + rng.uniform(-0.05, 0.05, hierarchy.n)
        sigma, jacobian = _value_and_jacobian(hierarchy, q, q_v)
        h = 1e-6
        numeric = np.zeros_like(jacobian)
        for j in range(hierarchy.n):
            step = np.zeros(hierarchy.n)
            step[j] = h
            numeric[:, j] = (
                _value_and_jacobian(hierarchy, q, q_v + step)[0] - _value_and_jacobian(hierarchy, q, q_v - step)[0]
            ) / (2 * h)
        rows = [r for r in range(hierarchy.rows) if r not in rotation_rows]
        np.testing.assert_allclose(jacobian[rows], numeric[rows], atol=2e-6, rtol=1e-6)


def test_orientation_rows_use_the_angular_jacobian_which_is_exact_at_the_reference(lowered):
    robot, hierarchy = lowered
    pose = next(t for t in hierarchy.tasks if t.type == "pose")
    q = np.array([0.3, -0.5, 0.2, -1.2, 0.4, 0.7, -0.3])
    sigma, jacobian = _value_and_jacobian(hierarchy, q, q)
    # The pose task's reference is identity, so its rotation rows are log(R): compare the
    # Jacobian with the world angular Jacobian from Pinocchio.
    data = robot.model.createData()
    pin.computeJointJacobians(robot.model, data, q)
    pin.framesForwardKinematics(robot.model, data, q)
    frame = robot.model.getFrameId("link5")
    angular = pin.getFrameJacobian(robot.model, data, frame, pin.LOCAL_WORLD_ALIGNED)[3:]
    np.testing.assert_allclose(jacobian[pose.offset + 3 : pose.offset + 6], angular, atol=1e-12)
    np.testing.assert_allclose(sigma[pose.offset + 3 : pose.offset + 6], pin.log3(data.oMf[frame].rotation), atol=1e-9)


def test_wrench_is_the_damped_pseudo_inverse_of_the_transposed_jacobian(lowered):
    robot, hierarchy = lowered
    wrench = next(t for t in hierarchy.tasks if t.type == "wrench")
    rng = np.random.default_rng(5)
    q = rng.uniform(-1, 1, 7)
    q_v = q + rng.uniform(-0.02, 0.02, 7)
    sigma, jacobian = _value_and_jacobian(hierarchy, q, q_v)
    data = robot.model.createData()
    J = pin.computeFrameJacobian(robot.model, data, q, robot.model.getFrameId("tool"), pin.LOCAL_WORLD_ALIGNED)
    tau = 200.0 * (q_v - q)
    h = np.linalg.solve(J @ J.T + 1e-6 * np.eye(6), J @ tau)
    np.testing.assert_allclose(sigma[wrench.offset : wrench.offset + 6], h, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("angle", [0.0, 1e-12, 1e-5, 0.3, 2.0, 3.1])
def test_rotation_error_is_the_rotation_vector(angle):
    rng = np.random.default_rng(int(angle * 1000))
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    reference = exp_rotation(rng.normal(size=3))
    rotation = exp_rotation(angle * axis) @ reference
    R, Rr = ca.SX.sym("R", 3, 3), ca.SX.sym("Rr", 3, 3)
    error = ca.Function("e", [R, Rr], [rotation_error(R, Rr)])
    np.testing.assert_allclose(np.array(error(rotation, reference)).ravel(), angle * axis, atol=1e-9)
