"""Logs that survive crashes, Ctrl-C and long runs (issues 12.8, 12.9).

A process killed while it writes a log leaves the previous log whole; Ctrl-C writes the
log of the rows simulated so far, marked partial, in place of a previous run's; the log
of a run streamed to disk through the fixed-size window equals the one kept in memory;
a duration whose log cannot be kept is refused, located, before anything is written.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from taskdsl import pipeline
from taskdsl.errors import Interrupted, SpecError
from taskdsl.model import load_robot
from taskdsl.outdir import claim_folder
from taskdsl.sim.log import LOG_CSV, LOG_NPZ, WINDOW_STEPS, SimLog
from taskdsl.sim.run import simulate
from tests.sim.conftest import SPEC_HEAD, HoldController, scene_spec
from tests.sim.test_loop import PythonSide

ROOT = Path(__file__).resolve().parents[2]
TABLE2 = ROOT / "specs" / "table2_point_to_point.yaml"
TABLE3 = ROOT / "specs" / "table3_cup_holding.yaml"
#: Seconds any subprocess of these tests may take before it counts as hung.
TIMEOUT = 120


def _synthetic_log(rows: int, value: float, spec: str = "previous") -> SimLog:
    return SimLog(
        {"t": np.arange(rows) * 0.002, "q": np.full((rows, 7), value)},
        {"spec": spec, "joint_names": [f"j{i}" for i in range(7)], "value": value},
    )


def _csv_rows(path: Path) -> int:
    with open(path) as f:
        return sum(1 for _ in f) - 1  # the header


def _temporaries(folder: Path) -> list[Path]:
    return sorted(folder.glob(".log.*"))


def test_kill_9_while_a_log_is_written_leaves_the_previous_log(tmp_path):
    out = tmp_path / "run"
    writer = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(ROOT)!r})
        from tests.sim.test_log_safety import _synthetic_log
        _synthetic_log(1000, 1.0).save(sys.argv[1])  # the previous run's log
        print("writing", flush=True)
        _synthetic_log(300_000, 2.0, "next").save(sys.argv[1])  # several seconds of CSV
        print("saved", flush=True)
    """)
    proc = subprocess.Popen([sys.executable, "-c", writer, str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "writing"
        deadline = time.monotonic() + TIMEOUT
        while (
            not (out / f".{LOG_CSV}.{proc.pid}.tmp").exists()
            or (out / f".{LOG_CSV}.{proc.pid}.tmp").stat().st_size < 1 << 20
        ):
            assert proc.poll() is None and time.monotonic() < deadline, "the writer ended before it was killed"
            time.sleep(0.02)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=TIMEOUT)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -signal.SIGKILL
    assert _temporaries(out), "the kill came after the writer had finished"
    previous = SimLog.load(out)
    assert previous.meta["value"] == 1.0 and len(previous) == 1000 and np.all(previous["q"] == 1.0)
    assert _csv_rows(out / LOG_CSV) == 1000  # the CSV beside it is the same run's, whole


def test_ctrl_c_writes_the_partial_log_marked(tmp_path):
    out = tmp_path / "run"
    claim_folder(out, "sim")  # a previous taskdsl run's folder (sim --out writes only into its own)
    _synthetic_log(1000, 1.0).save(out)  # ... and its log
    proc = subprocess.Popen(
        [sys.executable, "-m", "taskdsl", "sim", str(TABLE2), "--duration", "600", "--out", str(out), "--no-progress"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    try:
        deadline = time.monotonic() + TIMEOUT
        while not list(out.glob(f".{LOG_NPZ}.*.parts/0000.bin")):  # the run has flushed its first window
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline
            time.sleep(0.05)
        time.sleep(0.3)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=TIMEOUT)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == Interrupted.exit_code == 130, stderr
    assert "Traceback" not in stderr and "interrupted (Ctrl-C) at t = " in stderr
    log = SimLog.load(out)
    meta = log.meta
    assert meta["spec"] == "table2_point_to_point"  # not the previous run's
    assert meta["partial"] and meta["interrupted"] and not meta["completed"]
    stopped = meta["stopped_at"]
    assert WINDOW_STEPS / 500 <= stopped < 600
    assert len(log) == round(stopped * 500) + 1 and log.t[-1] == pytest.approx(stopped)
    assert np.isfinite(log["q"]).all() and np.isfinite(log["qdot_v"]).all()
    assert f"partial: true, interrupted at t = {stopped:.3f} s" in stdout
    assert _csv_rows(out / LOG_CSV) == len(log)
    assert _temporaries(out) == []


def test_streamed_log_equals_the_log_kept_in_memory(tmp_path):
    spec = pipeline.load(TABLE3)  # a push: chunks end at its start and end too
    controller = pipeline.compile(spec, tmp_path / "controller")
    robot = load_robot(spec.robot, spec.base_dir)
    duration = 2.5 * WINDOW_STEPS / 500  # three windows, the last one part full
    streamed = simulate(spec, controller, robot, duration=duration, out_dir=tmp_path / "out", progress=False).log
    in_memory = simulate(spec, controller, robot, duration=duration, progress=False).log
    # The controller called back through Python: its answers are recorded by step number.
    called_back = simulate(
        spec, PythonSide(controller), robot, duration=duration, out_dir=tmp_path / "back", progress=False
    ).log
    assert len(streamed) == len(in_memory) == len(called_back) == round(duration * 500)
    assert list(streamed.arrays) == list(in_memory.arrays) == list(called_back.arrays)
    for key, value in in_memory.arrays.items():
        for other in (streamed, called_back):
            assert other[key].dtype == value.dtype and np.array_equal(other[key], value, equal_nan=True), key
    assert not streamed["q"].flags.writeable  # memory-mapped from log.npz, not read into memory
    assert _temporaries(tmp_path / "out") == []


def test_a_duration_whose_log_cannot_fit_is_refused_located(robot, tmp_path):
    out = tmp_path / "out"
    with pytest.raises(SpecError) as disk:
        simulate(scene_spec("duration: 1 s\n"), HoldController(), robot, duration=1e9, out_dir=out, progress=False)
    assert str(disk.value).startswith("--duration: a 1e+09 s run needs up to ") and "GB are free" in str(disk.value)
    assert not out.exists() or (not (out / LOG_NPZ).exists() and _temporaries(out) == [])

    # Without an output folder the log must fit in memory; the scene's own duration is located.
    spec = scene_spec("duration: 1e7 s\n")
    line = SPEC_HEAD.count("\n") + 2
    with pytest.raises(SpecError) as memory:
        simulate(spec, HoldController(), robot, progress=False)
    message = str(memory.value)
    assert (
        message.startswith(f"scene_test.yaml:{line}:")
        and "kept in memory" in message
        and "give an output folder" in message
    )


def test_the_command_line_refuses_an_impossible_duration(tmp_path):
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "taskdsl",
            "sim",
            str(TABLE2),
            "--duration",
            "1e9",
            "--out",
            str(tmp_path),
            "--no-progress",
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=TIMEOUT,
    )
    assert result.returncode == SpecError.exit_code == 2
    assert result.stderr.startswith("--duration: a 1e+09 s run needs up to ") and "Traceback" not in result.stderr
    assert not (tmp_path / LOG_NPZ).exists() and _temporaries(tmp_path) == []
