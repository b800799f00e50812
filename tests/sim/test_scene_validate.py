"""``taskdsl validate`` refuses the scenes ``taskdsl sim`` refuses (issue 11.3), and MuJoCo's
errors about the robot file are located at the spec's robot, not at its scene."""

from __future__ import annotations

import pytest

from taskdsl import pipeline
from taskdsl.errors import SpecError
from taskdsl.model import load_robot
from taskdsl.resources import robots_dir
from taskdsl.sim.scene import build_scene
from taskdsl.spec import SceneSpec, Spec, TaskSpec, load_spec
from tests.sim.conftest import scene_spec

# scene_spec puts the scene's first key on line 8, column 3.
CASES = [
    ("initial: [0, 0, 0]\n", "8:12", "scene.initial has 3 values; the robot has 7 joints"),
    ("initial: [0, 150 deg, 0, 0, 0, 0, 0]\n", "8:12", "outside the robot's joint range: joint2 = 150.0 deg"),
    ("tool: {frame: hand, type: sphere, size: 0.02}\n", "8:17", "unknown tool frame 'hand'; available: "),
    ("obstacles:\n  - {name: link3, type: box}\n", "9:14", "obstacle name 'link3' is taken"),
    ("disturbances:\n  - {body: arm, force: [1, 0, 0]}\n", "9:14", "unknown disturbance body 'arm'"),
    ("timestep: 0.3 ms\n", "8:13", "not a whole number of physics steps of 0.3 ms"),
]


@pytest.mark.parametrize("scene_yaml, where, expected", CASES, ids=[c[2].split(";")[0][:40] for c in CASES])
def test_validate_refuses_what_sim_refuses_located(scene_yaml, where, expected, robot):
    spec = scene_spec(scene_yaml)  # the loader accepts it: these checks need the robot
    for refuse in (lambda: pipeline.validate(spec), lambda: build_scene(spec, robot, control_rate=500)):
        with pytest.raises(SpecError) as caught:
            refuse()
        messages = [str(d) for d in caught.value.diagnostics]
        assert any(m.startswith(f"scene_test.yaml:{where}: ") and expected in m for m in messages), messages


def test_validate_checks_the_scene_of_a_python_spec():
    spec = Spec(
        name="py",
        tasks=(TaskSpec("hold", "joint_position", target="initial"),),
        scene=SceneSpec(initial=(0.0, 0.1, 0.2)),
    )
    with pytest.raises(SpecError, match="scene.initial has 3 values; the robot has 7 joints"):
        pipeline.validate(spec)


def test_a_good_scene_and_no_scene_validate():
    assert (
        "ok"
        in pipeline.validate(scene_spec("initial: [0, 10 deg, 0, -60 deg, 0, 30 deg, 0]\nduration: 1 s\n")).summary()
    )
    assert (
        "ok" in pipeline.validate(Spec(name="plain", tasks=(TaskSpec("hold", "joint_position", target=0.0),))).summary()
    )


def test_mujoco_errors_about_the_robot_file_are_located_at_the_robot(tmp_path):
    """A mesh that Pinocchio never opens but MuJoCo would: the error points at `robot:`, not `scene:`, and
    comes when the robot is loaded (validate and compile refuse it too)."""
    text = (
        (robots_dir() / "lwr4.urdf")
        .read_text()
        .replace(
            '<geometry><cylinder radius="0.04" length="0.078"/></geometry>\n    </visual>',
            '<geometry><mesh filename="missing_hand.stl"/></geometry>\n    </visual>',
            1,
        )
    )
    assert "missing_hand.stl" in text
    (tmp_path / "arm.urdf").write_text(text)
    (tmp_path / "s.yaml").write_text(
        "taskdsl: 1\nname: s\nrobot:\n  urdf: arm.urdf\ntasks:\n  - {name: p, type: joint_position, target: 0}\n"
        "scene:\n  initial: [0, 0, 0, 0, 0, 0, 0]\n  duration: 1 s\n"
    )
    spec = load_spec(tmp_path / "s.yaml")
    with pytest.raises(SpecError) as caught:
        load_robot(spec.robot, tmp_path)
    (diagnostic,) = caught.value.diagnostics
    assert (diagnostic.location.line, diagnostic.location.col) == (4, 3), str(diagnostic)
    assert "missing_hand.stl" in diagnostic.message and "robot file" in diagnostic.message


def test_validate_reports_scene_and_task_problems_together():
    spec = Spec(
        name="both",
        tasks=(TaskSpec("reach", "position", frame="hand", target=(0.5, 0.0, 0.5)),),
        scene=SceneSpec(initial=(0.0, 0.1, 0.2)),
    )
    with pytest.raises(SpecError) as caught:
        pipeline.validate(spec)
    text = str(caught.value)
    assert "scene.initial has 3 values" in text and "unknown frame 'hand'" in text
