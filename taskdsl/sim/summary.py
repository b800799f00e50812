"""The summary table that ``taskdsl sim`` prints: tasks, then the hard joint limits.

Per task: its final value and bounds, and the time it entered its bounds for good (the
first time after which every row stays within the bounds up to a tolerance of
``ENTER_ABS_TOL + ENTER_REL_TOL * |bound|``; equality tasks converge exponentially and never
hit their target exactly). A bound of magnitude ``UNBOUNDED`` or more (how a one-sided task
stores its open side, as +-1e30) is open: shown as ``-inf`` / ``inf``, and ignored by the
entry time and its tolerance. Per hard limit: the limit (the position limits as ranges),
the largest magnitude used, and the largest violation over the run. A run that stopped
early says so in a ``partial:`` line.

Every measure is computed over blocks of rows, so the summary of a long, memory-mapped log
takes no memory in proportion to its length.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from taskdsl.sim.log import SimLog
from taskdsl.tasks.base import UNBOUNDED

#: Tolerances of "inside the bounds" for the time-to-enter column (task units: m, rad, N, Nm).
ENTER_ABS_TOL = 1e-3
ENTER_REL_TOL = 1e-3
#: Rows per block of the measures (a few MB of temporaries at most).
BLOCK_ROWS = 1 << 15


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


@dataclass(frozen=True)
class LimitRow:
    """One hard limit: ``name`` (with unit), its range per joint ``[lower, upper]``
    (``lower = -upper`` for a symmetric limit), the largest magnitude used, the largest
    violation (0 when respected) and the joint where it occurred."""

    name: str
    unit: str
    lower: np.ndarray
    upper: np.ndarray
    max_used: float
    max_violation: float
    worst_joint: str
    #: Shown as one magnitude (``upper``) rather than as ranges.
    symmetric: bool = True


def excess(value: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """How far each entry lies outside ``[lower, upper]`` (0 inside); NaN bounds count as open."""
    below = np.where(np.isnan(lower), 0.0, lower - value)
    above = np.where(np.isnan(upper), 0.0, value - upper)
    return np.maximum(np.maximum(below, above), 0.0)


def open_sides(bound: np.ndarray) -> np.ndarray:
    """``bound`` with its open sides (``|bound| >= UNBOUNDED``, inf) as NaN, which every
    measure here (and :func:`excess`) reads as "no bound on that side"."""
    bound = np.asarray(bound, dtype=float)
    return np.where(np.abs(bound) >= UNBOUNDED, np.nan, bound)


def _blocks(rows: int, release=None):
    """Slices of :data:`BLOCK_ROWS` rows; ``release()`` after each (see ``SimLog.release_pages``)."""
    for start in range(0, rows, BLOCK_ROWS):
        yield slice(start, min(start + BLOCK_ROWS, rows))
        if release is not None:
            release()


def entered_at(t: np.ndarray, value: np.ndarray, lower: np.ndarray, upper: np.ndarray, release=None) -> float | None:
    """First time after which all rows of ``value`` stay in ``[lower, upper]`` up to the
    tolerance, measured against the finite sides only (open sides: see :func:`open_sides`).
    ``release()`` is called between blocks of rows."""
    rows = len(value)
    if rows == 0 or len(t) == 0:
        return None
    scale = 0.0
    for block in _blocks(rows, release):
        for bound in (open_sides(lower[block]), open_sides(upper[block])):
            finite = np.abs(bound[np.isfinite(bound)])
            if finite.size:
                scale = max(scale, float(finite.max()))
    tol = ENTER_ABS_TOL + ENTER_REL_TOL * scale
    last_outside = -1
    for block in _blocks(rows, release):
        outside = np.any(excess(value[block], open_sides(lower[block]), open_sides(upper[block])) > tol, axis=1)
        idx = np.flatnonzero(outside)
        if idx.size:
            last_outside = block.start + int(idx[-1])
    if last_outside == rows - 1:
        return None
    return float(t[0]) if last_outside < 0 else float(t[min(last_outside + 1, len(t) - 1)])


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


def joint_acceleration(log: SimLog, rows: slice | None = None) -> np.ndarray:
    """Acceleration of q_v, ``(qdot_v[k] - qdot_v[k-1]) / T`` with ``qdot_v[-1] = 0`` (at
    rest), for every row or the rows of ``rows`` (a slice with a step of 1)."""
    qdot_v = log["qdot_v"]
    start, stop, _ = (rows or slice(None)).indices(len(qdot_v))
    block = qdot_v[start:stop]
    if len(block) == 0:
        return block - block
    first = qdot_v[start - 1 : start] if start > 0 else np.zeros((1, qdot_v.shape[1]))
    prev = np.vstack([first, block[:-1]])
    return (block - prev) * float(log.meta["rate"])


def limit_rows(log: SimLog) -> list[LimitRow]:
    """The hard limits of the run and how well they were kept."""
    joints = list(log.meta["joint_names"])
    lo, hi = log.limit("position_lower"), log.limit("position_upper")
    vel, acc, tau = log.limit("velocity"), log.limit("acceleration"), log.limit("torque")
    rows = len(log)

    def row(
        name: str, unit: str, values, limit_lo: np.ndarray, limit_hi: np.ndarray, symmetric: bool = True
    ) -> LimitRow:
        """``values(block)`` gives the logged quantity over a block of rows."""
        if rows == 0:
            return LimitRow(name, unit, limit_lo, limit_hi, 0.0, 0.0, "-", symmetric)
        bound_lo, bound_hi = open_sides(limit_lo), open_sides(limit_hi)
        # Rounding of the limits' own arithmetic (1e-15 of their size) is no violation.
        scale = np.nan_to_num(np.maximum(np.abs(bound_lo), np.abs(bound_hi)), nan=0.0)
        used, worst, worst_joint = 0.0, 0.0, "-"
        for block in _blocks(rows, log.release_pages):
            value = values(block)
            ex = excess(value, np.broadcast_to(bound_lo, value.shape), np.broadcast_to(bound_hi, value.shape))
            ex[ex <= 1e-9 * (1.0 + scale)] = 0.0
            magnitude = np.abs(value[~np.isnan(value)])  # a stopped run's last row may hold NaN
            if magnitude.size:
                used = max(used, float(magnitude.max()))
            at = np.unravel_index(int(np.argmax(ex)), ex.shape)
            if ex[at] > worst:
                worst, worst_joint = float(ex[at]), joints[at[1]]
        return LimitRow(name, unit, limit_lo, limit_hi, used, worst, worst_joint, symmetric)

    q_v, qdot_v, static = log["q_v"], log["qdot_v"], log["tau_impedance"]
    return [
        row("position q_v", "rad", lambda b: q_v[b], lo, hi, symmetric=False),
        row("velocity qdot_v", "rad/s", lambda b: qdot_v[b], -vel, vel),
        row("acceleration of q_v", "rad/s^2", lambda b: joint_acceleration(log, b), -acc, acc),
        row("static torque K(q_v - q)", "Nm", lambda b: static[b], -tau, tau),
    ]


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
    status = log["status"]
    bad = int(np.count_nonzero(status)) if len(status) else 0
    solver = f"controller status: {bad} of {len(status)} steps not ok" if bad else "controller status: ok at every step"
    return "\n".join([head, "", task_table, notes, "", limit_table, "", solver])
