"""One run of a sweep, as a worker executes it (in a Dask worker process or serially).

A worker receives the compiled controller once, as its folder's bytes (:class:`Shipped`),
finds or writes it on its machine on first use and loads a fresh
:class:`~taskdsl.runtime.Controller` from it for every run: the C workspace warm-starts
each QP level from the previous step's working set, so reusing one across runs would make
a run depend on the runs before it on that worker. The robot model is loaded once per
worker process.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from taskdsl.errors import SimulationError
from taskdsl.resources import cache_dir
from taskdsl.runtime import Controller
from taskdsl.spec import Spec
from taskdsl.sweep.keys import (
    PARAMETER,
    TARGET,
    Key,
    Value,
    limits_variant,
    parameter_block,
    scene_variant,
    touches_simulation,
)
from taskdsl.sweep.metrics import metric_columns, run_metrics, step_time_us
from taskdsl.sweep.plan import Run

#: Columns that measure time or place, not the run's outcome: they differ between
#: machines and repeats, and are left out of every determinism check.
TIMING_COLUMNS = ("step_time_us", "wall_time", "run_time", "worker")
#: How a run ended (the ``status`` column).
OK, FAILED, ERROR = "ok", "failed", "error"

_robots: dict[str, Any] = {}
_folders: dict[str, Path] = {}


@dataclass(frozen=True)
class Shipped:
    """A compiled controller folder as bytes, and where it was compiled.

    A worker that sees ``origin`` with the same manifest (the driver's machine, or a shared
    file system) loads it from there; any other writes the files once into its own cache,
    ``$TASKDSL_CACHE/sweep/shipped-<digest16>`` (written to a scratch name, then renamed:
    workers of one machine share it and it never grows past one folder per controller).
    The manifest holds the library's sha256, which :class:`Controller` checks on loading.
    """

    digest: str
    files: dict[str, bytes]
    origin: str = ""

    @classmethod
    def of(cls, folder: Path) -> Shipped:
        manifest = json.loads((folder / "manifest.json").read_text())
        files = {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}
        return cls(str(manifest["spec_digest"]), files, str(folder))

    def _holds_it(self, folder: Path) -> bool:
        try:
            return (folder / "manifest.json").read_bytes() == self.files["manifest.json"]
        except OSError:
            return False

    def folder(self) -> Path:
        """A folder holding this controller on this machine (found or written once per process)."""
        if self.digest in _folders:
            return _folders[self.digest]
        found = Path(self.origin) if self.origin and self._holds_it(Path(self.origin)) else None
        if found is None:
            found = cache_dir() / "sweep" / f"shipped-{self.digest[:16]}"
            if not self._holds_it(found):
                found.parent.mkdir(parents=True, exist_ok=True)
                scratch = Path(tempfile.mkdtemp(prefix=f".{found.name}-", dir=found.parent))
                for name, data in self.files.items():
                    (scratch / name).write_bytes(data)
                try:
                    os.rename(scratch, found)
                except OSError:  # another worker of this machine was first (or a damaged copy is in the way)
                    shutil.rmtree(scratch, ignore_errors=True)
                    if not self._holds_it(found):
                        raise
        _folders[self.digest] = found
        return found


def _robot(spec: Spec):
    from taskdsl.model import load_robot

    key = repr((spec.robot, str(spec.base_dir)))
    if key not in _robots:
        _robots[key] = load_robot(spec.robot, spec.base_dir)
    return _robots[key]


def _cell(value: Value) -> Any:
    """A key's value as a table cell: a number, a name, or a vector as JSON text."""
    return json.dumps(list(value)) if isinstance(value, tuple) else value


def base_row(run: Run) -> dict[str, Any]:
    row: dict[str, Any] = {"run": run.index, "seed": run.seed, "variant": run.variant}
    row.update({name: _cell(value) for name, value in run.values})
    row["pushes"] = json.dumps([list(p) for p in run.pushes])
    return row


def empty_metrics(task_names) -> dict[str, float]:
    return dict.fromkeys(metric_columns(task_names), math.nan)


def set_parameters(controller: Controller, keys: dict[str, Key], values: dict[str, Value]) -> None:
    """Start from the spec's parameters, then set each swept runtime parameter by its manifest name."""
    controller.params = controller.default_parameters()
    for name, value in values.items():
        key = keys[name]
        if key.kind == PARAMETER:
            controller.set_parameter(name, parameter_block(key, value))
        elif key.kind == TARGET:
            task = name.rsplit(".", 1)[0]
            for side in (".min", ".max"):
                controller.set_parameter(task + side, parameter_block(key, value))


def execute_run(
    spec: Spec,
    run: Run,
    keys: dict[str, Key],
    controller_source: Shipped | str,
    duration: float | None,
    push_body: str | None = None,
    log_dir: str | None = None,
) -> dict[str, Any]:
    """Simulate one run and measure it; a run that fails is a row with its error, never an exception.

    Args:
        spec: the spec of the run's variant (its code keys applied).
        run: the run (key values, seed, pushes).
        keys: the sweep's keys by name.
        controller_source: the compiled controller, shipped or as a local folder path.
        duration: simulated seconds (``None``: the scene's).
        push_body: the body the random pushes act on.
        log_dir: keep the run's log in ``log_dir/run-<index>`` (``--keep-logs``).
    """
    began = time.perf_counter()
    row = base_row(run)
    row.update(empty_metrics([t.name for t in spec.tasks]))
    row.update({"status": ERROR, "error": "", "step_time_us": math.nan, "wall_time": math.nan})
    try:
        from taskdsl.sim.run import simulate

        folder = controller_source.folder() if isinstance(controller_source, Shipped) else Path(controller_source)
        controller = Controller(folder)
        values = dict(run.values)
        set_parameters(controller, keys, values)
        run_spec = scene_variant(spec, values, run.disturbances(push_body or ""))
        if touches_simulation(values):
            run_spec = limits_variant(run_spec, controller)
        out = Path(log_dir) / f"run-{run.index}" if log_dir else None
        try:
            result = simulate(run_spec, controller, _robot(spec), duration=duration, out_dir=out, progress=False)
            log, status, error = result.log, OK, ""
            row["wall_time"] = float(result.wall_time)
        except SimulationError as exc:
            partial = getattr(exc, "log", None)
            if partial is None:
                raise
            log, status, error = partial, FAILED, str(exc)
        row.update(run_metrics(log))
        row["status"], row["error"] = status, error
        row["step_time_us"] = step_time_us(controller, log)
    except Exception as exc:  # noqa: BLE001  (a run that cannot run is recorded, not lost)
        row["status"], row["error"] = ERROR, f"{type(exc).__name__}: {exc}"
    row["run_time"] = time.perf_counter() - began
    row["worker"] = f"{os.uname().nodename}:{os.getpid()}"
    return row
