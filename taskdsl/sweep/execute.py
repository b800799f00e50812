"""Running a sweep's runs: serially in this process, or on Dask distributed.

``workers=0`` runs serially; ``workers=W`` starts a :class:`distributed.LocalCluster` of W
single-threaded worker processes bound to 127.0.0.1 with the dashboard off; ``scheduler``
connects to a running cluster (``dask scheduler`` / ``dask worker``). Each run is one Dask
task; a worker that dies takes its running task with it and the scheduler gives it to
another worker (``distributed.scheduler.allowed-failures`` times, 3 by default), so no run
is lost. A task that still cannot finish (every attempt killed its worker) comes back as an
``error`` row.
"""

from __future__ import annotations

import contextlib
import re
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from taskdsl.errors import Location, SpecError, TaskdslError, ToolchainError
from taskdsl.sweep.worker import ERROR, base_row, empty_metrics, execute_run

_ADDRESS = re.compile(r"^(tcp|tls|inproc|ucx)://[^\s/]+$")
_WIDTH = 30


class RunProgress:
    """``sweep [####......] 12/40 runs, 1 failed, 0:12 elapsed, ETA 0:31`` on stderr (a
    redrawn line on a terminal, a line per tenth otherwise)."""

    def __init__(self, total: int, done: int = 0, *, enabled: bool = True, label: str = "sweep") -> None:
        self.total, self.done, self.failed = max(total, 1), done, 0
        self._first = done
        self.enabled, self.label = enabled, label
        self.tty = enabled and sys.stderr.isatty()
        self._start = time.perf_counter()
        self._tenth = -1
        self.draw()

    def update(self, ok: bool) -> None:
        self.done += 1
        self.failed += 0 if ok else 1
        self.draw()

    def draw(self) -> None:
        if not self.enabled:
            return
        fraction = min(self.done / self.total, 1.0)
        elapsed = time.perf_counter() - self._start
        made = self.done - self._first
        eta = _clock(elapsed / made * (self.total - self.done)) if made else "?"
        filled = int(round(fraction * _WIDTH))
        line = (
            f"{self.label} [{'#' * filled}{'.' * (_WIDTH - filled)}] {self.done}/{self.total} runs, "
            f"{self.failed} failed, {_clock(elapsed)} elapsed, ETA {eta}"
        )
        if self.tty:
            sys.stderr.write("\r" + line + ("\n" if self.done >= self.total else ""))
        elif int(fraction * 10) > self._tenth:
            self._tenth = int(fraction * 10)
            sys.stderr.write(line + "\n")
        sys.stderr.flush()

    def close(self) -> None:
        if self.tty and self.done < self.total:
            sys.stderr.write("\n")


def _clock(seconds: float) -> str:
    seconds = int(round(seconds))
    return (
        f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"
        if seconds >= 3600
        else f"{seconds // 60}:{seconds % 60:02d}"
    )


def check_scheduler(address: str | None) -> None:
    if address is not None and not _ADDRESS.match(address):
        raise SpecError(
            f"'{address}': expected a scheduler address such as tcp://127.0.0.1:8786", Location("--scheduler")
        )


@contextlib.contextmanager
def _children_ignore_ctrl_c() -> Iterator[None]:
    """Worker processes started inside inherit an ignored SIGINT (it survives exec): Ctrl-C in
    the terminal reaches the whole process group, and the driver alone should handle it (it
    keeps the finished rows and shuts the cluster down) instead of every worker printing a
    traceback. Only the main thread can change signal handlers."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


@contextlib.contextmanager
def dask_client(workers: int, scheduler: str | None) -> Iterator[Any]:
    """A Dask client: of the cluster at ``scheduler``, or of a new loopback LocalCluster."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ToolchainError("taskdsl sweep needs Dask distributed: pip install 'taskdsl[sweep]'") from None
    with contextlib.ExitStack() as stack:
        if scheduler is not None:
            try:
                client = stack.enter_context(Client(scheduler, timeout="20s"))
            except OSError as exc:  # TimeoutError included: nothing listens there, or not Dask
                raise TaskdslError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        else:
            with _children_ignore_ctrl_c():
                cluster = LocalCluster(
                    n_workers=workers,
                    threads_per_worker=1,
                    processes=True,
                    host="127.0.0.1",
                    dashboard_address=None,
                    silence_logs=40,  # errors only: the progress bar is the sweep's output
                )
            stack.enter_context(cluster)
            client = stack.enter_context(Client(cluster))
        yield client


def run_serial(tasks: Sequence[tuple], on_row: Callable[[dict], None]) -> None:
    """Run each task in this process, in order."""
    for args in tasks:
        on_row(execute_run(*args))


def _same(value: Any) -> Any:
    return value


def run_on_dask(client, tasks: Sequence[tuple], on_row: Callable[[dict], None], *, tag: str = "run") -> None:
    """Submit every task to ``client`` and hand each row to ``on_row`` as it finishes.

    The arguments the tasks share (the spec, the keys, the shipped controller) go to the
    cluster once, as the results of small tasks that return them: unlike scattered data,
    such a result is recomputed when the worker holding it dies, so a killed worker never
    strands the runs that depend on it.
    """
    from distributed import as_completed

    shared: dict[int, Any] = {}

    def scattered(value: Any) -> Any:
        if id(value) not in shared:
            shared[id(value)] = client.submit(_same, value, key=f"taskdsl-{tag}-shared-{time.time_ns()}", pure=False)
        return shared[id(value)]

    futures = {}
    for args in tasks:
        spec, run, keys, source, *rest = args
        future = client.submit(
            execute_run,
            scattered(spec),
            run,
            scattered(keys),
            scattered(source),
            *rest,
            key=f"taskdsl-{tag}-{run.index}-{time.time_ns()}",
            pure=False,
        )
        futures[future] = (spec, run)
    try:
        for future in as_completed(futures):
            spec, run = futures[future]
            try:
                row = future.result()
            except Exception as exc:  # noqa: BLE001  (e.g. KilledWorker: every attempt lost its worker)
                row = base_row(run)
                row.update(empty_metrics([t.name for t in spec.tasks]))
                row.update({"status": ERROR, "error": f"{type(exc).__name__}: {exc}"})
            on_row(row)
    finally:
        for future in futures:
            future.cancel()
