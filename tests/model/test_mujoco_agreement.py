"""The built-in LWR IV URDF loads in MuJoCo and has the same dynamics as in Pinocchio."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from taskdsl.model import Robot

mujoco = pytest.importorskip("mujoco")


@pytest.fixture(scope="module")
def mj(lwr4: Robot):  # noqa: ANN201 - MuJoCo types
    m = mujoco.MjModel.from_xml_path(str(lwr4.urdf_path))
    m.dof_armature[:] = lwr4.armature  # URDF has no armature: the simulation sets it like this
    return m


def test_mujoco_keeps_the_tool_body_and_limits(lwr4: Robot, mj) -> None:  # noqa: ANN001
    bodies = {mj.body(i).name for i in range(mj.nbody)}
    assert {"base_link", "tool", *lwr4.body_names} <= bodies
    assert [mj.joint(i).name for i in range(mj.njnt)] == list(lwr4.joint_names)
    np.testing.assert_allclose(mj.jnt_range, np.c_[lwr4.position_lower, lwr4.position_upper])
    assert mj.body_mass.sum() == pytest.approx(13.6)


def test_mass_matrix_and_bias_forces_agree(lwr4: Robot, mj) -> None:  # noqa: ANN001
    d = mujoco.MjData(mj)
    data = lwr4.model.createData()
    rng = np.random.default_rng(3)
    tool = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, "tool")
    for _ in range(10):
        q = rng.uniform(lwr4.position_lower, lwr4.position_upper)
        v = rng.normal(size=7)
        d.qpos[:], d.qvel[:] = q, v
        mujoco.mj_forward(mj, d)
        mass = np.zeros((7, 7))
        mujoco.mj_fullM(mj, d, mass)
        expected = pin.crba(lwr4.model, data, q)
        expected = np.triu(expected) + np.triu(expected, 1).T
        np.testing.assert_allclose(mass, expected, atol=1e-12)
        # Bias forces: Coriolis, centrifugal and gravity = rnea with zero acceleration.
        np.testing.assert_allclose(d.qfrc_bias, pin.rnea(lwr4.model, data, q, v, np.zeros(7)), atol=1e-12)
        pin.framesForwardKinematics(lwr4.model, data, q)
        np.testing.assert_allclose(d.xpos[tool], data.oMf[lwr4.frame_id("tool")].translation, atol=1e-12)
        np.testing.assert_allclose(d.xmat[tool].reshape(3, 3), data.oMf[lwr4.frame_id("tool")].rotation, atol=1e-12)
