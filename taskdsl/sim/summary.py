"""The summary table that ``taskdsl sim`` prints: tasks, then the hard joint limits.

Per task: its final value and bounds, and the time it entered its bounds for good (the
first time after which every row stays within the bounds up to a tolerance of
``ENTER_ABS_TOL + ENTER_REL_TOL * |bound|``; equality tasks converge exponentially and never
hit their target exactly). A bound of magnitude ``UNBOUNDED`` or more (how a one-sided task
stores its open side, as +-1e30) is open: shown as ``-inf`` / ``inf``, and ignored by the
entry time and its tolerance. Per hard limit: the limit (the position limits as ranges),
the largest magnitude used, and the largest violation over the run. A run that stopped
early says so in a ``partial:`` line.

The measures are :mod:`taskdsl.sim.metrics`' (computed over blocks of rows, so the summary
of a long, memory-mapped log takes no memory in proportion to its length); this module lays
them out as text.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from taskdsl.sim.log import SimLog
from taskdsl.sim.metrics import (  # noqa: F401  (joint_acceleration, open_sides, excess: imported from here too)
    ENTER_ABS_TOL,
    ENTER_REL_TOL,
    LimitRow,
    entered_at,
    excess,
    joint_acceleration,
    limit_rows,
    open_sides,
    status_counts,
)
from taskdsl.tasks.base import UNBOUNDED


@dataclass(frozen=True)
class TaskRow:
    """One task of the summary.

    Attributes:
        name: task name.
        final: value in the last row.
        lower / upper: bounds in the last row.
        entered_at: time (s) after which the task stayed within its bounds, or ``None``.
    """

    name: str
    final: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    entered_at: float | None


def task_rows(log: SimLog) -> list[TaskRow]:
    rows = []
    for name in log.task_names:
        value, lower, upper = log.task(name)
        if len(log) == 0:
            continue
        rows.append(
            TaskRow(name, value[-1], lower[-1], upper[-1], entered_at(log.t, value, lower, upper, log.release_pages))
        )
    return rows


def _number(x: float, digits: int) -> str:
    if math.isnan(x):
        return "nan"
    if abs(x) >= UNBOUNDED:  # an open side, however it was stored (inf, +-1e30)
        return "inf" if x > 0 else "-inf"
    return f"{x:.{digits}g}"


def _fmt(v: np.ndarray | float | None, digits: int = 4) -> str:
    if v is None:
        return "-"
    parts = [_number(x, digits) for x in np.atleast_1d(np.asarray(v, dtype=float))]
    if len(set(parts)) == 1 and len(parts) > 1:
        return parts[0] + " (all)"
    return parts[0] if len(parts) == 1 else "[" + ", ".join(parts) + "]"


def _fmt_limit(row: LimitRow, digits: int = 4) -> str:
    """A symmetric limit as its magnitude, a range (the position limits) as ``[lower, upper]``
    per joint."""
    if row.symmetric:
        return _fmt(row.upper, digits)
    ranges = [
        f"[{_number(a, digits)}, {_number(b, digits)}]"
        for a, b in zip(np.atleast_1d(row.lower), np.atleast_1d(row.upper), strict=False)
    ]
    if len(set(ranges)) == 1 and len(ranges) > 1:
        return ranges[0] + " (all)"
    return ", ".join(ranges)


def _table(header: list[str], rows: list[list[str]]) -> str:
    widths = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(header)]
    line = "  ".join(h.ljust(w) for h, w in zip(header, widths, strict=False))
    out = [line, "  ".join("-" * w for w in widths)]
    out += ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=False)) for r in rows]
    return "\n".join(out)


def format_summary(log: SimLog) -> str:
    """The two summary tables as text (what ``taskdsl sim`` prints)."""
    meta = log.meta
    t_end = float(log.t[-1]) + 1.0 / float(meta["rate"]) if len(log) else 0.0
    state = "completed" if meta.get("completed") else f"STOPPED: {meta.get('error')}"
    head = f"{meta.get('spec', '?')}: {t_end:.3f} s simulated ({state})"
    if meta.get("wall_time"):
        head += f", {t_end / meta['wall_time']:.1f}x real time"
    if meta.get("partial"):
        how = "interrupted" if meta.get("interrupted") else "stopped"
        head += (
            f"\npartial: true, {how} at t = {float(meta.get('stopped_at') or 0.0):.3f} s "
            f"of {float(meta.get('duration', 0.0)):g} s (the log holds the rows up to then)"
        )
    task_table = _table(
        ["task", "final value", "lower", "upper", "entered bounds at"],
        [
            [
                r.name,
                _fmt(r.final),
                _fmt(r.lower),
                _fmt(r.upper),
                "-" if r.entered_at is None else f"{r.entered_at:.3f} s",
            ]
            for r in task_rows(log)
        ],
    )
    limit_table = _table(
        ["hard limit", "limit", "max |value|", "max violation", "joint"],
        [
            [f"{r.name} [{r.unit}]", _fmt_limit(r), f"{r.max_used:.4g}", f"{r.max_violation:.3g}", r.worst_joint]
            for r in limit_rows(log)
        ],
    )
    notes = (
        f"(entered bounds: within {ENTER_ABS_TOL:g} + {ENTER_REL_TOL:g} |bound| for the rest of the run; "
        "'-': not inside at the end; inf: no bound on that side)"
    )
    bad = sum(count for status, count in status_counts(log).items() if status != 0)
    solver = f"controller status: {bad} of {len(log)} steps not ok" if bad else "controller status: ok at every step"
    return "\n".join([head, "", task_table, notes, "", limit_table, "", solver])
