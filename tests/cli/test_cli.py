"""The command line as a user runs it: exit codes, located messages, no tracebacks."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import SPECS

TABLE2 = (SPECS / "table2_point_to_point.yaml").read_text()


def run(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "taskdsl", *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=600
    )


def test_validate_a_shipped_spec():
    result = run("validate", SPECS / "table2_point_to_point.yaml")
    assert result.returncode == 0, result.stderr
    assert len(result.stdout.strip().splitlines()) == 1
    assert "4 tasks in 4 levels" in result.stdout


def test_inspect_prints_the_levels():
    result = run("inspect", SPECS / "table3_cup_holding.yaml")
    assert result.returncode == 0, result.stderr
    for text in (
        "level 0 (hard): joint safety bounds",
        "level 1 (priority 1)",
        "stay_in_box [position]",
        "min [0.2, 0.2, 0.4]",
    ):
        assert text in result.stdout


def test_schema_is_json():
    result = run("schema")
    assert result.returncode == 0
    assert json.loads(result.stdout)["type"] == "object"


def _line_col(text: str, needle: str) -> tuple[int, int]:
    for number, line in enumerate(text.splitlines(), start=1):
        if needle in line:
            return number, line.index(needle) + 1
    raise AssertionError(needle)


# Errors found only when the spec is bound to the robot: (edit of Table II, text at the
# reported location, key phrase of the message).
BIND_ERRORS = [
    (
        ("frame: tool\n", "frame: tool0\n"),
        "tool0",
        "unknown frame 'tool0' in task 'contact_force'; available: base_link",
    ),
    (("target: 0, gain: 0.3}", "target: [0, 0], gain: 0.3}"), "target: [0, 0]", "has 2 values; expected 7"),
    (
        (
            "{name: posture, priority: 4, type: joint_position, target: 0, gain: 0.3}",
            "{name: posture, priority: 4, type: joint_position, target: 0, gain: 0.3, subspace: [joint1, elbow]}",
        ),
        "subspace: [joint1",
        "unknown row 'elbow'",
    ),
    (
        (
            "{name: posture, priority: 4, type: joint_position, target: 0, gain: 0.3}",
            "{name: posture, priority: 4, type: expression, "
            "expr: 'position(tool).z - posit(link4).z', min: 0.1, gain: 0.3}",
        ),
        "expr:",
        "unknown function 'posit'",
    ),
    (
        (
            "{name: posture, priority: 4, type: joint_position, target: 0, gain: 0.3}",
            "{name: posture, priority: 4, type: expression, expr: 'position(hand).z', min: 0.1, gain: 0.3}",
        ),
        "expr:",
        "unknown frame 'hand'",
    ),
    (
        (
            "{name: posture, priority: 4, type: joint_position, target: 0, gain: 0.3}",
            "{name: posture, priority: 4, type: expression, expr: 'position(tool).z +', min: 0.1, gain: 0.3}",
        ),
        "expr:",
        "expected a number, name or '(', found the end",
    ),
    (
        (
            "{name: posture, priority: 4, type: joint_position, target: 0, gain: 0.3}",
            "{name: posture, priority: 4, type: expression, expr: '__import__(os)', min: 0.1, gain: 0.3}",
        ),
        "expr:",
        "unknown function '__import__'",
    ),
    (
        (
            "{name: posture, priority: 4, type: joint_position, target: 0, gain: 0.3}",
            "{name: posture, priority: 4, type: joint_position, target: 0, gain: [1, 2]}",
        ),
        "gain: [1, 2]",
        "gain of task 'posture' must be a scalar, 7 values or a 7x7 matrix",
    ),
    (("robot: lwr4", "robot: {urdf: missing.urdf}"), "missing.urdf", "missing.urdf"),
]


@pytest.mark.parametrize("edit, needle, message", BIND_ERRORS, ids=[e[2][:30] for e in BIND_ERRORS])
def test_binding_errors_are_located(tmp_path, edit, needle, message):
    text = TABLE2.replace(*edit)
    assert text != TABLE2
    path = tmp_path / "spec.yaml"
    path.write_text(text)
    result = run("validate", path)
    assert result.returncode == 2, result.stdout
    assert "Traceback" not in result.stderr
    line, _ = _line_col(text, needle)
    first = result.stderr.strip().splitlines()[0]
    assert first.startswith(f"{path}:{line}:"), first
    assert message in result.stderr, result.stderr


def test_several_errors_are_all_reported(tmp_path):
    text = TABLE2.replace("frame: tool\n", "frame: tool0\n").replace(
        "target: 0, gain: 0.3}", "target: [0, 0], gain: 0.3}"
    )
    path = tmp_path / "spec.yaml"
    path.write_text(text)
    result = run("validate", path)
    assert result.returncode == 2
    assert "tool0" in result.stderr and "has 2 values" in result.stderr


def test_compile_command(tmp_path):
    out = tmp_path / "ctl"
    result = run("compile", SPECS / "table2_point_to_point.yaml", "-o", out)
    assert result.returncode == 0, result.stderr
    assert (out / "manifest.json").exists()
    library = Path(result.stdout.splitlines()[0])
    assert library.exists() and library.suffix == ".so"
    for phase in ("load and check", "bind to the robot", "lower tasks", "emit C sources", "build the shared library"):
        assert phase in result.stderr


def test_compile_bad_spec_exits_2_and_writes_nothing(tmp_path):
    path = tmp_path / "spec.yaml"
    path.write_text(TABLE2.replace("type: wrench", "type: wrenchh"))
    out = tmp_path / "ctl"
    result = run("compile", path, "-o", out)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "did you mean" in result.stderr or "wrench" in result.stderr
    assert not out.exists()
