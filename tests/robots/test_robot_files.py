"""Robot files as the example-robot-data wheel ships them, unmodified: package:// URIs, Collada meshes,
mimic and locked joints, joint dynamics; and the located errors for bad robot input."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from taskdsl.errors import Location, SpecError
from taskdsl.model import load_robot, robot_files
from taskdsl.sim.scene import build_scene, simulation_urdf
from taskdsl.spec.types import RobotSpec, SceneSpec, Spec, ToolSpec

LOC = Location("spec.yaml", 3, 8)


def _urdf(path: Path, **keys) -> RobotSpec:
    return RobotSpec(builtin=None, urdf=str(path), loc=LOC, **keys)


def _scene(robot_spec: RobotSpec, frame: str, **scene) -> Spec:
    return Spec(
        name="t",
        tasks=(),
        robot=robot_spec,
        scene=SceneSpec(tool=ToolSpec(frame=frame, type="sphere", size=(0.01,)), **scene),
    )


# --- package:// ---------------------------------------------------------------------------


def test_package_uris_resolve_through_the_installed_wheel(robots_dir: Path) -> None:
    urdf = robots_dir / "ur_description/urdf/ur5_robot.urdf"
    assert "package://example-robot-data/" in urdf.read_text()
    robot = load_robot(_urdf(urdf), ".")
    xml, assets = simulation_urdf(robot)
    assert "package://" not in xml
    assert str(robots_dir / "ur_description/meshes/ur5/collision/base.stl") in xml
    assert len(assets) == 7  # the seven Collada visual meshes, converted


def test_package_dirs_come_first_and_ros_package_path_is_searched(
    tmp_path: Path, share: Path, robots_dir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # A copy of the package (its URDF and meshes unmodified) found through package_dirs before the wheel's.
    mine = tmp_path / "mine"
    shutil.copytree(robots_dir / "xarm_description", mine / "example-robot-data" / "robots" / "xarm_description")
    urdf = robots_dir / "xarm_description/urdf/xarm7.urdf"
    robot = load_robot(_urdf(urdf, package_dirs=(str(mine),)), ".")
    xml, _ = simulation_urdf(robot)
    assert str(mine / "example-robot-data/robots/xarm_description/meshes/xarm7/visual/link1.stl") in xml
    monkeypatch.setattr(robot_files, "DESCRIPTION_PACKAGES", {})
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(mine))
    xml, _ = simulation_urdf(load_robot(_urdf(urdf), "."))
    assert str(mine / "example-robot-data/robots") in xml


def test_unresolvable_package_is_a_located_error_listing_where_it_looked(
    robots_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(robot_files, "DESCRIPTION_PACKAGES", {})
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path / "ros"))
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    with pytest.raises(SpecError) as info:
        load_robot(_urdf(robots_dir / "ur_description/urdf/ur5_robot.urdf", package_dirs=(str(tmp_path),)), ".")
    message = str(info.value)
    assert message.startswith("spec.yaml:3:8: robot file ")
    assert "cannot resolve 'package://example-robot-data/robots/ur_description/meshes/ur5/visual/base.dae'" in message
    assert f"package_dirs: {tmp_path}" in message and f"ROS_PACKAGE_PATH: {tmp_path / 'ros'}" in message


# --- Collada meshes -------------------------------------------------------------------------


def test_collada_meshes_are_converted_and_said_once(robots_dir: Path, capsys: pytest.CaptureFixture) -> None:
    robot_files._SAID.clear()
    robot = load_robot(_urdf(robots_dir / "ur_description/urdf/ur5_robot.urdf"), ".")
    scene = build_scene(_scene(_urdf(robot.urdf_path), "tool0"), robot)
    build_scene(_scene(_urdf(robot.urdf_path), "tool0"), robot)
    err = capsys.readouterr().err
    assert err.count("Collada (.dae) meshes converted to STL") == 1
    assert scene.model.nmesh == 14  # 7 visual (converted) + 7 collision (STL)
    visual = [g for g in range(scene.model.ngeom) if scene.model.geom_contype[g] == 0 and scene.model.geom_type[g] == 7]
    assert len(visual) == 7


def test_without_trimesh_collada_visuals_are_left_out(
    robots_dir: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    robot_files._SAID.clear()
    monkeypatch.setitem(sys.modules, "trimesh", None)  # import trimesh -> ImportError
    robot = load_robot(_urdf(robots_dir / "ur_description/urdf/ur5_robot.urdf"), ".")
    scene = build_scene(_scene(_urdf(robot.urdf_path), "tool0"), robot)
    assert scene.model.nmesh == 7  # the collision meshes remain
    assert "trimesh is not installed: the simulation leaves them out" in capsys.readouterr().err


# --- locked and mimic joints ----------------------------------------------------------------


def _tool_agrees(robot, scene, frame: str, seed: int = 0) -> None:
    data = mujoco.MjData(scene.model)
    pdata = robot.model.createData()
    rng = np.random.default_rng(seed)
    for _ in range(5):
        q = rng.uniform(np.maximum(robot.position_lower, -2), np.minimum(robot.position_upper, 2))
        data.qpos[scene.qpos_adr] = q
        mujoco.mj_forward(scene.model, data)
        pin.framesForwardKinematics(robot.model, pdata, q)
        pose = pdata.oMf[robot.frame_id(frame)]
        np.testing.assert_allclose(data.site_xpos[scene.tool_site], pose.translation, atol=1e-9)
        np.testing.assert_allclose(data.site_xmat[scene.tool_site].reshape(3, 3), pose.rotation, atol=1e-9)


def test_locked_joints_agree_in_pinocchio_and_mujoco(robots_dir: Path) -> None:
    spec = _urdf(
        robots_dir / "panda_description/urdf/panda.urdf",
        locked_joints={"panda_joint7": 0.5, "panda_finger_joint1": 0.03},
    )
    robot = load_robot(spec, ".")
    assert robot.nq == 6 and "panda_joint7" not in robot.joint_names
    # The mimic finger follows its locked leader.
    assert dict(robot.locked_joints) == {"panda_joint7": 0.5, "panda_finger_joint1": 0.03, "panda_finger_joint2": 0.03}
    scene = build_scene(_scene(spec, "panda_hand_tcp"), robot)
    assert scene.model.nu == 6 and scene.model.neq == 0
    _tool_agrees(robot, scene, "panda_hand_tcp")
    # Mass matrices agree too: the locked subtree is one rigid body in both.
    data = mujoco.MjData(scene.model)
    q = np.array([0.1, -0.3, 0.2, -2.0, 0.4, 1.5])
    data.qpos[scene.qpos_adr] = q
    mujoco.mj_forward(scene.model, data)
    full = np.zeros((6, 6))
    mujoco.mj_fullM(scene.model, data, full)
    mass = pin.crba(robot.model, robot.model.createData(), q)
    np.testing.assert_allclose(full, np.triu(mass) + np.triu(mass, 1).T, atol=1e-9)


def test_mimic_joint_of_a_controlled_leader_is_locked_with_a_note(
    robots_dir: Path, capsys: pytest.CaptureFixture
) -> None:
    robot_files._SAID.clear()
    spec = _urdf(robots_dir / "panda_description/urdf/panda.urdf")
    robot = load_robot(spec, ".")
    assert robot.nq == 8 and robot.joint_names[-1] == "panda_finger_joint1"
    assert dict(robot.locked_joints) == {"panda_finger_joint2": 0.0}
    assert "joint 'panda_finger_joint2' mimics 'panda_finger_joint1', which is controlled" in capsys.readouterr().err
    scene = build_scene(_scene(spec, "panda_hand_tcp"), robot)  # no MuJoCo equality error
    assert scene.model.nu == 8
    # The prismatic finger keeps its own units: metres, N.
    assert robot.position_upper[-1] == pytest.approx(0.04) and robot.torque_limit[-1] == pytest.approx(100)


def test_unknown_and_out_of_range_locked_joints_are_located(robots_dir: Path) -> None:
    where = Location("spec.yaml", 5, 20)
    spec = RobotSpec(
        builtin=None,
        urdf=str(robots_dir / "ur_description/urdf/ur5_robot.urdf"),
        locked_joints={"wrist_4_joint": 0.0, "elbow_joint": 4.0},
        loc=LOC,
        field_locs={"locked_joints.wrist_4_joint": where},
    )
    with pytest.raises(SpecError) as info:
        load_robot(spec, ".")
    first, second = info.value.diagnostics
    assert first.location == where
    assert "locked joint 'wrist_4_joint' is not a movable joint of 'ur5_robot.urdf'" in first.message
    assert "did you mean 'wrist_3_joint'?" in first.message
    assert "locked joint 'elbow_joint' = 4 is outside its range [-3.14159, 3.14159]" in second.message


# --- joint dynamics -------------------------------------------------------------------------


def test_damping_and_friction_from_the_file_or_the_scene(robots_dir: Path) -> None:
    spec = _urdf(robots_dir / "xarm_description/urdf/xarm7.urdf")
    robot = load_robot(spec, ".")
    scene = build_scene(_scene(spec, "link_eef"), robot)
    np.testing.assert_allclose(scene.model.dof_damping[scene.dof_adr], [10, 10, 5, 5, 5, 2, 2])
    np.testing.assert_allclose(scene.model.dof_frictionloss[scene.dof_adr], 1.0)
    np.testing.assert_allclose(scene.model.dof_armature[scene.dof_adr], 0.01)  # the robot file default
    scene = build_scene(_scene(spec, "link_eef", damping=(0.5,), friction=(0.0,), armature=(0.05,)), robot)
    np.testing.assert_allclose(scene.model.dof_damping[scene.dof_adr], 0.5)
    np.testing.assert_allclose(scene.model.dof_frictionloss[scene.dof_adr], 0.0)
    np.testing.assert_allclose(scene.model.dof_armature[scene.dof_adr], 0.05)


# --- bad robot input through the CLI: exit 2, located, nothing written -------------------------


def _cli(tmp_path: Path, robot_yaml: str, command: str = "compile") -> subprocess.CompletedProcess:
    spec = tmp_path / "spec.yaml"
    spec.write_text(
        "taskdsl: 1\nname: bad\n"
        f"robot: {robot_yaml}\n"
        "tasks:\n  - {name: reach, priority: 1, type: position, frame: tool0, target: [0.4, 0.1, 0.4], gain: 1}\n"
    )
    args = [command, str(spec)] + (["-o", str(tmp_path / "out")] if command == "compile" else [])
    return subprocess.run(
        [sys.executable, "-m", "taskdsl", *args], capture_output=True, text=True, timeout=120, cwd=tmp_path
    )


@pytest.mark.parametrize(
    "robot_yaml,expected",
    [
        ("{urdf: missing.urdf}", "robot file 'missing.urdf' not found"),
        ("{urdf: UR5, package_dirs: [nowhere]}", "package folder 'nowhere' is not a folder"),
        ("{urdf: UR5, locked_joints: {wrist_9_joint: 0}}", "locked joint 'wrist_9_joint' is not a movable joint"),
        ("{urdf: BROKEN}", "is not valid XML"),
        ("{mjcf: FLOATING}", "has a floating base"),
        ("{urdf: NOMESH}", "not found (looked for"),
        ("ur5", None),  # fine robot, unknown frame below
    ],
)
def test_bad_robot_input_exits_2_located_writing_nothing(
    tmp_path: Path, robots_dir: Path, robot_yaml: str, expected: str | None
) -> None:
    ur5 = robots_dir / "ur_description/urdf/ur5_robot.urdf"
    (tmp_path / "broken.urdf").write_text(ur5.read_text()[:2000])  # cut short: not XML
    nomesh = tmp_path / "nomesh"
    nomesh.mkdir()
    shutil.copy(ur5, nomesh / "ur5.urdf")  # unmodified, but with relative mesh paths resolving nowhere
    (nomesh / "ur5.urdf").write_text(ur5.read_text().replace("package://example-robot-data/robots/", "../"))
    floating = Path(mujoco.__file__).parent / "testdata" / "model.xml"  # MuJoCo's own test model: free joints
    robot_yaml = (
        robot_yaml.replace("UR5", str(ur5))
        .replace("BROKEN", "broken.urdf")
        .replace("FLOATING", str(floating))
        .replace("NOMESH", "nomesh/ur5.urdf")
    )
    if expected is None:
        spec_text = None
        result = _cli(tmp_path, robot_yaml)
        assert result.returncode == 0, result.stderr  # the good robot compiles
        spec_text = (tmp_path / "spec.yaml").read_text().replace("frame: tool0", "frame: tool9")
        (tmp_path / "spec.yaml").write_text(spec_text)
        shutil.rmtree(tmp_path / "out")
        result = subprocess.run(
            [sys.executable, "-m", "taskdsl", "compile", str(tmp_path / "spec.yaml"), "-o", str(tmp_path / "out")],
            capture_output=True,
            text=True,
            timeout=120,
        )
        expected = "unknown frame 'tool9'"
    else:
        result = _cli(tmp_path, robot_yaml)
    assert result.returncode == 2, result.stdout + result.stderr
    assert f"{tmp_path / 'spec.yaml'}:" in result.stderr and expected in result.stderr
    assert "Traceback" not in result.stderr
    assert not (tmp_path / "out").exists()


def test_robots_command_lists_names_joints_and_frames() -> None:
    listing = subprocess.run([sys.executable, "-m", "taskdsl", "robots"], capture_output=True, text=True, timeout=60)
    assert listing.returncode == 0
    assert listing.stdout.startswith("lwr4: built in\n") and "\nxarm7: example-robot-data, " in listing.stdout
    one = subprocess.run(
        [sys.executable, "-m", "taskdsl", "robots", "xarm7"], capture_output=True, text=True, timeout=60
    )
    assert one.returncode == 0
    assert "  joint joint2: revolute, [-2.059, 2.094] rad, velocity 3.14 rad/s, torque 50 Nm" in one.stdout
    assert one.stdout.rstrip().endswith("link7, link_eef")


@pytest.mark.parametrize(
    "scene,expected",
    [
        ("friction: -1", "8:13: scene friction (Nm) must be >= 0, got -1"),
        ("damping: [1, 2]", "8:12: scene.damping has 2 values; give one or 7 (one per joint: joint1, joint2"),
    ],
)
def test_scene_joint_dynamics_are_checked_by_validate(tmp_path: Path, scene: str, expected: str) -> None:
    spec = tmp_path / "spec.yaml"
    spec.write_text(
        "taskdsl: 1\nname: dyn\nrobot: xarm7\n"
        "tasks:\n  - {name: reach, priority: 1, type: position, frame: link_eef, target: [0.4, 0.1, 0.4], gain: 1}\n"
        f"scene:\n  timestep: 1 ms\n  {scene}\n"
    )
    result = subprocess.run(
        [sys.executable, "-m", "taskdsl", "validate", str(spec)], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 2
    assert f"{spec}:{expected}" in result.stderr


@pytest.mark.parametrize("name", [n for n in robot_files.NAMED_ARMS])
def test_every_named_arm_loads_and_builds_its_scene(share: Path, name: str) -> None:
    robot = load_robot(RobotSpec(builtin=name), ".")
    frame = robot.frame_names[-1]
    scene = build_scene(_scene(RobotSpec(builtin=name), frame), robot)
    assert scene.model.nu == robot.nq
    _tool_agrees(robot, scene, frame)
