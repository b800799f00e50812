"""The measures of a log (taskdsl.sim.metrics) on hand-made logs whose answers are known."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from taskdsl.sim.log import SimLog
from taskdsl.sim.metrics import (
    final_task_error,
    limit_violations,
    log_metrics,
    status_counts,
    task_entered_at,
    task_inside_fraction,
)

RATE = 100.0
ROWS = 10


def hand_made_log(rows: int = ROWS) -> SimLog:
    """Two joints at 100 Hz; task ``reach`` (one row, target 1) rises 0.2 per step from 0 and
    stays at 1 from row 5; joint 0's velocity reaches 1.5 (limit 1) at row 3; two steps
    report status 2."""
    t = np.arange(rows) / RATE
    value = np.minimum(0.2 * np.arange(rows), 1.0)[:, None]
    qdot_v = np.zeros((rows, 2))
    if rows > 3:
        qdot_v[3, 0] = 1.5
    status = np.zeros(rows, dtype=np.int32)
    status[1:3] = 2
    arrays = {
        "t": t,
        "q_v": np.zeros((rows, 2)),
        "qdot_v": qdot_v,
        "tau_impedance": np.zeros((rows, 2)),
        "status": status[:rows],
        "task/reach/value": value,
        "task/reach/lower": np.ones((rows, 1)),
        "task/reach/upper": np.ones((rows, 1)),
    }
    meta = {
        "rate": RATE,
        "joint_names": ["j1", "j2"],
        "task_names": ["reach"],
        "completed": True,
        "limits": {
            "position_lower": [-1.0, -1.0],
            "position_upper": [1.0, 1.0],
            "velocity": [1.0, 1.0],
            "acceleration": [1e6, 1e6],
            "torque": [10.0, 10.0],
        },
    }
    return SimLog(arrays, meta)


def test_task_measures():
    log = hand_made_log()
    assert final_task_error(log, "reach") == 0.0
    assert task_inside_fraction(log, "reach") == pytest.approx(0.5)  # rows 5..9
    assert task_entered_at(log, "reach") == pytest.approx(5 / RATE)


def test_limit_violations_and_status_counts():
    log = hand_made_log()
    assert limit_violations(log) == {
        "position": 0.0,
        "velocity": pytest.approx(0.5),
        "acceleration": 0.0,
        "torque": 0.0,
    }
    assert status_counts(log) == {0: ROWS - 2, 2: 2}


def test_log_metrics_is_json_and_agrees_with_the_single_measures():
    log = hand_made_log()
    metrics = log_metrics(log)
    assert json.loads(json.dumps(metrics)) == metrics
    assert metrics["sim_time"] == pytest.approx(ROWS / RATE) and metrics["completed"] is True
    assert metrics["tasks"]["reach"] == {
        "final_error": 0.0,
        "inside_fraction": task_inside_fraction(log, "reach"),
        "entered_at": task_entered_at(log, "reach"),
    }
    assert metrics["violations"] == limit_violations(log)
    assert metrics["status_counts"] == {"0": ROWS - 2, "2": 2}
    assert len(metrics["jerk_per_joint"]) == 2 and metrics["jerk"] == pytest.approx(sum(metrics["jerk_per_joint"]))


def test_an_empty_log_has_no_values_not_errors():
    metrics = log_metrics(hand_made_log(rows=0))
    assert math.isnan(metrics["tasks"]["reach"]["final_error"])
    assert metrics["tasks"]["reach"]["entered_at"] is None
    assert math.isnan(metrics["jerk"]) and metrics["status_counts"] == {}
