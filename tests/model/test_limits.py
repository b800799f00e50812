"""Documented limits on robot models and the files they come from (README, "Safety and
failure behaviour"): joints, links, URDF and mesh sizes, and the bridge's memory.

Every case is quick: the models past the limits are refused before Pinocchio or the bridge
sees them, and the memory test runs the bridge on a 64-joint chain (about 1 s) under a
lowered limit.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from taskdsl.errors import Location, SpecError, ToolchainError
from taskdsl.model import bridge, load_robot
from taskdsl.model.robot import MAX_JOINTS, MAX_LINKS, MAX_URDF_BYTES
from taskdsl.spec.types import RobotSpec

LOC = Location("specs/x.yaml", 3, 8)
CHILD_TIMEOUT = 120  # s; the mesh child takes a few seconds (imports MuJoCo)


def chain_urdf(joints: int, fixed_links: int = 0, mesh: str | None = None) -> str:
    """A serial chain of ``joints`` revolute joints, then ``fixed_links`` fixed links at its tip."""
    visual = f'<visual><geometry><mesh filename="{mesh}"/></geometry></visual>' if mesh else ""
    parts = [
        f'<robot name="chain{joints}">',
        '<mujoco><compiler discardvisual="false" fusestatic="false" balanceinertia="false" strippath="false"/>'
        "</mujoco>",
        '<link name="l0"/>',
    ]
    for i in range(1, joints + 1):
        parts.append(
            f'<link name="l{i}"><inertial><mass value="1"/><origin xyz="0 0 0.05"/>'
            '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>'
            f"{visual if i == 1 else ''}</link>"
        )
        parts.append(
            f'<joint name="j{i}" type="revolute"><parent link="l{i - 1}"/><child link="l{i}"/>'
            f'<origin xyz="0 0 0.1"/><axis xyz="{["0 0 1", "0 1 0", "1 0 0"][i % 3]}"/>'
            '<limit lower="-2" upper="2" velocity="1" effort="10"/></joint>'
        )
    for k in range(fixed_links):
        parts.append(
            f'<link name="f{k}"/><joint name="fj{k}" type="fixed">'
            f'<parent link="l{joints}"/><child link="f{k}"/></joint>'
        )
    parts.append("</robot>")
    return "\n".join(parts)


def _load(tmp_path: Path, text: str):
    (tmp_path / "robot.urdf").write_text(text)
    return load_robot(RobotSpec(builtin=None, urdf="robot.urdf", loc=LOC), tmp_path)


def test_a_chain_at_the_joint_limit_loads(tmp_path: Path) -> None:
    robot = _load(tmp_path, chain_urdf(MAX_JOINTS, MAX_LINKS - MAX_JOINTS - 1))
    assert robot.nq == MAX_JOINTS
    assert len(robot.body_names) == MAX_LINKS


def test_too_many_joints_are_refused_before_pinocchio(tmp_path: Path) -> None:
    with pytest.raises(SpecError) as info:
        _load(tmp_path, chain_urdf(500))
    message = str(info.value)
    assert message.startswith("specs/x.yaml:3:8: robot file ")
    assert (
        "has 501 links and 500 movable joints; "
        f"taskdsl accepts at most {MAX_LINKS} links and {MAX_JOINTS} movable joints" in message
    )


def test_too_many_links_are_refused(tmp_path: Path) -> None:
    # 20 000 fixed links kept validate busy for over 5 minutes (every frame a saved function).
    with pytest.raises(SpecError, match=f"has {7 + 1 + 20_000} links and 7 movable joints"):
        _load(tmp_path, chain_urdf(7, 20_000))


def test_oversized_urdf_is_refused(tmp_path: Path) -> None:
    text = chain_urdf(3)
    padding = "<!--" + "x" * (MAX_URDF_BYTES - len(text)) + "-->"
    with pytest.raises(SpecError, match=f"it has more than {MAX_URDF_BYTES // 1_000_000} MB; robot files of at most"):
        _load(tmp_path, text.replace("</robot>", padding + "</robot>"))


def test_binding_many_links_is_linear(tmp_path: Path) -> None:
    """Frame lookup by name is a dict, not a search per frame (was quadratic in the links)."""
    robot = _load(tmp_path, chain_urdf(7, MAX_LINKS - 8))
    assert robot.frame_id("f200") == next(i for i, f in enumerate(robot.model.frames) if f.name == "f200")
    assert robot.frame_id("l0") == robot.model.getFrameId("l0")


# --- the bridge's memory --------------------------------------------------------------------


def test_bridge_out_of_memory_is_a_clear_error(
    private_cache: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The 64-joint chain needs about 120 MB of address space; 80 MB makes it run out."""
    robot = _load(tmp_path, chain_urdf(MAX_JOINTS))
    monkeypatch.setattr(bridge, "BRIDGE_MEMORY_LIMIT", 80 * 2**20)
    with pytest.raises(
        ToolchainError, match=r"ran out of memory \(limit 80 MiB of address space\) on model 'chain64' \(64 joints"
    ):
        bridge.robot_functions(robot.model, robot.digest)
    assert not [p for p in private_cache.iterdir() if p.name.startswith("functions-")]  # nothing half-written


# --- mesh files (MuJoCo reads them when the scene is compiled) ------------------------------

_BUILD_SCENE = """
import sys
from taskdsl.errors import SpecError
from taskdsl.model import load_robot
from taskdsl.sim.scene import build_scene
from taskdsl.spec.types import RobotSpec, Spec
robot = load_robot(RobotSpec(builtin=None, urdf=sys.argv[1]), ".")
try:
    build_scene(Spec(name="t", tasks=()), robot)
except SpecError as exc:
    print(exc)
    sys.exit(3)
"""


def _scene_refusal(urdf: Path) -> str:
    pytest.importorskip("mujoco")
    result = subprocess.run(
        [sys.executable, "-c", _BUILD_SCENE, str(urdf)], capture_output=True, text=True, timeout=CHILD_TIMEOUT
    )
    assert result.returncode == 3, f"exit {result.returncode}: {result.stdout}{result.stderr}"
    return result.stdout


def test_mesh_that_is_a_fifo_is_refused_without_waiting(tmp_path: Path) -> None:
    (tmp_path / "meshes").mkdir()
    os.mkfifo(tmp_path / "meshes" / "link1.stl")
    (tmp_path / "robot.urdf").write_text(chain_urdf(2, mesh="meshes/link1.stl"))
    message = _scene_refusal(tmp_path / "robot.urdf")
    assert f"cannot read mesh file '{tmp_path / 'meshes' / 'link1.stl'}': it is a FIFO (named pipe)" in message


def test_oversized_mesh_is_refused(tmp_path: Path) -> None:
    from taskdsl.sim.scene import MAX_MESH_BYTES

    with (tmp_path / "huge.stl").open("wb") as f:  # sparse: nothing written
        f.truncate(MAX_MESH_BYTES + 1)
    (tmp_path / "robot.urdf").write_text(chain_urdf(2, mesh="huge.stl"))
    message = _scene_refusal(tmp_path / "robot.urdf")
    assert f"mesh files of at most {MAX_MESH_BYTES // 1_000_000} MB are accepted" in message
