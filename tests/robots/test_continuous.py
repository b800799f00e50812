"""Continuous joints: the Kinova j2s6s200 of example-robot-data (three continuous joints, 28 Collada
meshes), unmodified. A continuous joint has no position limit; its coordinate is the unwrapped angle
in Pinocchio and MuJoCo alike, so a set point past pi is reached without a wrap."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from taskdsl import pipeline
from taskdsl.model import load_robot
from taskdsl.model.robot import UNLIMITED_RANGE
from taskdsl.sim.metrics import limit_violations, status_counts
from taskdsl.sim.run import simulate
from taskdsl.sim.scene import build_scene
from taskdsl.spec.types import SceneSpec, Spec, ToolSpec


def _spec(tmp_path: Path, robots_dir: Path) -> Path:
    path = tmp_path / "kinova.yaml"
    path.write_text(
        "taskdsl: 1\nname: kinova_turn\n"
        f"robot: {{urdf: {robots_dir / 'kinova_description/robots/kinova.urdf'}}}\n"
        "controller: {rate: 500 Hz, stiffness: 100 Nm/rad}\n"
        "limits: {acceleration: 500 deg/s^2}\n"
        "tasks:\n"
        "  - {name: turn, priority: 1, type: joint_position, target: [3.6, 2.9, 1.3, -3.5, 1.4, 4.0], gain: 2}\n"
        "scene: {initial: [3.0, 2.9, 1.3, -2.9, 1.4, 3.0], duration: 4 s, timestep: 1 ms}\n"
    )
    return path


def test_continuous_joints_have_no_position_limit_and_agree_with_mujoco(robots_dir: Path, tmp_path: Path) -> None:
    spec = pipeline.load(_spec(tmp_path, robots_dir))
    robot = load_robot(spec.robot, spec.base_dir)
    assert robot.nq == robot.model.nv == 6
    unlimited = robot.position_upper >= UNLIMITED_RANGE
    assert unlimited.tolist() == [True, False, False, True, False, True]
    scene = build_scene(
        Spec(
            name="t",
            tasks=(),
            robot=spec.robot,
            scene=SceneSpec(tool=ToolSpec("j2s6s200_end_effector", "sphere", (0.01,))),
        ),
        robot,
    )
    import mujoco
    import pinocchio as pin

    data, pdata = mujoco.MjData(scene.model), robot.model.createData()
    q = np.array([4.0, 2.9, 1.3, -3.6, 1.4, 7.0])  # past pi on the continuous joints
    data.qpos[scene.qpos_adr] = q
    mujoco.mj_forward(scene.model, data)
    pin.framesForwardKinematics(robot.model, pdata, q)
    np.testing.assert_allclose(
        data.site_xpos[scene.tool_site], pdata.oMf[robot.frame_id("j2s6s200_end_effector")].translation, atol=1e-9
    )


def test_a_continuous_joint_turns_past_pi(robots_dir: Path, tmp_path: Path) -> None:
    spec = pipeline.load(_spec(tmp_path, robots_dir))
    controller = pipeline.compile(spec, tmp_path / "controller")
    robot = load_robot(spec.robot, spec.base_dir)
    log = simulate(spec, controller, robot, progress=False).log
    assert status_counts(log) == {0: len(log.t)}
    assert all(v == 0 for v in limit_violations(log).values())
    np.testing.assert_allclose(log["q"][-1][[0, 3, 5]], [3.6, -3.5, 4.0], atol=0.02)
