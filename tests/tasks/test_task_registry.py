"""One description per task type (taskdsl.spec.task_types), one task class per description.

The spec layer's table decides what the loader, the check, the schema and the key docs
accept; the task classes register by the same names. These tests hold the two together,
and the YAML and Python ways of building a spec to exactly the same set of types.
"""

from __future__ import annotations

import pytest

from taskdsl import pipeline
from taskdsl.errors import SpecError
from taskdsl.spec import Spec, TaskSpec, check_spec, loads_spec
from taskdsl.spec.keys import KEYS
from taskdsl.spec.task_types import TASK_TYPES, TaskType, frame_types, task_unit
from taskdsl.spec.units import Dimension
from taskdsl.tasks import TASK_CLASSES, Task, register

# A task of each type that the spec layer accepts, as YAML flow-mapping text.
_FLOW = {
    "joint_position": "{name: t, type: joint_position, target: 0}",
    "joint_torque": "{name: t, type: joint_torque, target: 0}",
    "position": "{name: t, type: position, frame: tool, target: [0.5, 0, 0.5]}",
    "orientation": "{name: t, type: orientation, frame: tool, target: initial}",
    "pose": "{name: t, type: pose, frame: tool, target: initial}",
    "wrench": "{name: t, type: wrench, frame: tool, max: 10}",
    "expression": "{name: t, type: expression, expr: 'position(tool).z', min: 0.1}",
}
_NOT_A_TYPE = ("joint", "Position", "velocity", "", "pose ")


def _python_task(type_name: str) -> TaskSpec:
    described = TASK_TYPES[type_name]
    return TaskSpec(
        "t",
        type_name,
        frame="tool" if described.needs_frame else None,
        min=(0.0,),
        expr="position(tool).z" if type_name == "expression" else None,
    )


def test_every_described_type_has_a_task_class_and_every_class_a_description():
    assert set(TASK_CLASSES) == set(TASK_TYPES)
    for name, cls in TASK_CLASSES.items():
        assert issubclass(cls, Task) and cls.description is TASK_TYPES[name]


def test_named_rows_of_a_class_are_those_of_its_description():
    for name, cls in TASK_CLASSES.items():
        rows = TASK_TYPES[name].rows
        if rows is not None:
            assert cls.row_names == rows


def test_yaml_and_python_specs_accept_exactly_the_described_types():
    assert set(_FLOW) == set(TASK_TYPES)  # a new type needs an example here
    for name, flow in _FLOW.items():
        spec = loads_spec(f"taskdsl: 1\nname: s\ntasks:\n  - {flow}\n")
        assert spec.tasks[0].type == name
        check_spec(Spec(name="s", tasks=(_python_task(name),)))
    for wrong in _NOT_A_TYPE:
        with pytest.raises(SpecError, match="unknown task type"):
            loads_spec(f"taskdsl: 1\nname: s\ntasks:\n  - {{name: t, type: '{wrong}', target: 0}}\n")
        with pytest.raises(SpecError, match="unknown task type"):
            check_spec(Spec(name="s", tasks=(TaskSpec("t", wrong, target=0),)))


def test_frames_are_required_exactly_where_the_description_says():
    for name in TASK_TYPES:
        without = TaskSpec("t", name, min=(0.0,), expr="q[0]" if name == "expression" else None)
        messages = []
        try:
            check_spec(Spec(name="s", tasks=(without,)))
        except SpecError as exc:
            messages = [d.message for d in exc.diagnostics]
        assert any("needs 'frame'" in m for m in messages) == (name in frame_types()), name


def test_schema_and_key_docs_name_every_type():
    schema = pipeline.json_schema()
    task = schema["properties"]["tasks"]["items"]
    assert task["properties"]["type"]["enum"] == list(TASK_TYPES)
    for name in TASK_TYPES:
        assert name in KEYS["task"]["type"]


def test_units_of_scores_follow_the_rows():
    assert task_unit("position", ("x", "z")) == "m"
    assert task_unit("pose", ("x", "rz")) == ""  # mixed
    assert task_unit("wrench", ("tx",)) == "Nm"
    assert task_unit("joint_position", ("j1", "j2")) == "rad"
    assert task_unit("joint_torque", ("j1",)) == "Nm"
    assert task_unit("expression", ("e",)) == ""
    assert task_unit("position", ("s1",)) == ""  # an explicit subspace matrix
    assert task_unit("nonsense", ("x",)) == ""


def test_an_inconsistent_description_or_registration_is_refused():
    with pytest.raises(ValueError, match="rows but"):
        TaskType("bad", ("a", "b"), (Dimension.LENGTH,), False, "two rows, one dimension")
    with pytest.raises(ValueError, match="not in taskdsl.spec.task_types.TASK_TYPES"):
        register("no_such_type")(type("Unknown", (Task,), {}))
    with pytest.raises(ValueError, match="has two classes"):
        register("position")(type("Again", (Task,), {}))
    assert TASK_CLASSES["position"].__name__ == "PositionTask"
