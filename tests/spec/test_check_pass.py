"""The check pass: one pass for every spec, between load and bind, however the spec was built.

Reading (``read_spec``) only turns YAML into records and reports what it cannot read;
``spec_diagnostics`` checks what the spec layer can; ``pipeline.check`` adds the names that
later layers own (the model's robots, the levels' strategies). ``pipeline.compile`` and
``validate`` run it on a :class:`Spec` built in Python as on a file.
"""

from __future__ import annotations

import pytest

from taskdsl import pipeline
from taskdsl.errors import SpecError
from taskdsl.levels import STRATEGIES
from taskdsl.model import builtin_robot_names
from taskdsl.spec import ControllerSpec, RobotSpec, Spec, TaskSpec, loads_spec
from taskdsl.spec.check import spec_diagnostics
from taskdsl.spec.load import read_spec

_TASK = "tasks:\n  - {name: a, type: joint_position, target: 0}\n"


def _messages(call, *args) -> list[str]:
    with pytest.raises(SpecError) as caught:
        call(*args)
    return [str(d) for d in caught.value.diagnostics]


def _python_spec(**controller) -> Spec:
    return Spec(name="s", tasks=(TaskSpec("a", "joint_position", target=0),), controller=ControllerSpec(**controller))


def test_compile_checks_a_python_spec_before_writing_anything(tmp_path):
    out = tmp_path / "out"
    messages = _messages(pipeline.compile, _python_spec(strategy="cascad"), out)
    assert messages == [f"unknown strategy 'cascad'; did you mean 'cascade'? allowed: {', '.join(STRATEGIES)}"]
    bad_gain = Spec(name="s", tasks=(TaskSpec("a", "joint_position", target=0, gain=5000.0),))
    assert any("too high for the control rate" in m for m in _messages(pipeline.compile, bad_gain, out))
    assert not out.exists()


def test_validate_checks_the_robot_name_of_a_python_spec():
    spec = Spec(name="s", tasks=(TaskSpec("a", "joint_position", target=0),), robot=RobotSpec(builtin="lwr5"))
    (message,) = _messages(pipeline.validate, spec)
    assert message.startswith("unknown robot 'lwr5'; did you mean 'lwr4'?")
    assert all(name in message for name in builtin_robot_names())


def test_the_spec_layer_accepts_any_strategy_identifier_and_the_registry_decides():
    text = f"taskdsl: 1\nname: s\ncontroller: {{strategy: my_strategy}}\n{_TASK}"
    assert loads_spec(text).controller.strategy == "my_strategy"
    (message,) = _messages(pipeline.loads, text, "s.yaml")
    assert message.startswith("s.yaml:3:24: unknown strategy 'my_strategy'; allowed: ")
    # Not a name at all: the spec layer says so, once.
    (message,) = _messages(loads_spec, f"taskdsl: 1\nname: s\ncontroller: {{strategy: 'a b'}}\n{_TASK}", "s.yaml")
    assert message.startswith("s.yaml:3:24: controller strategy must be a strategy name")
    assert len(_messages(pipeline.loads, f"taskdsl: 1\nname: s\ncontroller: {{strategy: 'a b'}}\n{_TASK}")) == 1


def test_reading_does_not_check_and_the_pass_skips_what_did_not_load():
    # min > max is for the check pass; '5 N' does not load (a force for an angle).
    text = (
        "taskdsl: 1\nname: s\ntasks:\n"
        "  - {name: a, type: joint_position, min: 2, max: 1}\n"
        "  - {name: b, type: joint_position, target: 5 N}\n"
    )
    spec, found = read_spec(text, "s.yaml")
    assert spec is not None and [str(d).split(": ")[0] for d in found] == ["s.yaml:5:45"]
    checked = [str(d) for d in spec_diagnostics(spec)]
    # The check finds min > max; it says nothing of task b, whose target it does not know.
    assert len(checked) == 1 and checked[0].startswith("s.yaml:4:") and "min (2) > max (1)" in checked[0]
    assert _messages(loads_spec, text, "s.yaml") == sorted([str(found[0]), checked[0]])


def test_a_yaml_spec_and_its_python_twin_get_the_same_messages():
    text = (
        "taskdsl: 1\nname: s\ncontroller: {strategy: hpq, rate: 100}\n"
        "tasks:\n  - {name: a, type: position, min: [0, 0, 1], max: [1, 1, 0], gain: 500}\n"
    )
    twin = Spec(
        name="s",
        controller=ControllerSpec(strategy="hpq", rate=100),
        tasks=(TaskSpec("a", "position", min=(0, 0, 1), max=(1, 1, 0), gain=500),),
    )
    from_yaml = [m.split(": ", 1)[1] for m in _messages(pipeline.loads, text, "s.yaml")]
    from_python = _messages(pipeline.check, twin)
    assert sorted(from_yaml) == sorted(from_python) and len(from_python) == 4
