"""Malformed specs: every problem is reported at its line:col with what is wrong and what is allowed.

Each case is a small inline YAML document, the location (``line:col``, 1-based) of the value
or key at fault, and a phrase the message must contain.
"""

from __future__ import annotations

import subprocess
import sys
from typing import NamedTuple

import pytest

from taskdsl import pipeline
from taskdsl.errors import SpecError


class Case(NamedTuple):
    name: str
    text: str | bytes
    where: str  # "line:col" of the diagnostic
    phrase: str  # must occur in the message


CASES = [
    Case("yaml_syntax", "taskdsl: 1\nname: [t\ntasks: []\n", "3:6", "YAML syntax error"),
    # (libyaml says "found a tab character ...", PyYAML's Python scanner "found character '\t' ...")
    Case("yaml_tab", "taskdsl: 1\n\tname: t\n", "2:1", "YAML syntax error: found"),
    Case(
        "gain_above_rate",
        (
            "taskdsl: 1\nname: t\ncontroller: {rate: 100 Hz}\ntasks:\n"
            "  - {name: a, type: joint_position, target: 0, gain: 500}\n"
        ),
        "5:54",
        "(500 1/s) is too high for the control rate 100 Hz",
    ),
    Case("two_documents", "taskdsl: 1\n---\nname: t\n", "2:1", "expected a single document"),
    Case("not_utf8", b"taskdsl: 1\nname: t\xff\n", "2:8", "not UTF-8"),
    Case("empty", "", "1:1", "empty spec"),
    Case("comment_only", "# nothing\n", "1:1", "empty spec"),
    Case("top_level_list", "- a\n- b\n", "1:1", "must be a mapping"),
    Case(
        "bad_version",
        "taskdsl: 2\nname: t\ntasks:\n  - {name: a, type: joint_position, target: 0}\n",
        "1:10",
        "unsupported format version 2",
    ),
    Case("missing_tasks", "taskdsl: 1\nname: t\n", "1:1", "missing the required key 'tasks'"),
    Case(
        "unknown_top_key",
        "taskdsl: 1\nname: t\ntask:\n  - {name: a, type: joint_position, target: 0}\n",
        "3:1",
        "did you mean 'tasks'?",
    ),
    Case(
        "duplicate_key",
        "taskdsl: 1\nname: t\nname: u\ntasks:\n  - {name: a, type: joint_position, target: 0}\n",
        "3:1",
        "duplicate key 'name'",
    ),
    Case("tasks_not_list", "taskdsl: 1\nname: t\ntasks: {name: a}\n", "3:8", "must be a list of tasks"),
    Case(
        "unknown_task_key",
        "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: joint_position, traget: 0}\n",
        "4:37",
        "unknown key 'traget' in task 'a'; did you mean 'target'?",
    ),
    Case(
        "unknown_task_type",
        "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: joint_pos, target: 0}\n",
        "4:21",
        "did you mean 'joint_position'? allowed: joint_position, position",
    ),
    Case(
        "missing_type",
        "taskdsl: 1\nname: t\ntasks:\n  - {name: a, target: 0}\n",
        "4:5",
        "missing the required key 'type'",
    ),
    Case(
        "duplicate_task",
        (
            "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: joint_position, target: 0}\n"
            "  - {name: a, type: joint_torque, target: 0}\n"
        ),
        "5:12",
        "duplicate task name 'a' (first defined at line 4)",
    ),
    Case(
        "min_gt_max",
        "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: position, frame: tool, min: [0, 0, 1], max: [1, 1, 0.5]}\n",
        "4:49",
        "min (1) > max (0.5) in row z",
    ),
    Case(
        "negative_gain",
        "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: joint_position, target: 0, gain: -3}\n",
        "4:54",
        "must be >= 0, got -3",
    ),
    Case(
        "negative_gain_row",
        "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: position, frame: tool, target: 0, gain: [1, -1, 1]}\n",
        "4:61",
        "must be >= 0 in every row",
    ),
    Case(
        "non_orthonormal",
        (
            "taskdsl: 1\nname: t\ntasks:\n  - name: a\n    type: position\n    frame: tool\n"
            "    subspace: [[1, 0, 0], [0.5, 0.5, 0]]\n    target: 0\n"
        ),
        "7:15",
        "not orthonormal",
    ),
    Case(
        "subspace_columns",
        "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: position, frame: tool, subspace: [[1, 0]], target: 0}\n",
        "4:54",
        "expected 3 columns (x, y, z), got 2",
    ),
    Case(
        "target_size",
        "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: position, frame: tool, target: [0.8, 0.3]}\n",
        "4:52",
        "expected 3 values (x, y, z) or 1, got 2",
    ),
    Case(
        "target_size_subspace",
        (
            "taskdsl: 1\nname: t\ntasks:\n"
            "  - {name: a, type: position, frame: tool, subspace: [y, z], target: [1, 2, 3, 4]}\n"
        ),
        "4:70",
        "expected 3 values (x, y, z), 2 (y, z) or 1, got 4",
    ),
    Case(
        "unknown_row",
        "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: wrench, frame: tool, subspace: [fx, fw], min: 5}\n",
        "4:57",
        "unknown row 'fw'",
    ),
    Case(
        "target_and_range",
        "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: joint_position, target: 0, max: 1}\n",
        "4:45",
        "both 'target' and 'min'/'max'",
    ),
    Case(
        "no_bounds",
        "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: joint_position, gain: 1}\n",
        "4:5",
        "neither 'target' nor 'min'/'max'",
    ),
    Case(
        "priority_zero",
        "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: joint_position, target: 0, priority: 0}\n",
        "4:58",
        "positive integer",
    ),
    Case(
        "priority_float",
        "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: joint_position, target: 0, priority: 1.5}\n",
        "4:58",
        "positive integer, got 1.5",
    ),
    Case(
        "priority_string",
        "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: joint_position, target: 0, priority: high}\n",
        "4:58",
        "positive integer, got the string 'high'",
    ),
    Case(
        "nan_target",
        "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: joint_position, target: .nan}\n",
        "4:45",
        "NaN and infinity are not allowed",
    ),
    Case(
        "inf_max",
        "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: joint_position, max: .inf}\n",
        "4:42",
        "expected a finite number, got inf",
    ),
    Case(
        "gain_matrix_size",
        "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: position, frame: tool, target: 0, gain: [[1, 0], [0, 1]]}\n",
        "4:61",
        "expected 3x3, got 2x2",
    ),
    Case(
        "gain_matrix_not_square",
        "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: joint_position, target: 0, gain: [[1, 0], [0, 1, 2]]}\n",
        "4:54",
        "must be square",
    ),
    Case(
        "expression_without_expr",
        "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: expression, min: 0}\n",
        "4:5",
        "needs 'expr'",
    ),
    Case(
        "missing_frame",
        "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: orientation, target: initial}\n",
        "4:5",
        "needs 'frame'",
    ),
    Case(
        "frame_on_joint_task",
        "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: joint_torque, frame: tool, target: 0}\n",
        "4:42",
        "'frame' is not used by the joint_torque task",
    ),
    Case(
        "wrong_unit_kind",
        "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: joint_position, target: 5 mm}\n",
        "4:45",
        "unit 'mm' measures length",
    ),
    Case(
        "unknown_unit",
        "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: position, frame: tool, target: 5 inch}\n",
        "4:52",
        "unknown unit 'inch' in '5 inch'; allowed: a number (SI units) or a string with one of the units m, cm, mm",
    ),
    Case(
        "wrench_torque_unit",
        "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: wrench, frame: tool, target: [1 N, 2 N, 3 N, 1 N, 0, 0]}\n",
        "4:66",
        "unit 'N' measures force, but a number (torque) is expected",
    ),
    Case(
        "missing_urdf",
        (
            "taskdsl: 1\nname: t\nrobot: {urdf: no_such_robot.urdf}\ntasks:\n"
            "  - {name: a, type: joint_position, target: 0}\n"
        ),
        "3:15",
        "robot file 'no_such_robot.urdf' not found",
    ),
    Case(
        "unknown_robot",
        "taskdsl: 1\nname: t\nrobot: lwr5\ntasks:\n  - {name: a, type: joint_position, target: 0}\n",
        "3:8",
        "did you mean 'lwr4'?",
    ),
    Case(
        "unknown_strategy",
        "taskdsl: 1\nname: t\ncontroller: {strategy: cascad}\ntasks:\n  - {name: a, type: joint_position, target: 0}\n",
        "3:24",
        "did you mean 'cascade'?",
    ),
    Case(
        "unknown_solver",
        "taskdsl: 1\nname: t\ncontroller: {solver: osqp}\ntasks:\n  - {name: a, type: joint_position, target: 0}\n",
        "3:22",
        "unknown solver 'osqp'; allowed: daqp",
    ),
    Case(
        "negative_rate",
        "taskdsl: 1\nname: t\ncontroller: {rate: -500}\ntasks:\n  - {name: a, type: joint_position, target: 0}\n",
        "3:20",
        "must be > 0, got -500",
    ),
    Case(
        "rate_wrong_unit",
        "taskdsl: 1\nname: t\ncontroller: {rate: 2 ms}\ntasks:\n  - {name: a, type: joint_position, target: 0}\n",
        "3:20",
        "unit 'ms' measures time",
    ),
    Case(
        "limits_position_order",
        (
            "taskdsl: 1\nname: t\nlimits:\n  position: [120 deg, -120 deg]\ntasks:\n"
            "  - {name: a, type: joint_position, target: 0}\n"
        ),
        "4:13",
        "lower position limit (2.0944) > upper position limit (-2.0944)",
    ),
    Case(
        "limits_position_shape",
        "taskdsl: 1\nname: t\nlimits:\n  position: [1, 2, 3]\ntasks:\n  - {name: a, type: joint_position, target: 0}\n",
        "4:13",
        "expected a pair [lower, upper]",
    ),
    Case(
        "limits_negative_velocity",
        "taskdsl: 1\nname: t\nlimits:\n  velocity: -20 deg/s\ntasks:\n  - {name: a, type: joint_position, target: 0}\n",
        "4:13",
        "velocity limit must be > 0",
    ),
    Case(
        "limits_velocity_unit",
        "taskdsl: 1\nname: t\nlimits:\n  velocity: 20 deg\ntasks:\n  - {name: a, type: joint_position, target: 0}\n",
        "4:13",
        "allowed: a number (SI units) or a string with one of the units rad/s, deg/s",
    ),
    Case(
        "string_instead_of_number",
        (
            "taskdsl: 1\nname: t\ncontroller: {regularization: small}\ntasks:\n"
            "  - {name: a, type: joint_position, target: 0}\n"
        ),
        "3:30",
        "cannot read 'small' as a number",
    ),
    Case(
        "bool_instead_of_number",
        "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: joint_position, target: 0, weight: true}\n",
        "4:56",
        "got the boolean true",
    ),
    Case(
        "negative_weight",
        "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: joint_position, target: 0, weight: -1}\n",
        "4:56",
        "must be a positive number",
    ),
    Case(
        "task_name_not_identifier",
        "taskdsl: 1\nname: t\ntasks:\n  - {name: my task, type: joint_position, target: 0}\n",
        "4:12",
        "must be an identifier",
    ),
    Case(
        "scene_unknown_obstacle",
        (
            "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: joint_position, target: 0}\nscene:\n  obstacles:\n"
            "    - {name: w, type: wall}\n"
        ),
        "7:23",
        "unknown obstacle type 'wall'; allowed: box, plane",
    ),
    Case(
        "scene_box_size",
        (
            "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: joint_position, target: 0}\nscene:\n  obstacles:\n"
            "    - {name: w, type: box, size: [0.1, 0.1]}\n"
        ),
        "7:34",
        "expected 3 values, got 2",
    ),
    Case(
        "scene_end_before_start",
        (
            "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: joint_position, target: 0}\nscene:\n  disturbances:\n"
            "    - {body: link7, force: [1, 0, 0], start: 3 s, end: 2 s}\n"
        ),
        "7:56",
        "end (2 s) must be after its start (3 s)",
    ),
    Case(
        "scene_negative_duration",
        "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: joint_position, target: 0}\nscene:\n  duration: -2 s\n",
        "6:13",
        "duration (s) must be > 0",
    ),
    Case(
        "scene_timestep",
        "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: joint_position, target: 0}\nscene:\n  timestep: 5 ms\n",
        "6:13",
        "at most 1 ms",
    ),
    Case(
        "scene_tool_size",
        (
            "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: joint_position, target: 0}\nscene:\n"
            "  tool: {frame: tool, type: sphere, size: [0.02, 0.03]}\n"
        ),
        "6:43",
        "expected 1 value(s) (radius), got 2",
    ),
    Case(
        "scene_unknown_tool_key",
        (
            "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: joint_position, target: 0}\nscene:\n"
            "  tool: {frame: tool, radius: 0.02}\n"
        ),
        "6:23",
        "unknown key 'radius' in scene tool",
    ),
    Case(
        "scene_disturbance_no_body",
        (
            "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: joint_position, target: 0}\nscene:\n  disturbances:\n"
            "    - {force: [1, 0, 0]}\n"
        ),
        "7:7",
        "missing the required key 'body'",
    ),
    Case("empty_tasks", "taskdsl: 1\nname: t\ntasks: []\n", "3:8", "at least one task"),
    Case(
        "subspace_mixed",
        (
            "taskdsl: 1\nname: t\ntasks:\n"
            "  - {name: a, type: position, frame: tool, subspace: [x, [1, 0, 0]], target: 0}\n"
        ),
        "4:58",
        "row names (e.g. [x, z]) or a matrix",
    ),
    Case(
        "subspace_repeated",
        "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: position, frame: tool, subspace: [x, x], target: 0}\n",
        "4:54",
        "more than once",
    ),
]


