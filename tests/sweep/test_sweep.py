"""taskdsl sweep / tune end to end: real simulations, real Dask processes on 127.0.0.1."""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import subprocess
import time

import pytest

# The sweep extra (pip install -e '.[sweep]'): without it these tests are skipped, not failed.
pytest.importorskip("distributed")
pytest.importorskip("optuna")
pytest.importorskip("pyarrow")

from taskdsl.cli import main  # noqa: E402
from taskdsl.sweep.worker import TIMING_COLUMNS  # noqa: E402

from .conftest import TABLE2, TASKDSL  # noqa: E402

# 2 x 2 grid of the arm's stiffness (1e6 Nm/rad goes unstable: a failed run) and the start pose.
GRID = [
    "--set", "controller.stiffness=200,1e6",
    "--set", "controller.regularization=0.02",
    "--set", "scene.initial=[0.77, -0.54, 0.59, 0.86, 1.36, 1.24, -1.83],[0.7, -0.6, 0.6, 0.9, 1.3, 1.2, -1.8]",
    "--duration", "0.4",
]  # fmt: skip


def outcome(folder, name: str = "results.csv") -> list[dict[str, str]]:
    """A table (default results.csv) without the timing columns."""
    with open(folder / name, newline="") as f:
        return [{k: v for k, v in row.items() if k not in TIMING_COLUMNS} for row in csv.DictReader(f)]


def cli(*args: str, timeout: float = 240) -> subprocess.CompletedProcess:
    return subprocess.run([str(TASKDSL), *args], capture_output=True, text=True, timeout=timeout)


