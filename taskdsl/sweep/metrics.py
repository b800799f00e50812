"""The one place the sweep takes its measures from ``taskdsl compare`` (the adapter).

The measures are :mod:`taskdsl.sim.metrics`' (the ones ``taskdsl compare`` reports); this
module lays them out as one table row per run.

:func:`run_metrics` turns one simulation log into one flat row of numbers (column name ->
float), the same for every run of a sweep so that the table has one schema:

* ``<task>.final_error``, ``<task>.inside_fraction``, ``<task>.time_to_enter`` (NaN: not
  inside at the end), per task;
* ``violation.position|velocity|acceleration|torque`` (largest excess, 0: kept) and
  ``violations``, the number of those four limits that were broken;
* ``jerk``: the integrated joint jerk, rad/s^2;
* ``steps`` and ``status.<NAME>`` per status code of the step (``status.LEVEL_FAILED`` for
  k > 0), the count of steps that returned it;
* ``step_time_us``: median compiled step time (a timing: see :data:`TIMING_COLUMNS`).
"""

from __future__ import annotations

import math

import numpy as np

from taskdsl.codegen.emit import STATUS_CODES
from taskdsl.sim.log import SimLog
from taskdsl.sim.metrics import (
    LIMIT_KINDS,
    final_task_error,
    integrated_jerk,
    limit_violations,
    median_step_time,
    task_entered_at,
    task_inside_fraction,
)

#: The hard-limit kinds, in column order.
VIOLATION_KINDS: tuple[str, ...] = tuple(LIMIT_KINDS.values())
#: Status columns: one per named code of the step, and one for "the QP of level k failed".
STATUS_COLUMNS: tuple[str, ...] = tuple(f"status.{name}" for name, _, _ in STATUS_CODES) + ("status.LEVEL_FAILED",)
_STATUS_BY_CODE = {code: f"status.{name}" for name, code, _ in STATUS_CODES}


def metric_columns(task_names: tuple[str, ...] | list[str]) -> list[str]:
    """Every metric column of a run of a spec with these tasks, in table order."""
    columns = []
    for name in task_names:
        columns += [f"{name}.final_error", f"{name}.inside_fraction", f"{name}.time_to_enter"]
    columns += [f"violation.{kind}" for kind in VIOLATION_KINDS] + ["violations", "jerk", "sim_time", "steps"]
    return columns + list(STATUS_COLUMNS)


def status_counts(status: np.ndarray) -> dict[str, float]:
    """How many steps returned each status code (the step's codes, k > 0 counted together)."""
    counts = dict.fromkeys(STATUS_COLUMNS, 0.0)
    codes, numbers = np.unique(np.asarray(status, dtype=np.int64), return_counts=True)
    for code, number in zip(codes.tolist(), numbers.tolist(), strict=True):
        column = "status.LEVEL_FAILED" if code > 0 else _STATUS_BY_CODE.get(code)
        if column is not None:
            counts[column] += float(number)
    return counts


def run_metrics(log: SimLog) -> dict[str, float]:
    """The metric columns of one run's log (see the module's docstring); NaN where a measure
    has no value (an empty log, a task never inside its bounds)."""
    row: dict[str, float] = {}
    for name in log.task_names:
        enter = task_entered_at(log, name) if len(log) else None
        row[f"{name}.final_error"] = final_task_error(log, name)
        row[f"{name}.inside_fraction"] = float(task_inside_fraction(log, name))
        row[f"{name}.time_to_enter"] = math.nan if enter is None else float(enter)
    violations = limit_violations(log)
    for kind in VIOLATION_KINDS:
        row[f"violation.{kind}"] = float(violations.get(kind, math.nan))
    row["violations"] = float(sum(1 for kind in VIOLATION_KINDS if violations.get(kind, 0.0) > 0.0))
    row["jerk"] = float(integrated_jerk(log).sum()) if len(log) else math.nan
    row["sim_time"] = len(log) / float(log.meta["rate"])
    row["steps"] = float(len(log))
    row.update(status_counts(log["status"] if len(log) else np.zeros(0)))
    return row


def step_time_us(controller, log: SimLog) -> float:
    """Median compiled step time over the logged states, microseconds (a timing).

    One replay of the log, not compare's smallest of three: a sweep has many runs to
    compare across, and the replays would take a quarter of a 2 s Table II run.
    """
    return float(median_step_time(controller, log, repeats=1)) if len(log) else math.nan
