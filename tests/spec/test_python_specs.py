"""Specs built in Python: a value of the wrong kind is a SpecError naming the field (issue 11.3),
and the pipeline checks a Python spec as the loader checks a YAML one."""

from __future__ import annotations

import pytest

from taskdsl import pipeline
from taskdsl.errors import Location, SpecError
from taskdsl.spec import (
    ControllerSpec,
    LimitsSpec,
    ObstacleSpec,
    RobotSpec,
    SceneSpec,
    Spec,
    TaskSpec,
    ToolSpec,
)
from taskdsl.spec.types import DisturbanceSpec, GhcSpec, PriorityRelation, ReversePrioritySpec


def posture(**fields) -> TaskSpec:
    return TaskSpec(**{"name": "posture", "type": "joint_position", "target": 0.0, **fields})


WRONG_KINDS = [
    (lambda: posture(priority="2"), "TaskSpec 'posture': priority must be an integer, got '2' (str)"),
    (lambda: posture(name=3), "TaskSpec: name must be a string, got 3 (int)"),
    (lambda: posture(frame=["tool"]), "TaskSpec 'posture': frame must be a string or None"),
    (
        lambda: posture(target="zero"),
        "TaskSpec 'posture': target must be 'initial', a number or a list of numbers or None, got 'zero'",
    ),
    (lambda: posture(target=None, min=[0, "1"]), "TaskSpec 'posture': min must be a number or a list of numbers"),
    (lambda: posture(gain={"x": 1}), "TaskSpec 'posture': gain must be a number, a list of numbers or a matrix"),
    (lambda: posture(weight="heavy"), "TaskSpec 'posture': weight must be a number, got 'heavy' (str)"),
    (lambda: posture(subspace=[1, "x"]), "TaskSpec 'posture': subspace must be row names or a matrix"),
    (lambda: ControllerSpec(rate="500 Hz"), "ControllerSpec: rate must be a number, got '500 Hz' (str)"),
    (lambda: ControllerSpec(strategy=None), "ControllerSpec: strategy must be a string, got None"),
    (lambda: ControllerSpec(ghc={"tolerance": 1}), "ControllerSpec: ghc must be a GhcSpec or None"),
    (lambda: LimitsSpec(velocity="fast"), "LimitsSpec: velocity must be a number or a list of numbers or None"),
    (lambda: RobotSpec(urdf=Path_like()), "RobotSpec: urdf must be a string or None"),
    (lambda: ReversePrioritySpec(blend=1), "ReversePrioritySpec: blend must be true or false, got 1 (int)"),
    (lambda: PriorityRelation(("a", 2)), "PriorityRelation: tasks must be a list of strings"),
    (lambda: PriorityRelation(("a", "b"), kind="weak"), "PriorityRelation: kind must be 'strict', 'soft' or 'equal'"),
    (lambda: GhcSpec(absent="a"), "GhcSpec: absent must be a list of strings, got 'a'"),
    (lambda: SceneSpec(initial="home"), "SceneSpec: initial must be a number or a list of numbers or None"),
    (lambda: SceneSpec(obstacles=[{"name": "wall"}]), "SceneSpec: obstacles must be a list of ObstacleSpec"),
    (lambda: SceneSpec(tool="sphere"), "SceneSpec: tool must be a ToolSpec or None"),
    (lambda: ToolSpec(size="big"), "ToolSpec: size must be a number or a list of numbers"),
    (lambda: ObstacleSpec("wall", "box", friction=None), "ObstacleSpec 'wall': friction must be a number, got None"),
    (lambda: DisturbanceSpec(body=7), "DisturbanceSpec: body must be a string, got 7 (int)"),
    (lambda: Spec(name="s", tasks=posture()), "Spec 's': tasks must be a list of TaskSpec"),
    (lambda: Spec(name="s", tasks=(posture(),), scene={"initial": 0}), "Spec 's': scene must be a SceneSpec or None"),
]


class Path_like:  # noqa: N801 - a stand-in for pathlib.Path, which is not a string
    def __repr__(self) -> str:
        return "PosixPath('arm.urdf')"


@pytest.mark.parametrize("build, message", WRONG_KINDS, ids=[m.split(" must")[0] for _, m in WRONG_KINDS])
def test_a_field_of_the_wrong_kind_is_a_spec_error_naming_it(build, message):
    with pytest.raises(SpecError) as caught:
        build()
    assert str(caught.value).startswith(message), str(caught.value)


def test_the_error_is_located_when_the_record_knows_where_it_came_from():
    where = Location("s.yaml", 7, 5)
    with pytest.raises(SpecError) as caught:
        posture(priority="2", loc=Location("s.yaml", 6, 3), field_locs={"priority": where})
    assert caught.value.diagnostics[0].location == where


def test_right_kinds_are_normalized_as_before():
    task = posture(target=[0, 1], gain=2, priority=3)
    assert task.target == (0.0, 1.0) and task.gain == 2.0 and task.priority == 3
    assert Spec(name="s", tasks=[task]).tasks == (task,)
    assert Spec(name="s", tasks=(t for t in [task])).tasks == (task,)


def test_priority_string_in_a_python_spec_no_longer_reaches_the_pipeline_as_a_type_error():
    with pytest.raises(SpecError, match="priority must be an integer"):
        pipeline.validate(Spec(name="s", tasks=(posture(priority="2"), posture(name="other", priority=1))))


@pytest.mark.parametrize(
    "task, message",
    [
        (posture(priority=1.5), "priority of task 'posture' must be a positive integer, got 1.5"),
        (posture(gain=1e300), "gain of task 'posture' (1e+300 1/s) is too high for the control rate"),
        (TaskSpec("reach", "position", target=(0.5, 0.0, 0.5)), "position task 'reach' needs 'frame'"),
    ],
)
def test_pipeline_checks_python_specs_as_the_loader_checks_yaml(task, message):
    """The values too: what the loader refuses in YAML, validate and compile refuse in Python."""
    spec = Spec(name="s", tasks=(task,))
    for run in (pipeline.validate, lambda s: pipeline.compile(s, "/nonexistent/never_written")):
        with pytest.raises(SpecError, match=message.replace("(", r"\(").replace(")", r"\)").replace("+", r"\+")):
            run(spec)
