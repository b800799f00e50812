"""A real Dask cluster on 127.0.0.1 for the sweep tests: ``dask scheduler`` and ``dask worker``
processes started here and torn down after."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TABLE2 = ROOT / "specs" / "table2_point_to_point.yaml"
DASK = Path(sys.executable).with_name("dask")
TASKDSL = Path(sys.executable).with_name("taskdsl")


class Cluster:
    """``dask scheduler`` plus ``workers`` single-threaded ``dask worker`` processes (no nanny:
    killing a worker's pid kills that worker)."""

    def __init__(self, folder: Path, workers: int = 2) -> None:
        self.file = folder / "scheduler.json"
        self.processes: list[subprocess.Popen] = []
        log = open(folder / "dask.log", "ab")  # noqa: SIM115
        self.log = log
        self.scheduler = self._start(
            [
                str(DASK),
                "scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--no-dashboard",
                "--scheduler-file",
                str(self.file),
            ]
        )
        deadline = time.monotonic() + 60
        while not self.file.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        self.address = json.loads(self.file.read_text())["address"]
        assert self.address.startswith("tcp://127.0.0.1:")
        self.workers = [
            self._start(
                [
                    str(DASK),
                    "worker",
                    self.address,
                    "--nthreads",
                    "1",
                    "--no-nanny",
                    "--no-dashboard",
                    "--host",
                    "127.0.0.1",
                    "--name",
                    f"w{i}",
                ]
            )
            for i in range(workers)
        ]
        from distributed import Client

        with Client(self.address, timeout="30s") as client:
            client.wait_for_workers(workers, timeout=60)

    def _start(self, argv: list[str]) -> subprocess.Popen:
        process = subprocess.Popen(argv, stdout=self.log, stderr=self.log, start_new_session=True)
        self.processes.append(process)
        return process

    def close(self) -> None:
        for process in reversed(self.processes):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(process.pid, signal.SIGTERM)
        for process in self.processes:
            try:
                process.wait(timeout=5)
            except subprocess.TimeoutExpired:  # e.g. a worker retrying its lost scheduler
                os.killpg(process.pid, signal.SIGKILL)
                process.wait(timeout=10)
        self.log.close()


@pytest.fixture
def make_cluster(tmp_path):
    clusters: list[Cluster] = []

    def make(workers: int = 2) -> Cluster:
        folder = tmp_path / f"cluster{len(clusters)}"
        folder.mkdir()
        clusters.append(Cluster(folder, workers))
        return clusters[-1]

    yield make
    for cluster in clusters:
        cluster.close()
