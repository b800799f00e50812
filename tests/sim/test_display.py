"""Displays that tell the truth (issue 11.5): open bound sides shown and measured as open,
position limits shown as ranges, axes scaled to the data, the acceleration limit the
controller enforces, and a partial run marked as such."""

from __future__ import annotations

import numpy as np
import pytest

from taskdsl import pipeline
from taskdsl.levels.hierarchy import DEFAULT_ACCELERATION
from taskdsl.sim.log import SimLog
from taskdsl.sim.measurements import effective_limits
from taskdsl.sim.plot import MAX_POINTS, envelope, figures
from taskdsl.sim.summary import entered_at, format_summary, limit_rows, task_rows
from taskdsl.tasks.base import QP_INFINITY
from tests.sim.conftest import scene_spec

RATE = 500.0
ROWS = 500
T = np.arange(ROWS) / RATE
#: The task starts above its one-sided upper bound and enters it here.
ENTRY = 0.182


def _log(lower_limit=-3.07, upper_limit=-0.07, **meta) -> SimLog:
    """Two joints, one task ``below`` with only an upper bound (0.5), stored as the
    compiler stores an open side (-1e30)."""
    value = np.where(T < ENTRY, 0.8, 0.4)[:, None]
    arrays = {
        "t": T,
        "q_v": np.full((ROWS, 2), -1.0),
        "qdot_v": np.zeros((ROWS, 2)),
        "tau_impedance": np.zeros((ROWS, 2)),
        "status": np.zeros(ROWS, dtype=np.int32),
        "task/below/value": value,
        "task/below/lower": np.full((ROWS, 1), -QP_INFINITY),
        "task/below/upper": np.full((ROWS, 1), 0.5),
    }
    meta = {
        "spec": "display",
        "rate": RATE,
        "joint_names": ["a", "b"],
        "task_names": ["below"],
        "completed": True,
        "limits": {
            "position_lower": [lower_limit] * 2,
            "position_upper": [upper_limit] * 2,
            "velocity": [1.0] * 2,
            "acceleration": [DEFAULT_ACCELERATION] * 2,
            "torque": [10.0] * 2,
        },
        **meta,
    }
    return SimLog(arrays, meta)


def test_a_one_sided_bound_is_entered_at_its_finite_side():
    log = _log()
    value, lower, upper = log.task("below")
    # Against 1e30 the tolerance was 1e27 and the task counted as inside from t = 0.
    assert entered_at(log.t, value, lower, upper) == pytest.approx(ENTRY)
    assert task_rows(log)[0].entered_at == pytest.approx(ENTRY)


def test_the_summary_shows_open_sides_and_position_ranges():
    text = format_summary(_log())
    row = next(line for line in text.splitlines() if line.startswith("below"))
    assert row.split()[1:4] == ["0.4", "-inf", "0.5"] and f"{ENTRY:.3f} s" in row
    assert "1e+30" not in text and "1e30" not in text
    position = next(line for line in text.splitlines() if line.startswith("position q_v"))
    assert "[-3.07, -0.07] (all)" in position and "3.07 (all)" not in position.replace("[-3.07, -0.07] (all)", "")
    assert limit_rows(_log())[0].max_violation == 0.0  # q_v = -1 lies inside [-3.07, -0.07]


def test_a_partial_run_is_marked_in_the_summary():
    text = format_summary(
        _log(
            completed=False,
            partial=True,
            interrupted=True,
            stopped_at=0.998,
            duration=60.0,
            error="interrupted (Ctrl-C) at t = 0.998 s",
        )
    )
    assert "STOPPED: interrupted (Ctrl-C) at t = 0.998 s" in text.splitlines()[0]
    assert "partial: true, interrupted at t = 0.998 s of 60 s" in text


def test_the_task_plot_scales_to_the_data_and_the_finite_bounds():
    axis = figures(_log())["tasks.png"].axes[0]
    low, high = axis.get_ylim()
    assert -1.0 < low < 0.4 and 0.8 < high < 2.0  # not +-1e30


def test_a_long_curve_is_drawn_as_its_envelope():
    t = np.arange(1_000_003) / RATE
    y = np.sin(t)
    y[777_777] = 5.0  # one spike, kept
    y[123_456] = np.nan  # a stopped run's NaN does not hide its bucket
    times, values = envelope(t, y)
    assert len(times) == len(values) <= MAX_POINTS
    assert np.nanmax(values) == 5.0 and np.nanmin(values) == pytest.approx(-1.0, abs=1e-6)
    assert np.all(np.diff(times) >= 0) and times[0] == 0.0


def test_the_logged_acceleration_limit_is_the_one_the_controller_enforces(robot, tmp_path):
    spec = scene_spec("duration: 0.1 s\n")  # no limits.acceleration
    assert spec.limits.acceleration is None
    controller = pipeline.compile(spec, tmp_path / "controller")
    enforced = controller.parameter("limits.acceleration").reshape(-1)
    logged = effective_limits(spec, robot)["acceleration"]
    assert np.all(enforced == DEFAULT_ACCELERATION) and logged == enforced.tolist()
