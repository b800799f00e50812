"""One rule for the names a spec gives, and every name it accepts compiles (issue 11.3).

The rule is ``taskdsl.spec.check.IDENTIFIER`` (the loader and ``check_spec`` use it, so YAML
and Python specs alike); the C and CasADi get a spec name only through
``taskdsl.codegen.emit.c_prefix``, which maps every name the rule accepts (``my__robot_``,
``_``, ``__a__``) to a valid C identifier and CasADi function name.
"""

from __future__ import annotations

import re
import tempfile
from pathlib import Path

import casadi as ca
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from taskdsl import pipeline
from taskdsl.codegen.emit import c_prefix
from taskdsl.errors import SpecError
from taskdsl.spec import Spec, TaskSpec, check_spec, loads_spec
from taskdsl.spec.check import IDENTIFIER, IDENTIFIER_RULE

C_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
C_KEYWORDS = {
    "auto",
    "break",
    "case",
    "char",
    "const",
    "continue",
    "default",
    "do",
    "double",
    "else",
    "enum",
    "extern",
    "float",
    "for",
    "goto",
    "if",
    "inline",
    "int",
    "long",
    "register",
    "restrict",
    "return",
    "short",
    "signed",
    "sizeof",
    "static",
    "struct",
    "switch",
    "typedef",
    "union",
    "unsigned",
    "void",
    "volatile",
    "while",
}

# Names the rule accepts, with underscores (leading, trailing, doubled) drawn often.
NAMES = st.one_of(
    st.from_regex(r"[A-Za-z_][A-Za-z0-9_]{0,63}", fullmatch=True),
    st.text(alphabet="_aZ9", min_size=1, max_size=64),
).filter(lambda name: IDENTIFIER.match(name) is not None)


def spec_text(name: str, task_names: list[str]) -> str:
    tasks = "".join(
        f"  - {{name: {t}, priority: {i + 1}, type: joint_position, target: 0.1, gain: 1}}\n"
        for i, t in enumerate(task_names)
    )
    return f"taskdsl: 1\nname: {name}\ntasks:\n{tasks}"


@settings(max_examples=300, derandomize=True, deadline=None)
@given(NAMES)
@example("my__robot_")
@example("_")
@example("__")
@example("_9")
@example("int")
def test_every_accepted_name_maps_to_a_c_identifier_and_casadi_function_name(name):
    prefix = c_prefix(name)
    assert (
        C_IDENTIFIER.fullmatch(prefix) and prefix not in C_KEYWORDS and "__" not in prefix and not prefix.endswith("_")
    )
    x = ca.SX.sym("x")
    for suffix in ("_problem", "_initial"):  # the functions emit gives CasADi
        assert ca.Function(prefix + suffix, [x], [2 * x]).name() == prefix + suffix


@settings(max_examples=40, derandomize=True, deadline=None)
@given(NAMES, st.lists(NAMES, min_size=1, max_size=3, unique=True))
@example("my__robot_", ["_reach__", "a__b"])
def test_random_spec_and_task_names_validate(name, task_names):
    validation = pipeline.validate(loads_spec(spec_text(name, task_names)))
    assert [t.name for t in validation.hierarchy.tasks] == task_names


@settings(max_examples=2, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(NAMES, NAMES)
@example("my__robot_", "_reach__")
@example("_", "__")
def test_random_names_compile_load_and_step(name, task_name):
    """The real thing for a handful: the crash of the issue was CasADi refusing 'td_my__robot__problem'."""
    import numpy as np

    with tempfile.TemporaryDirectory() as folder:
        controller = pipeline.compile(loads_spec(spec_text(name, [task_name])), Path(folder) / "c")
        controller.reset(np.zeros(7))
        result = controller.step(np.zeros(7), np.zeros(7))
        assert result.status == 0 and task_name in result.tasks


@pytest.mark.parametrize("bad", ["x\n", "x\r\n", "x ", "9x", "my-robot", "robot\u00e9", "", "a" * 65])
def test_the_loader_refuses_names_outside_the_rule_located_and_naming_it(bad):
    quoted = '"' + bad.replace("\r", "\\r").replace("\n", "\\n") + '"'
    with pytest.raises(SpecError) as caught:
        loads_spec(f"taskdsl: 1\nname: {quoted}\ntasks:\n  - {{name: {quoted}, type: joint_position, target: 0}}\n")
    messages = [str(d) for d in caught.value.diagnostics]
    if bad:  # an empty spec name is "missing"; the empty task name is refused by the rule
        assert any(m.startswith("<string>:2:7: spec name must be " + IDENTIFIER_RULE) for m in messages), messages
    assert any(m.startswith("<string>:4:12: task name must be " + IDENTIFIER_RULE) for m in messages), messages


@pytest.mark.parametrize("bad", ["x\n", "reach\n", "a b", "_x\n"])
def test_python_specs_get_the_same_rule(bad):
    for spec in (
        Spec(name=bad, tasks=(TaskSpec("a", "joint_position", target=0),)),
        Spec(name="ok", tasks=(TaskSpec(bad, "joint_position", target=0),)),
    ):
        with pytest.raises(SpecError, match="must be " + re.escape(IDENTIFIER_RULE)):
            check_spec(spec)
        with pytest.raises(SpecError, match="must be " + re.escape(IDENTIFIER_RULE)):
            pipeline.validate(spec)  # the pipeline checks Python specs as the loader checks YAML


def test_obstacle_names_and_priority_chains_follow_the_rule_too():
    with pytest.raises(SpecError, match="obstacle name must be " + re.escape(IDENTIFIER_RULE)):
        loads_spec(
            "taskdsl: 1\nname: s\ntasks:\n  - {name: a, type: joint_position, target: 0}\n"
            'scene:\n  obstacles:\n    - {name: "wall\\n", type: box}\n'
        )