def diagnostics_of(text: str | bytes) -> list[str]:
    # Through the whole check pass: robot and strategy names are the model's and the levels' to check.
    with pytest.raises(SpecError) as caught:
        pipeline.loads(text, "case.yaml")
    return [str(diagnostic) for diagnostic in caught.value.diagnostics]


def test_enough_distinct_malformations():
    assert len({case.name for case in CASES}) == len(CASES) >= 25


@pytest.mark.parametrize("case", CASES, ids=[case.name for case in CASES])
def test_malformed_spec_is_located(case: Case):
    messages = diagnostics_of(case.text)
    expected_prefix = f"case.yaml:{case.where}: "
    matching = [m for m in messages if m.startswith(expected_prefix) and case.phrase in m]
    assert matching, f"no message at {case.where} containing {case.phrase!r}; got:\n" + "\n".join(messages)


def test_every_error_is_collected_not_only_the_first():
    text = (
        "taskdsl: 1\n"
        "name: t\n"
        "controller: {strategy: cascad, rate: 2 ms}\n"
        "tasks:\n"
        "  - {name: a, type: position, frame: tool, target: [1, 2]}\n"
        "  - {name: b, type: joint_position, min: 1, max: 0}\n"
        "  - {name: a, type: wrench, frame: tool, target: 0, gain: -1}\n"
    )
    messages = diagnostics_of(text)
    assert [m.split(": ", 1)[0] for m in messages] == [
        "case.yaml:3:24",
        "case.yaml:3:38",
        "case.yaml:5:52",
        "case.yaml:6:42",
        "case.yaml:7:12",
        "case.yaml:7:59",
    ]