def test_bad_keys_and_values_are_located_errors_and_write_nothing(tmp_path, capsys):
    cases = {
        "controller.regularisation=0.1": "unknown sweep key 'controller.regularisation'; available: controller.",
        "limits.torque=-1": "--set limits.torque: limits.torque: got -1; allowed: values >= 0",
        "scene.initial=[0,0]": "scene.initial: got 2 values; allowed: 7 numbers",
        "reach.gain=abc": "reach.gain: got 'abc'; allowed:",
        "keep_orientation.min=0": "filled from the initial configuration",
        "keep_orientation.target=0": "unknown sweep key 'keep_orientation.target'",
        "controller.strategy=magic": "unknown strategy 'magic'",
        "reach.gain": "expected KEY=VALUES",
        "reach.gain=1,1": "a value is given twice",
        "reach.gain=3:1:0": "START:STOP:N needs",
        "scene.disturbances.0.force=1": "unknown sweep key 'scene.disturbances.0.force'",
    }
    for argument, message in cases.items():
        out = tmp_path / "out"
        assert main(["sweep", str(TABLE2), "--set", argument, "--workers", "0", "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert message in err, err
        assert "Traceback" not in err
        assert not out.exists()
    assert main(["sweep", str(TABLE2), "--random", "reach.gain=1:3", "--workers", "0", "--out", str(out)]) == 2
    assert "--samples" in capsys.readouterr().err
    assert main(["sweep", str(TABLE2), "--set", "reach.gain=1", "--workers", "0"]) == 2
    assert "--out: --out DIR is required" in capsys.readouterr().err
    assert main(["sweep", str(TABLE2), "--list-keys"]) == 0
    listed = capsys.readouterr().out.splitlines()
    assert any(line.split()[:3] == ["reach.gain", "parameter", "3x3"] for line in listed)
    assert any(line.split()[:2] == ["controller.strategy", "code"] for line in listed)
    assert not any(line.startswith("keep_orientation.min") for line in listed)
    assert main(["sweep", str(TABLE2), "--metric", "jerkiness", "--workers", "0", "--out", str(out)]) == 2
    assert "--metric: unknown metric 'jerkiness'; available:" in capsys.readouterr().err
    assert main(["sweep", str(TABLE2), "--workers", "0", "--out", "."]) == 2
    assert "is the current folder" in capsys.readouterr().err
    assert main(["sweep", str(TABLE2), "--workers", "0", "--resume", "--out", str(out)]) == 2
    assert "holds no sweep to resume" in capsys.readouterr().err
    assert main(["sweep", str(TABLE2), "--scheduler", "localhost", "--out", str(out)]) == 2
    assert "--scheduler: 'localhost': expected a scheduler address" in capsys.readouterr().err
    assert not out.exists()


def test_results_identical_serial_two_local_workers_and_a_dask_cluster(tmp_path, make_cluster):
    serial, local, remote = tmp_path / "serial", tmp_path / "local", tmp_path / "remote"
    assert main(["sweep", str(TABLE2), *GRID, "--workers", "0", "--no-progress", "--out", str(serial)]) == 0
    done = cli("sweep", str(TABLE2), *GRID, "--workers", "2", "--out", str(local))
    assert done.returncode == 0, done.stderr
    assert "ETA" in done.stderr  # the progress bar
    cluster = make_cluster(2)
    done = cli("sweep", str(TABLE2), *GRID, "--scheduler", cluster.address, "--out", str(remote))
    assert done.returncode == 0, done.stderr
    rows = outcome(serial)
    assert [r["status"] for r in rows] == ["ok", "ok", "failed", "failed"]
    assert all("went unstable at t = " in r["error"] for r in rows[2:])
    assert all(0 < float(r["sim_time"]) < 0.4 and r["jerk"] != "nan" for r in rows[2:])  # scored on the partial log
    assert outcome(local) == rows
    assert outcome(remote) == rows
    # The runs differ (the keys reach the simulation) and the workers both took part.
    assert len({r["posture.final_error"] for r in rows}) == 4
    with open(remote / "results.csv", newline="") as f:
        assert len({row["worker"] for row in csv.DictReader(f)}) == 2
    # Keys are columns, with the run's seed; Parquet holds the same values, bit for bit.
    import pyarrow.parquet as pq

    table = pq.read_table(serial / "results.parquet").to_pylist()
    assert [r["controller.stiffness"] for r in table] == [200.0, 200.0, 1e6, 1e6]
    assert [r["controller.regularization"] for r in table] == [0.02] * 4
    assert json.loads(table[1]["scene.initial"]) == [0.7, -0.6, 0.6, 0.9, 1.3, 1.2, -1.8]
    for from_csv, from_parquet in zip(rows, table, strict=True):
        for column in ("seed", "jerk", "reach.final_error", "violation.torque", "status.OK"):
            value = float(from_parquet[column])
            assert (math.isnan(value) and from_csv[column] == "nan") or float(from_csv[column]) == value
    assert (serial / "summary.png").stat().st_size > 10_000


def runs_on(observer, address: str) -> set[int]:
    """The sweep runs (not the shared-argument tasks) the scheduler has given the worker at ``address``."""
    keys = (str(k).split("-") for k in observer.processing().get(address, []))
    return {int(parts[2]) for parts in keys if parts[:2] == ["taskdsl", "run"] and parts[2].isdigit()}


def test_a_worker_killed_mid_sweep_loses_no_run(tmp_path, make_cluster):
    from distributed import Client

    cluster = make_cluster(2)
    victim = cluster.workers[0].pid
    out = tmp_path / "killed"
    argv = [str(TASKDSL), "sweep", str(TABLE2), "--set", "reach.gain=0.5:3:8", "--duration", "1.5",
            "--scheduler", cluster.address, "--out", str(out)]  # fmt: skip
    sweep = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    journal = out / "runs.jsonl"
    with Client(cluster.address, timeout="30s") as observer:
        victim_address = next(a for a, w in observer.scheduler_info()["workers"].items() if w["name"] == "w0")
        deadline = time.monotonic() + 120
        # Mid-sweep (a run has finished), wait for a run given to the victim after that: it
        # starts now or queues behind one that just started, so the victim is busy for a
        # whole run (about 0.1 s). The runs it held at the first journal line may be about
        # to finish and be gathered from it before the kill lands.
        while time.monotonic() < deadline and not (journal.exists() and journal.read_text().count("\n") >= 1):
            time.sleep(0.01)
        held = runs_on(observer, victim_address)
        while time.monotonic() < deadline and not runs_on(observer, victim_address) - held:
            time.sleep(0.01)
        # Frozen, the victim finishes nothing more; the pause lets the scheduler take in what
        # it sent before, so the runs it holds now are the ones the kill takes.
        os.killpg(victim, signal.SIGSTOP)
        time.sleep(0.2)
        in_flight = runs_on(observer, victim_address)
        assert in_flight, sweep.communicate(timeout=60)
        os.killpg(victim, signal.SIGKILL)
        cluster.workers[0].wait(timeout=20)
    stdout, stderr = sweep.communicate(timeout=240)
    assert sweep.returncode == 0, stderr
    rows = outcome(out)
    assert [int(r["run"]) for r in rows] == list(range(8))
    assert {r["status"] for r in rows} == {"ok"}, [r["error"] for r in rows]
    with open(out / "results.csv", newline="") as f:
        ran_on = {int(r["run"]): r["worker"] for r in csv.DictReader(f)}
    survivor = f":{cluster.workers[1].pid}"
    assert all(ran_on[i].endswith(survivor) for i in in_flight)  # the lost runs were run again elsewhere


def test_ctrl_c_keeps_finished_rows_and_resume_completes_them(tmp_path):
    """Ctrl-C as a terminal sends it: SIGINT to the whole process group (driver and local workers)."""
    reference, out = tmp_path / "reference", tmp_path / "interrupted"
    argv = ["sweep", str(TABLE2), "--set", "reach.gain=0.5:3:8", "--duration", "0.6"]
    assert main([*argv, "--workers", "0", "--no-progress", "--out", str(reference)]) == 0
    sweep = subprocess.Popen(
        [str(TASKDSL), *argv, "--workers", "2", "--out", str(out)], stderr=subprocess.PIPE, text=True,
        start_new_session=True,
    )  # fmt: skip
    journal = out / "runs.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (journal.exists() and journal.read_text().count("\n") >= 2):
        time.sleep(0.02)
    os.killpg(sweep.pid, signal.SIGINT)
    _, stderr = sweep.communicate(timeout=120)
    assert sweep.returncode == 130, stderr
    assert "--resume" in stderr and "Traceback" not in stderr, stderr
    kept = outcome(out)
    assert 2 <= len(kept) < 8
    assert all(row in outcome(reference) for row in kept)
    # Without --resume the earlier sweep is not overwritten; with it, the rest runs (here serially).
    again = cli(*argv, "--workers", "0", "--out", str(out))
    assert again.returncode == 2 and "give --resume" in again.stderr
    assert outcome(out) == kept
    resumed = cli(*argv, "--workers", "0", "--resume", "--out", str(out))
    assert resumed.returncode == 0, resumed.stderr
    assert outcome(out) == outcome(reference)
    other = cli(*argv[:3], "reach.gain=1,2", *argv[4:], "--resume", "--out", str(out))
    assert other.returncode == 2 and "another plan" in other.stderr


def test_tune_on_the_cluster_writes_the_best_spec_and_the_study(tmp_path, make_cluster):
    cluster = make_cluster(2)
    study = [  # minimized by default
        "tune", str(TABLE2), "--objective", "reach.final_error", "--param", "reach.gain=0.5:5",
        "--trials", "4", "--constraint", "violations == 0", "--duration", "0.6",
    ]  # fmt: skip
    out, serial = tmp_path / "tune", tmp_path / "tune-serial"
    done = cli(*study, "--scheduler", cluster.address, "--out", str(out))
    assert done.returncode == 0, done.stderr
    trials = outcome(out, "study.csv")
    assert [int(t["trial"]) for t in trials] == [0, 1, 2, 3]
    assert list(trials[0])[:4] == ["trial", "objective", "feasible", "run"]
    assert len({t["reach.gain"] for t in trials}) == 4
    feasible = [t for t in trials if t["feasible"] == "True"]
    best = min(feasible, key=lambda t: float(t["objective"]))
    assert float(best["objective"]) == float(best["reach.final_error"])
    text = (out / "best_spec.yaml").read_text()
    from taskdsl.spec import loads_spec

    tuned = loads_spec(text)
    assert next(t for t in tuned.tasks if t.name == "reach").gain == float(best["reach.gain"])
    assert f"trial {best['trial']}" in text
    assert json.loads((out / "plan.json").read_text())["options"]["tune"] == "reach.final_error"
    # The same study serially: the same trials (the sampler is told in trial order).
    done = cli(*study, "--workers", "0", "--out", str(serial))
    assert done.returncode == 0, done.stderr
    assert outcome(serial, "study.csv") == trials


def test_scene_disturbances_seeds_and_pushes(tmp_path):
    """table3: a disturbance's force swept, two seeds per point, one random push per run."""
    out = tmp_path / "mc"
    spec = TABLE2.with_name("table3_cup_holding.yaml")
    argv = ["sweep", str(spec), "--set", "scene.disturbances.0.force=[0, 0, 0],[15, 15, 0]", "--seeds", "2",
            "--pushes", "random:1", "--duration", "0.6", "--workers", "0", "--no-progress", "--keep-logs",
            "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    rows = outcome(out)
    assert {r["status"] for r in rows} == {"ok"}, [r["error"] for r in rows]
    assert [r["scene.disturbances.0.force"] for r in rows] == ["[0.0, 0.0, 0.0]"] * 2 + ["[15.0, 15.0, 0.0]"] * 2
    assert json.loads((out / "plan.json").read_text())["push_body"] == "link7"  # the link, not the tool's body
    pushes = [json.loads(r["pushes"]) for r in rows]
    assert all(len(p) == 1 and 5 <= math.dist(p[0][:3], (0, 0, 0)) <= 20 for p in pushes)
    assert len({r["seed"] for r in rows}) == 4 and len({json.dumps(p) for p in pushes}) == 4
    # Each push (and the swept force) reaches the arm: four different outcomes.
    assert len({r["compliance.final_error"] for r in rows}) == 4
    assert sorted(p.parent.name for p in (out / "logs").glob("run-*/log.npz")) == [f"run-{i}" for i in range(4)]
    assert main([*argv[:-1], str(tmp_path / "bad"), "--set", "scene.disturbances.0.force=[1, 2]"]) == 2


def test_local_cluster_listens_on_loopback_only():
    """The scheduler, its HTTP endpoint (health and metrics; the dashboard is off), the nannies
    and the workers: every listening socket of this process and its children is on 127.0.0.1."""
    import psutil

    from taskdsl.sweep.execute import dask_client

    with dask_client(1, None) as client:
        info = client.scheduler_info()
        assert client.scheduler.address.startswith("tcp://127.0.0.1:")
        assert all(address.startswith("tcp://127.0.0.1:") for address in info["workers"])
        me = psutil.Process()
        pids = {me.pid, *(child.pid for child in me.children(recursive=True))}
        listening = [
            c.laddr for c in psutil.net_connections(kind="inet") if c.status == psutil.CONN_LISTEN and c.pid in pids
        ]
        assert len(listening) >= 3  # scheduler, its HTTP endpoint, nanny, worker
        assert {address.ip for address in listening} == {"127.0.0.1"}, listening


def test_only_code_keys_compile_one_controller_per_variant(tmp_path):
    """Runtime and scene keys share the spec's controller; each strategy is one more build."""
    out = tmp_path / "variants"
    done = cli(
        "sweep", str(TABLE2), "--set", "controller.strategy=cascade,hqp", "--set", "reach.gain=1,3",
        "--set", "posture.priority=4", "--duration", "0.3", "--workers", "0", "--out", str(out),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    built = [line for line in done.stderr.splitlines() if line.startswith(("taskdsl: done: ", "taskdsl: up to date: "))]
    assert len(built) == 2, built  # cascade is the spec's own strategy: its controller; hqp: one more
    rows = outcome(out)
    assert [(r["controller.strategy"], r["reach.gain"], r["variant"]) for r in rows] == [
        ("cascade", "1.0", "0"), ("cascade", "3.0", "0"), ("hqp", "1.0", "1"), ("hqp", "3.0", "1"),
    ]  # fmt: skip
    assert {r["status"] for r in rows} == {"ok"}
    assert rows[0]["reach.final_error"] != rows[2]["reach.final_error"]  # the strategy reaches the run


def test_a_worker_without_the_compile_folder_writes_the_shipped_one_once(tmp_path, monkeypatch):
    """What a worker on another machine does: the driver's folder is not there."""
    import dataclasses

    from taskdsl.runtime import Controller
    from taskdsl.sweep import worker
    from taskdsl.sweep.driver import compile_variants, prepare

    prepared = prepare(TABLE2)
    prepared.variants = [prepared.spec]
    compile_variants(prepared, progress=False)
    shipped = dataclasses.replace(worker.Shipped.of(prepared.folders[0]), origin=str(tmp_path / "elsewhere"))
    monkeypatch.setenv("TASKDSL_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(worker, "_folders", {})
    folder = shipped.folder()
    assert folder == tmp_path / "cache" / "sweep" / f"shipped-{shipped.digest[:16]}"
    assert sorted(p.name for p in folder.iterdir()) == sorted(shipped.files)
    controller = Controller(folder)  # checks the library against the manifest's sha256
    assert controller.manifest["spec_digest"] == shipped.digest
    assert controller.step([0.1] * 7, [0.1] * 7).status in (0, -7)
    # Another worker process of that machine finds it: nothing more is written.
    monkeypatch.setattr(worker, "_folders", {})
    assert shipped.folder() == folder
    assert [p.name for p in folder.parent.iterdir()] == [folder.name]
