"""What a run leaves behind: log files, the summary table, plots, the video, the progress
bar, and the ``taskdsl sim`` command."""

from __future__ import annotations

import io

import numpy as np
import pytest

from taskdsl.errors import SimulationError
from taskdsl.sim.log import SimLog
from taskdsl.sim.progress import Progress
from taskdsl.sim.run import simulate
from taskdsl.sim.summary import entered_at, format_summary, limit_rows
from tests.sim.conftest import Q_FRONT, HoldController, scene_spec

INITIAL = "initial: [" + ", ".join(repr(float(v)) for v in Q_FRONT) + "]\n"


@pytest.fixture(scope="module")
def short_run(robot, tmp_path_factory):
    """0.5 s of a stand-in controller sweeping joint 1 at 0.2 rad/s."""
    out = tmp_path_factory.mktemp("short_run")
    sweep = np.array([0.2, 0, 0, 0, 0, 0, 0])
    spec = scene_spec(INITIAL + "duration: 0.5 s\ntool: {frame: tool, type: sphere, size: 0.02}\n")
    return simulate(spec, HoldController(qdot_v=lambda k, q, q_v: sweep), robot, out_dir=out, progress=False), out


def test_log_roundtrip_and_csv(short_run):
    result, out = short_run
    saved = SimLog.load(out / "log.npz")
    for key, value in result.log.arrays.items():
        assert np.array_equal(saved[key], value, equal_nan=True), key
    assert saved.meta == result.log.meta
    lines = (out / "log.csv").read_text().splitlines()
    header = lines[0].split(",")
    assert len(lines) == 1 + len(result.log)
    for column in (
        "t",
        "q_v[joint7]",
        "qdot_v[joint1]",
        "tau[joint3]",
        "wrench_measured[fx]",
        "wrench_estimate[tz]",
        "tool_position[z]",
        "status",
        "task/hold/value[0]",
        "slack/0[0]",
    ):
        assert column in header, column
    row = np.array(lines[-1].split(","), dtype=float)
    assert row[header.index("t")] == pytest.approx(result.log.t[-1])


def test_summary_table(short_run):
    text = format_summary(short_run[0].log)
    assert text.startswith("scene_test: 0.500 s simulated (completed)")
    for piece in (
        "task",
        "hold",
        "entered bounds at",
        "velocity qdot_v [rad/s]",
        "static torque K(q_v - q) [Nm]",
        "controller status: ok",
    ):
        assert piece in text, piece


def test_entered_at_and_violations():
    t = np.arange(10) * 0.1
    value = np.array([[3.0], [2.0], [1.2], [1.0005], [0.9], [1.0], [1.0], [1.0], [1.0], [1.0]])
    ones = np.ones_like(value)
    assert entered_at(t, value, ones, ones) == pytest.approx(0.5)  # 0.9 is out, from 0.5 s on inside
    assert entered_at(t, value, 0 * ones, 5 * ones) == 0.0
    assert entered_at(t, value[:5], ones[:5], ones[:5]) is None
    qdot_v = np.zeros((10, 2))
    qdot_v[4, 1] = 0.5  # velocity limit 0.4 and an acceleration step of 0.5 / 0.002 = 250 > 100
    log = SimLog(
        {"t": t, "q_v": np.zeros((10, 2)), "qdot_v": qdot_v, "tau_impedance": np.full((10, 2), 3.0)},
        {
            "rate": 500.0,
            "joint_names": ["a", "b"],
            "limits": {
                "position_lower": [-1, -1],
                "position_upper": [1, 1],
                "velocity": [0.4, 0.4],
                "acceleration": [100, 100],
                "torque": [2.5, 5],
            },
        },
    )
    rows = {r.name: r for r in limit_rows(log)}
    assert rows["velocity qdot_v"].max_violation == pytest.approx(0.1) and rows["velocity qdot_v"].worst_joint == "b"
    assert rows["acceleration of q_v"].max_violation == pytest.approx(150.0)
    assert (
        rows["static torque K(q_v - q)"].max_violation == pytest.approx(0.5)
        and rows["static torque K(q_v - q)"].worst_joint == "a"
    )
    assert rows["position q_v"].max_violation == 0.0


def test_plots(short_run, tmp_path):
    from taskdsl.sim.plot import plot_log

    written = plot_log(short_run[0].log, tmp_path)
    assert [p.name for p in written] == ["tasks.png", "joints.png", "wrench.png"]
    for p in written:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000


def test_progress_bar_without_terminal():
    stream = io.StringIO()
    bar = Progress(2.0, stream=stream)
    for k in range(1001):
        bar.update(k * 0.002)
    bar.close()
    lines = stream.getvalue().splitlines()
    assert len(lines) == 11 and lines[-1].startswith("sim [" + "#" * 30 + "] 100.0%")
    silent = io.StringIO()
    Progress(1.0, enabled=False, stream=silent).update(0.5)
    assert silent.getvalue() == ""


def test_video_headless(robot, tmp_path):
    spec = scene_spec(INITIAL + "duration: 0.4 s\ntool: {frame: tool, type: sphere, size: 0.02}\n")
    try:
        result = simulate(spec, HoldController(), robot, out_dir=tmp_path, progress=False, video=True)
    except SimulationError as exc:
        if "cannot render offscreen" in str(exc):
            pytest.skip(f"no offscreen GL here: {exc}")
        raise
    import imageio.v2 as imageio

    assert result.video_path == tmp_path / "video.mp4"
    reader = imageio.get_reader(str(result.video_path))
    frames = [frame for frame in reader]
    reader.close()
    assert len(frames) == 13  # 30 fps over 0.4 s, both ends included
    assert frames[0].shape == (368, 640, 3) and frames[0].std() > 5.0  # not a blank image


def test_viewer_needs_a_display(robot, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(SimulationError, match="--viewer needs a display"):
        simulate(scene_spec("duration: 0.1 s\n"), HoldController(), robot, progress=False, viewer=True)
