"""The MuJoCo scene: built from the robot's own URDF, agreeing with Pinocchio, and located
errors for bad scene input."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from taskdsl.errors import SpecError
from taskdsl.model import load_robot
from taskdsl.sim.scene import TOOL_SITE, build_scene, initial_configuration
from taskdsl.spec.types import RobotSpec, SceneSpec, Spec, ToolSpec
from tests.sim.conftest import Q_FRONT, scene_spec


def test_model_matches_pinocchio(robot):
    """Mass matrix (with armature), bias forces and the tool frame agree with Pinocchio."""
    scene = build_scene(scene_spec("tool: {frame: tool, type: sphere, size: 0.02}\n"), robot, control_rate=500)
    m = scene.model
    d = mujoco.MjData(m)
    pdata = robot.model.createData()
    rng = np.random.default_rng(0)
    for _ in range(5):
        q, v = rng.uniform(-1.5, 1.5, 7), rng.uniform(-1, 1, 7)
        d.qpos[scene.qpos_adr], d.qvel[scene.dof_adr] = q, v
        mujoco.mj_forward(m, d)
        full = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, full)
        mass = pin.crba(robot.model, pdata, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        assert np.allclose(full, mass, atol=1e-12)
        assert np.allclose(d.qfrc_bias[scene.dof_adr], pin.rnea(robot.model, pdata, q, v, np.zeros(7)), atol=1e-10)
        pin.framesForwardKinematics(robot.model, pdata, q)
        pose = pdata.oMf[robot.model.getFrameId("tool")]
        assert np.allclose(d.site_xpos[scene.tool_site], pose.translation, atol=1e-12)
        assert np.allclose(d.site_xmat[scene.tool_site].reshape(3, 3), pose.rotation, atol=1e-12)


def test_model_settings(robot):
    scene = build_scene(scene_spec("timestep: 0.5 ms\n"), robot, control_rate=500)
    m = scene.model
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert m.opt.timestep == pytest.approx(5e-4)
    assert np.allclose(m.dof_armature[scene.dof_adr], robot.armature)
    assert m.nu == 7 and np.allclose(m.actuator_gear[:, 0], 1.0)
    assert np.allclose(m.actuator_ctrlrange[scene.actuator_ids, 1], robot.torque_limit)
    assert scene.tool_geom == -1  # no tool in this scene
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, TOOL_SITE) == -1  # no tool, no wrench task


def test_obstacles_and_collision_groups(robot):
    scene = build_scene(
        scene_spec(
            """\
            tool: {frame: tool, type: box, size: [0.01, 0.02, 0.03], offset: [0, 0, 0.03]}
            obstacles:
              - {name: wall, type: box, position: [0.8, 0, 0.4], size: [0.15, 0.5, 0.4], friction: 0.1}
              - {name: slope, type: plane, position: [0, 0, 0.1], normal: [0, 1, 1]}
            """
        ),
        robot,
        control_rate=500,
    )
    m = scene.model
    wall, slope = scene.obstacle_geoms["wall"], scene.obstacle_geoms["slope"]
    assert np.allclose(m.geom_size[wall], [0.15, 0.5, 0.4])
    assert m.geom_friction[wall, 0] == pytest.approx(0.1)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    assert np.allclose(d.geom_xmat[slope].reshape(3, 3)[:, 2], np.array([0, 1, 1]) / np.sqrt(2))
    assert np.allclose(m.geom_size[scene.tool_geom], [0.01, 0.02, 0.03])
    # Massless tool: Pinocchio's model (the controller's) has no tool mass either.
    assert m.body_mass[scene.tool_body] == 0.0
    assert m.body_mass[m.body_parentid[scene.tool_body]] == pytest.approx(robot.model.inertias[7].mass)
    # The robot touches the environment, never itself.
    robot_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] > 0 and (m.geom_contype[g] or m.geom_conaffinity[g])]
    for a in robot_geoms:
        assert m.geom_contype[a] & m.geom_conaffinity[wall]
        for b in robot_geoms:
            assert not (m.geom_contype[a] & m.geom_conaffinity[b])


def test_initial_configuration(robot):
    spec = scene_spec("initial: [29 deg, -8 deg, 27 deg, 83 deg, 86 deg, 56 deg, -89 deg]\n")
    assert np.allclose(initial_configuration(spec, robot), Q_FRONT)
    assert np.allclose(initial_configuration(scene_spec("duration: 1 s\n"), robot), 0.0)


# --- located errors -------------------------------------------------------------------------


def _error(make_spec, robot, rate=500.0) -> str:
    """The message of the SpecError that loading (the robot-free checks) or building raises."""
    with pytest.raises(SpecError) as info:
        spec = make_spec()
        build_scene(spec, robot, control_rate=rate)
    return str(info.value)


@pytest.mark.parametrize(
    ("scene_yaml", "line", "expected"),
    [
        (
            "tool: {frame: flange, type: sphere, size: 0.02}\n",
            8,
            "unknown tool frame 'flange'; available: base_link, link1",
        ),
        (
            "disturbances:\n  - {body: hand, force: [1 N, 0, 0], start: 0 s, end: 1 s}\n",
            9,
            "unknown disturbance body 'hand'; available: base_link, link1",
        ),
        (
            "obstacles:\n  - {name: link3, type: box, position: [1, 0, 0], size: [0.1, 0.1, 0.1]}\n",
            9,
            "obstacle name 'link3' is taken",
        ),
        (
            "obstacles:\n  - {name: wall, type: box, position: [1, 0, 0], size: [0.1, -0.1, 0.1]}\n",
            9,
            "half extents must be > 0",
        ),
        (
            "obstacles:\n  - {name: wall, type: plane, normal: [0, 0, 0]}\n",
            9,
            "plane normal must not be the zero vector",
        ),
        (
            "timestep: 0.3 ms\n",
            8,
            "is not a whole number of physics steps of 0.3 ms; choose a timestep that divides it, e.g. 1 ms, 0.5 ms, "
            "0.4 ms",
        ),
    ],
)
def test_scene_errors_are_located(robot, scene_yaml, line, expected):
    """Each bad scene object is reported at its own line of the spec file, with the choices."""
    message = _error(lambda: scene_spec(scene_yaml), robot)
    assert message.startswith(f"scene_test.yaml:{line}:"), message
    assert expected in message


def test_initial_configuration_errors(robot):
    with pytest.raises(SpecError, match=r"scene_test.yaml:8:.*3 values; the robot has 7 joints"):
        initial_configuration(scene_spec("initial: [0, 0, 0]\n"), robot)
    with pytest.raises(SpecError, match=r"scene_test.yaml:8:.*outside the robot's joint range: joint2 = 150.0 deg"):
        initial_configuration(scene_spec("initial: [0, 150 deg, 0, 0, 0, 0, 0]\n"), robot)


def test_errors_of_specs_built_in_python(robot):
    """Specs built in Python skip the loader; the scene builder checks them all the same."""
    spec = Spec(name="py", tasks=(), scene=SceneSpec(timestep=0.005, tool=ToolSpec(type="cone")))
    message = _error(lambda: spec, robot)
    assert "timestep" in message and "unknown tool type 'cone'" in message


def test_missing_robot_file(tmp_path, robot):
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(robot.urdf_path.read_text())
    user_robot = load_robot(RobotSpec(builtin=None, urdf=str(urdf)), tmp_path)
    urdf.unlink()
    with pytest.raises(SpecError, match="robot file not found: .*arm.urdf"):
        build_scene(Spec(name="gone", tasks=()), user_robot)


def test_unreadable_robot_mesh(tmp_path, robot):
    """A URDF that Pinocchio reads but whose mesh file is missing: refused when the robot is loaded
    (validate and compile too, not only the simulation), naming the mesh and where it was looked for."""
    text = robot.urdf_path.read_text().replace(
        '<geometry><cylinder radius="0.04" length="0.078"/></geometry>\n    </visual>',
        '<geometry><mesh filename="missing_hand.stl"/></geometry>\n    </visual>',
        1,
    )
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(text)
    with pytest.raises(SpecError, match=r"mesh 'missing_hand.stl' not found \(looked for .*missing_hand.stl\)"):
        load_robot(RobotSpec(builtin=None, urdf=str(urdf)), tmp_path)
