"""YAML and Python describe the same specs: dump/load round-trips and Python twins."""

from __future__ import annotations

import math

import pytest
from spec_fixtures import SHIPPED_SPECS, SPECS_DIR

from taskdsl.errors import TaskdslError
from taskdsl.spec import (
    ControllerSpec,
    DisturbanceSpec,
    LimitsSpec,
    ObstacleSpec,
    RobotSpec,
    SceneSpec,
    Spec,
    TaskSpec,
    ToolSpec,
    dump_spec,
    load_spec,
    loads_spec,
)

DEG = math.pi / 180


def test_there_are_shipped_specs():
    assert len(SHIPPED_SPECS) >= 5


@pytest.mark.parametrize("path", SHIPPED_SPECS, ids=[p.name for p in SHIPPED_SPECS])
def test_shipped_spec_round_trips(path):
    spec = load_spec(path)
    again = loads_spec(dump_spec(spec), str(path))
    assert again == spec
    assert dump_spec(again) == dump_spec(spec)  # the dump is stable


def table2_in_python(scene: SceneSpec) -> Spec:
    """specs/table2_point_to_point.yaml, built with the typed constructors.

    The scene section is tuned by the simulation work independently, so it is passed in.
    """
    return Spec(
        name="table2_point_to_point",
        robot=RobotSpec(builtin="lwr4"),
        controller=ControllerSpec(rate=500, stiffness=200, regularization=0.01, strategy="cascade"),
        limits=LimitsSpec(position=(-120 * DEG, 120 * DEG), velocity=20 * DEG, acceleration=1000 * DEG, torque=15),
        tasks=[
            TaskSpec("contact_force", "wrench", priority=1, frame="tool", subspace=["fx"], min=5, max=10, gain=100),
            TaskSpec("keep_orientation", "orientation", priority=2, frame="tool", target="initial", gain=3),
            TaskSpec("reach", "position", priority=3, frame="tool", target=[0.8, 0.0, 0.3], gain=3),
            TaskSpec("posture", "joint_position", priority=4, target=0, gain=0.3),
        ],
        scene=scene,
    )


def test_python_spec_equals_its_yaml_twin():
    from_yaml = load_spec(SPECS_DIR / "table2_point_to_point.yaml")
    from_python = table2_in_python(from_yaml.scene)
    assert from_python == from_yaml
    assert dump_spec(from_python) == dump_spec(from_yaml)
    assert loads_spec(dump_spec(from_python)) == from_python


def test_python_scene_equals_its_yaml_twin():
    text = (
        "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: joint_position, target: 0}\n"
        "scene:\n"
        "  initial: [0, 30 deg, 0, -60 deg, 0, 60 deg, 0]\n"
        "  duration: 10 s\n"
        "  tool: {frame: tool, type: sphere, size: 2 cm}\n"
        "  obstacles:\n    - {name: wall, type: box, position: [0.85, 0, 0.4], size: [0.15, 0.5, 0.4]}\n"
        "  disturbances:\n    - {body: link7, force: [15 N, 0, 0], start: 2 s, end: 4 s}\n"
    )
    scene = SceneSpec(
        initial=[0, 30 * DEG, 0, -60 * DEG, 0, 60 * DEG, 0],
        duration=10,
        tool=ToolSpec(frame="tool", type="sphere", size=0.02),
        obstacles=[ObstacleSpec("wall", "box", position=(0.85, 0.0, 0.4), size=(0.15, 0.5, 0.4))],
        disturbances=[DisturbanceSpec("link7", force=(15, 0, 0), start=2, end=4)],
    )
    assert loads_spec(text).scene == scene


def test_every_field_round_trips():
    spec = Spec(
        name="everything",
        robot=RobotSpec(builtin="lwr4"),
        controller=ControllerSpec(
            rate=1000, stiffness=(100, 200, 300, 400, 500, 600, 700), regularization=0, strategy="hqp", solver="daqp"
        ),
        limits=LimitsSpec(position=((-1.0,) * 7, tuple(float(i) for i in range(1, 8))), torque=(1, 2, 3, 4, 5, 6, 7)),
        tasks=(
            TaskSpec(
                "a",
                "pose",
                priority=1,
                frame="tool",
                subspace=("x", "rz"),
                target=(0.1, 0.0, 0.0, 0.0, 0.0, 0.2),
                gain=(1.0,),
            ),
            TaskSpec(
                "b",
                "position",
                priority=2,
                frame="link4",
                subspace=((0.6, 0.8, 0.0),),
                max=(0.3,),
                gain=((4.0,),),
                weight=0.25,
            ),
            TaskSpec("c", "expression", priority=2, expr="position(tool).z - position(link4).z", min=0.05),
            TaskSpec(
                "d",
                "joint_position",
                priority=3,
                subspace=("joint1", "joint3"),
                min=(-1, -2),
                max=(1, 2),
                gain=((1, 0.5), (0.5, 2)),
            ),
            TaskSpec("e", "wrench", priority=4, frame="tool", target=(1, 2, 3, 0.1, 0.2, 0.3), gain=(1, 2, 3, 4, 5, 6)),
            TaskSpec("f", "joint_torque", priority=5, target=1e-7, gain=1 / 3),
        ),
        scene=SceneSpec(
            initial=0.1,
            duration=2.5,
            timestep=0.0005,
            tool=ToolSpec(frame="link7", type="cylinder", size=(0.01, 0.05), offset=(0, 0, 0.1)),
            obstacles=(
                ObstacleSpec("floor", "plane", position=(0, 0, 0), normal=(0, 0, 1), friction=0.8),
                ObstacleSpec("table", "box", position=(0.5, 0, 0.2), size=(0.3, 0.3, 0.02)),
            ),
            disturbances=(DisturbanceSpec("link5", force=(0, 0, -10), torque=(0, 1, 0), start=0.5, end=1.5),),
        ),
    )
    text = dump_spec(spec)
    assert loads_spec(text) == spec


def test_urdf_robot_round_trips(tmp_path):
    (tmp_path / "arm.urdf").write_text("<robot name='arm'/>")
    spec = Spec(name="t", robot=RobotSpec(urdf="arm.urdf"), tasks=(TaskSpec("a", "joint_position", target=0),))
    assert loads_spec(dump_spec(spec), str(tmp_path / "spec.yaml")) == spec


def test_scalar_gain_and_one_row_gain_stay_distinct():
    scalar = Spec(name="t", tasks=(TaskSpec("a", "position", frame="tool", target=0, gain=2.0),))
    per_row = Spec(name="t", tasks=(TaskSpec("a", "position", frame="tool", target=0, gain=(2.0,)),))
    assert loads_spec(dump_spec(scalar)) == scalar
    assert loads_spec(dump_spec(per_row)) == per_row
    assert scalar != per_row


def test_python_callable_expression_cannot_be_dumped():
    spec = Spec(name="t", tasks=(TaskSpec("h", "expression", expr=lambda q: q["position(tool)"][2], min=0.1),))
    with pytest.raises(TaskdslError, match="formula string"):
        dump_spec(spec)
