"""Limits per joint by name, each in its joint's own units (the Panda's prismatic finger in m/s and N),
located errors for unknown joints and units of the wrong kind, and a note when a limit exceeds the file's."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from taskdsl import pipeline
from taskdsl.spec import dump_spec


def _spec(tmp_path: Path, robots_dir: Path, limits: str) -> Path:
    path = tmp_path / "spec.yaml"
    path.write_text(
        "taskdsl: 1\nname: lim\n"
        f"robot: {{urdf: {robots_dir / 'panda_description/urdf/panda.urdf'}}}\n"
        f"limits:\n{limits}"
        "tasks:\n  - {name: reach, priority: 1, type: position, frame: panda_hand_tcp, target: [0.4, 0.1, 0.4], "
        "gain: 1}\n"
    )
    return path


def test_limits_by_joint_name_in_each_joints_units(
    tmp_path: Path, robots_dir: Path, capsys: pytest.CaptureFixture
) -> None:
    path = _spec(
        tmp_path,
        robots_dir,
        "  velocity: {panda_joint1: 90 deg/s, panda_finger_joint1: 50 mm/s, panda_joint7: 200 deg/s}\n"
        "  torque: {panda_finger_joint1: 30 N}\n"
        "  acceleration: {panda_finger_joint1: 2 m/s^2}\n",
    )
    validation = pipeline.validate(path)
    values = {p.name: np.ravel(p.default) for p in validation.hierarchy.parameters.parameters}
    robot = validation.robot
    expected = np.array(robot.velocity_limit)
    expected[[0, 6, 7]] = [np.pi / 2, np.radians(200), 0.05]
    np.testing.assert_allclose(values["limits.velocity"], expected)
    np.testing.assert_allclose(values["limits.torque"][-1], 30.0)
    np.testing.assert_allclose(values["limits.torque"][:-1], robot.torque_limit[:-1])
    np.testing.assert_allclose(values["limits.acceleration"][-1], 2.0)
    err = capsys.readouterr().err
    assert "limits.velocity of 'panda_joint7' (3.491 rad/s) exceeds the robot file's 2.61 rad/s (panda.urdf)" in err
    assert "limits.velocity of 'panda_joint1'" not in err  # 90 deg/s is below the file's 2.175 rad/s
    # Written back and read again: the same limits.
    again = tmp_path / "again.yaml"
    again.write_text(dump_spec(validation.spec))
    assert sorted(pipeline.load(again).limits.by_joint) == sorted(validation.spec.limits.by_joint)


@pytest.mark.parametrize(
    "limits,expected",
    [
        (
            "  velocity: {panda_finger_joint1: 20 deg/s}\n",
            "5:14: velocity limit of 'panda_finger_joint1' is in "
            "rotational units, but 'panda_finger_joint1' is prismatic; give it in m/s",
        ),
        (
            "  torque: {panda_joint2: 5 N}\n",
            "5:12: torque limit of 'panda_joint2' is in linear units, but 'panda_joint2' is revolute; give it in Nm",
        ),
        ("  velocity: {panda_joint9: 1}\n", "5:14: velocity limit for unknown joint 'panda_joint9'; did you mean"),
        ("  velocity: {panda_joint1: 2 m}\n", "5:28: velocity limit of 'panda_joint1': "),
    ],
)
def test_bad_limits_by_joint_are_located(tmp_path: Path, robots_dir: Path, limits: str, expected: str) -> None:
    path = _spec(tmp_path, robots_dir, limits)
    result = subprocess.run(
        [sys.executable, "-m", "taskdsl", "compile", str(path), "-o", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2, result.stderr
    assert f"{path}:{expected}" in result.stderr
    assert not (tmp_path / "out").exists()
