"""The summary table that ``taskdsl sim`` prints: tasks, then the hard joint limits.

Per task: its final value and bounds, and the time it entered its bounds for good (the
first time after which every row stays within the bounds up to a tolerance of
``ENTER_ABS_TOL + ENTER_REL_TOL * |bound|``; equality tasks converge exponentially and never
hit their target exactly). Per hard limit: the limit, the largest magnitude used, and the
largest violation over the run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from taskdsl.sim.log import SimLog

#: Tolerances of "inside the bounds" for the time-to-enter column (task units: m, rad, N, Nm).
ENTER_ABS_TOL = 1e-3
ENTER_REL_TOL = 1e-3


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
    """One hard limit: ``name`` (with unit), the limit per joint, the largest magnitude used,
    the largest violation (0 when respected) and the joint where it occurred."""

    name: str
    unit: str
    limit: np.ndarray
    max_used: float
    max_violation: float
    worst_joint: str


def excess(value: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """How far each entry lies outside ``[lower, upper]`` (0 inside); NaN bounds count as open."""
    below = np.where(np.isnan(lower), 0.0, lower - value)
    above = np.where(np.isnan(upper), 0.0, value - upper)
    return np.maximum(np.maximum(below, above), 0.0)


def entered_at(t: np.ndarray, value: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> float | None:
    """First time after which all rows of ``value`` stay in ``[lower, upper]`` up to the tolerance."""
    if len(t) == 0:
        return None
    scale = np.nanmax(np.abs(np.concatenate([lower[np.isfinite(lower)], upper[np.isfinite(upper)], [0.0]])))
    tol = ENTER_ABS_TOL + ENTER_REL_TOL * scale
    outside = np.any(excess(value, lower, upper) > tol, axis=1)
    if outside[-1]:
        return None
    idx = np.flatnonzero(outside)
    return float(t[0]) if idx.size == 0 else float(t[min(idx[-1] + 1, len(t) - 1)])


def task_rows(log: SimLog) -> list[TaskRow]:
    rows = []
    for name in log.task_names:
        value, lower, upper = log.task(name)
        if len(log) == 0:
            continue
        rows.append(TaskRow(name, value[-1], lower[-1], upper[-1], entered_at(log.t, value, lower, upper)))
    return rows


def joint_acceleration(log: SimLog) -> np.ndarray:
    """Acceleration of q_v, ``(qdot_v[k] - qdot_v[k-1]) / T`` with ``qdot_v[-1] = 0`` (at rest)."""
    qdot_v = log["qdot_v"]
    prev = np.vstack([np.zeros((1, qdot_v.shape[1])), qdot_v[:-1]]) if len(qdot_v) else qdot_v
    return (qdot_v - prev) * float(log.meta["rate"])


def limit_rows(log: SimLog) -> list[LimitRow]:
    """The hard limits of the run and how well they were kept."""
    joints = list(log.meta["joint_names"])
    lo, hi = log.limit("position_lower"), log.limit("position_upper")
    vel, acc, tau = log.limit("velocity"), log.limit("acceleration"), log.limit("torque")

    def row(name: str, unit: str, value: np.ndarray, limit_lo: np.ndarray, limit_hi: np.ndarray, shown: np.ndarray):
        if len(value) == 0:
            return LimitRow(name, unit, shown, 0.0, 0.0, "-")
        ex = excess(value, np.broadcast_to(limit_lo, value.shape), np.broadcast_to(limit_hi, value.shape))
        # Rounding of the limits' own arithmetic (1e-15 of their size) is no violation.
        ex[ex <= 1e-9 * (1.0 + np.abs(np.nan_to_num(np.asarray(shown, dtype=float), posinf=0.0)))] = 0.0
        worst = np.unravel_index(int(np.argmax(ex)), ex.shape)
        return LimitRow(name, unit, shown, float(np.max(np.abs(value))), float(ex.max()), joints[worst[1]] if ex.max() > 0 else "-")

    q_v, qdot_v = log["q_v"], log["qdot_v"]
    acc_hi = np.where(np.isfinite(acc), acc, np.nan)
    return [
        row("position q_v", "rad", q_v, lo, hi, np.maximum(np.abs(lo), np.abs(hi))),
        row("velocity qdot_v", "rad/s", qdot_v, -vel, vel, vel),
        row("acceleration of q_v", "rad/s^2", joint_acceleration(log), -acc_hi, acc_hi, acc),
        row("static torque K(q_v - q)", "Nm", log["tau_impedance"], -tau, tau, tau),
    ]


def _fmt(v: np.ndarray | float | None, digits: int = 4) -> str:
    if v is None:
        return "-"
    a = np.atleast_1d(np.asarray(v, dtype=float))
    parts = ["-inf" if x == -math.inf else "inf" if x == math.inf else "nan" if math.isnan(x) else f"{x:.{digits}g}" for x in a]
    if len(set(parts)) == 1 and len(parts) > 1:
        return parts[0] + " (all)"
    return parts[0] if len(parts) == 1 else "[" + ", ".join(parts) + "]"


def _table(header: list[str], rows: list[list[str]]) -> str:
    widths = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(header)]
    line = "  ".join(h.ljust(w) for h, w in zip(header, widths))
    out = [line, "  ".join("-" * w for w in widths)]
    out += ["  ".join(c.ljust(w) for c, w in zip(r, widths)) for r in rows]
    return "\n".join(out)


def format_summary(log: SimLog) -> str:
    """The two summary tables as text (what ``taskdsl sim`` prints)."""
    meta = log.meta
    t_end = float(log.t[-1]) + 1.0 / float(meta["rate"]) if len(log) else 0.0
    state = "completed" if meta.get("completed") else f"STOPPED: {meta.get('error')}"
    head = f"{meta.get('spec', '?')}: {t_end:.3f} s simulated ({state})"
    if meta.get("wall_time"):
        head += f", {t_end / meta['wall_time']:.1f}x real time"
    task_table = _table(
        ["task", "final value", "lower", "upper", "entered bounds at"],
        [
            [r.name, _fmt(r.final), _fmt(r.lower), _fmt(r.upper), "-" if r.entered_at is None else f"{r.entered_at:.3f} s"]
            for r in task_rows(log)
        ],
    )
    limit_table = _table(
        ["hard limit", "limit", "max |value|", "max violation", "joint"],
        [
            [f"{r.name} [{r.unit}]", _fmt(r.limit), f"{r.max_used:.4g}", f"{r.max_violation:.3g}", r.worst_joint]
            for r in limit_rows(log)
        ],
    )
    notes = (
        f"(entered bounds: within {ENTER_ABS_TOL:g} + {ENTER_REL_TOL:g} |bound| for the rest of the run; "
        "'-': not inside at the end)"
    )
    status = log["status"]
    bad = int(np.count_nonzero(status)) if len(status) else 0
    solver = f"controller status: {bad} of {len(status)} steps not ok" if bad else "controller status: ok at every step"
    return "\n".join([head, "", task_table, notes, "", limit_table, "", solver])