def test_messages_are_sorted_by_position():
    messages = diagnostics_of("taskdsl: 3\nname: 'a b'\ntasks: 5\n")
    positions = [tuple(int(part) for part in m.split(": ", 1)[0].split(":")[1:]) for m in messages]
    assert positions == sorted(positions) and len(positions) == 3


def test_bad_unit_in_one_task_does_not_hide_errors_elsewhere():
    text = (
        "taskdsl: 1\nname: t\ntasks:\n"
        "  - {name: a, type: joint_position, target: 5 mm}\n"
        "  - {name: b, type: joint_position, min: 2, max: 1}\n"
    )
    messages = diagnostics_of(text)
    assert any("case.yaml:4:" in m and "'mm'" in m for m in messages)
    assert any("case.yaml:5:" in m and "min (2) > max (1)" in m for m in messages)


def test_value_that_failed_to_load_gets_no_second_message():
    # The target's unit is wrong; no extra "neither target nor min/max" for the same task.
    messages = diagnostics_of("taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: joint_position, target: 5 N}\n")
    assert len(messages) == 1


def test_missing_file_is_a_spec_error(tmp_path):
    from taskdsl.spec import load_spec

    with pytest.raises(SpecError, match="cannot read spec file"):
        load_spec(tmp_path / "absent.yaml")


def test_yaml_merge_keys_are_resolved():
    text = (
        "taskdsl: 1\nname: t\n"
        "defaults: &defaults {type: joint_position, gain: 2}\n"
        "tasks:\n  - {<<: *defaults, name: a, target: 0}\n"
    )
    # 'defaults' is not a spec key: reported, but the merged task itself is fine.
    messages = diagnostics_of(text)
    assert len(messages) == 1 and "unknown key 'defaults'" in messages[0]


def test_user_errors_never_show_a_traceback(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_bytes(b"taskdsl: 1\nname: t\xff\n")
    script = (
        "import sys\n"
        "from taskdsl.errors import SpecError\n"
        "from taskdsl.spec import load_spec\n"
        "try:\n    load_spec(sys.argv[1])\n"
        "except SpecError as exc:\n    sys.exit(str(exc))\n"
    )
    result = subprocess.run([sys.executable, "-c", script, str(bad)], capture_output=True, text=True)
    assert result.returncode == 1
    assert "Traceback" not in result.stderr
    assert result.stderr.strip() == f"{bad}:2:8: the file is not UTF-8 text (byte 0xff); save it with UTF-8 encoding"
