"""Measures of a simulation run: pure functions of its log (:class:`~taskdsl.sim.log.SimLog`).

What ``taskdsl sim``'s summary, ``taskdsl compare`` and a parameter sweep report, computed
in one place:

* per task: its distance to ``[min, max]`` over time (:func:`task_error`), the final error
  (:func:`final_task_error`), the share of the run inside the bounds
  (:func:`task_inside_fraction`) and the time it entered them for good
  (:func:`task_entered_at`); "inside" is within ``ENTER_ABS_TOL + ENTER_REL_TOL * max|bound|``
  (equality tasks converge exponentially and never hit their target exactly);
* the hard joint limits: the largest magnitude used and the largest violation of each
  (:func:`limit_rows`, :func:`limit_violations`);
* the integrated joint jerk of the GHC paper's Figs. 11/14 (:func:`integrated_jerk`);
* how often the controller reported each status (:func:`status_counts`);
* the median compiled step time, replayed over the logged states (:func:`median_step_time`:
  the one measure that needs the controller as well).

:func:`log_metrics` gathers all but the step time into one JSON-able dict (one run of a sweep).

A bound of magnitude ``UNBOUNDED`` or more (how a one-sided task stores its open side, as
+-1e30) or infinite is open: ignored by the measures and their tolerance
(:func:`open_sides`). The measures that a summary of a long, memory-mapped log needs run
over blocks of rows, so they take no memory in proportion to the log's length.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from taskdsl.runtime import Controller
from taskdsl.sim.log import SimLog
from taskdsl.tasks.base import UNBOUNDED

#: Tolerances of "inside the bounds" (task units: m, rad, N, Nm).
ENTER_ABS_TOL = 1e-3
ENTER_REL_TOL = 1e-3
#: Rows per block of the measures (a few MB of temporaries at most).
BLOCK_ROWS = 1 << 15

#: Hard-limit kinds in table order: the :func:`limit_rows` name -> short name.
LIMIT_KINDS = {
    "position q_v": "position",
    "velocity qdot_v": "velocity",
    "acceleration of q_v": "acceleration",
    "static torque K(q_v - q)": "torque",
}
#: Units of the hard-limit kinds (:data:`LIMIT_KINDS` values).
LIMIT_UNITS = {"position": "rad", "velocity": "rad/s", "acceleration": "rad/s^2", "torque": "Nm"}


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


# -- bounds ---------------------------------------------------------------------------------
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


def _blocks(rows: int, release: Callable[[], None] | None = None) -> Iterator[slice]:
    """Slices of :data:`BLOCK_ROWS` rows; ``release()`` after each (see ``SimLog.release_pages``)."""
    for start in range(0, rows, BLOCK_ROWS):
        yield slice(start, min(start + BLOCK_ROWS, rows))
        if release is not None:
            release()


# -- tasks ----------------------------------------------------------------------------------
def task_error(value: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Per row of the log, the 2-norm over task rows of the distance to ``[lower, upper]``.

    Args:
        value, lower, upper: arrays of shape (N, m).

    Returns:
        Shape (N,), in the task's units (0 inside the bounds).
    """
    lower, upper = open_sides(lower), open_sides(upper)
    return np.sqrt(np.sum(excess(value, lower, upper) ** 2, axis=1))


def inside_fraction(value: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> float:
    """Share of the rows of the log with every task row inside its bounds (NaN without rows).

    The tolerance is :data:`ENTER_ABS_TOL` + :data:`ENTER_REL_TOL` times the largest finite
    bound magnitude.
    """
    if len(value) == 0:
        return math.nan
    lower, upper = open_sides(lower), open_sides(upper)
    bounds = np.concatenate([lower[np.isfinite(lower)], upper[np.isfinite(upper)], [0.0]])
    tol = ENTER_ABS_TOL + ENTER_REL_TOL * float(np.max(np.abs(bounds)))
    inside = np.all(excess(value, lower, upper) <= tol, axis=1)
    return float(np.mean(inside))


def entered_at(
    t: np.ndarray,
    value: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    release: Callable[[], None] | None = None,
) -> float | None:
    """First time after which all rows of ``value`` stay in ``[lower, upper]`` up to the
    tolerance, measured against the finite sides only (open sides: see :func:`open_sides`);
    ``None`` when the task is outside at the end. ``release()`` is called between blocks of rows."""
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


def final_task_error(log: SimLog, task: str) -> float:
    """The task's distance to its range in the log's last row (2-norm over its rows, task
    units; NaN for an empty log)."""
    if len(log) == 0:
        return math.nan
    value, lower, upper = log.task(task)
    return float(task_error(value[-1:], lower[-1:], upper[-1:])[0])


def task_inside_fraction(log: SimLog, task: str) -> float:
    """Share of the control steps with every row of the task inside its bounds (:func:`inside_fraction`)."""
    return inside_fraction(*log.task(task))


def task_entered_at(log: SimLog, task: str) -> float | None:
    """Time (s) after which the task stayed within its bounds, or ``None`` (:func:`entered_at`)."""
    return entered_at(log.t, *log.task(task), log.release_pages)


# -- hard limits ----------------------------------------------------------------------------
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
    """The hard limits of the run (as logged in ``meta["limits"]``) and how well they were kept."""
    joints = list(log.meta["joint_names"])
    lo, hi = log.limit("position_lower"), log.limit("position_upper")
    vel, acc, tau = log.limit("velocity"), log.limit("acceleration"), log.limit("torque")
    rows = len(log)

    def row(
        name: str,
        unit: str,
        values: Callable[[slice], np.ndarray],
        limit_lo: np.ndarray,
        limit_hi: np.ndarray,
        symmetric: bool = True,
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
    continuous = np.asarray(log.meta.get("continuous", [False] * len(joints)), dtype=bool)

    def position(block: slice) -> np.ndarray:
        """q_v; a continuous joint's angle (logged unwrapped, in MuJoCo's turns) measured as the controller
        measures it: within half a turn of its position range's centre."""
        if not continuous.any():
            return q_v[block]
        centre = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi), 0.0)
        value = np.asarray(q_v[block], dtype=float)
        wrapped = centre + np.angle(np.exp(1j * (value - centre)))
        return np.where(continuous, wrapped, value)

    return [
        row("position q_v", "rad", position, lo, hi, symmetric=False),
        row("velocity qdot_v", "rad/s", lambda b: qdot_v[b], -vel, vel),
        row("acceleration of q_v", "rad/s^2", lambda b: joint_acceleration(log, b), -acc, acc),
        row("static torque K(q_v - q)", "Nm", lambda b: static[b], -tau, tau),
    ]


def limit_violations(log: SimLog) -> dict[str, float]:
    """Per hard-limit kind (:data:`LIMIT_KINDS` values, units :data:`LIMIT_UNITS`), the
    largest violation over the run (0: kept)."""
    return {LIMIT_KINDS[r.name]: r.max_violation for r in limit_rows(log) if r.name in LIMIT_KINDS}


# -- smoothness -----------------------------------------------------------------------------
def joint_jerk(log: SimLog) -> np.ndarray:
    """``d^3 q_v / dt^3`` per row and joint: the second backward difference of ``qdot_v``
    over T^2, with ``qdot_v = 0`` before t = 0 (the arm starts at rest). Shape (N, n), rad/s^3."""
    qdot_v = np.asarray(log["qdot_v"], dtype=float)
    rate = float(log.meta["rate"])
    padded = np.vstack([np.zeros((2, qdot_v.shape[1])), qdot_v])
    return (padded[2:] - 2.0 * padded[1:-1] + padded[:-2]) * rate**2


def integrated_jerk(log: SimLog) -> np.ndarray:
    """Per joint, the integral of ``|d^3 q_v / dt^3|`` over the run (rad/s^2): the GHC
    paper's Figs. 11/14 measure (Liu, Tan & Padois) at the end of the log."""
    return np.sum(np.abs(joint_jerk(log)), axis=0) / float(log.meta["rate"])


def cumulative_jerk(log: SimLog) -> np.ndarray:
    """The running integral of ``sum_i |d^3 q_v,i / dt^3|`` over time, shape (N,), rad/s^2."""
    return np.cumsum(np.sum(np.abs(joint_jerk(log)), axis=1)) / float(log.meta["rate"])


# -- the controller -------------------------------------------------------------------------
def status_counts(log: SimLog) -> dict[int, int]:
    """How many control steps returned each controller status (0: ok), by status code
    (the manifest's ``status_codes`` name them)."""
    codes, counts = np.unique(np.asarray(log["status"]), return_counts=True)
    return {int(code): int(count) for code, count in zip(codes, counts, strict=True)}


def median_step_time(controller: Controller, log: SimLog, repeats: int = 3) -> float:
    """Median time of the compiled step over the logged states, microseconds (NaN without rows).

    The controller is reset at the log's first ``q`` (for a scheduled strategy this restarts
    its clock), then :meth:`Controller.time_steps <taskdsl.runtime.Controller.time_steps>`
    calls the bare compiled step with each logged ``(q, q_v)`` and the previous logged
    ``qdot_v`` (zero at the first row, as after the reset), in the logged order, with the
    controller's parameters. The replay runs ``repeats`` times and the smallest median is
    returned, which keeps other processes on a shared machine from inflating the figure.

    Args:
        controller: the compiled controller the log was recorded with.
        log: the log (its ``q``, ``q_v``, ``qdot_v``).
        repeats: number of replays (at least 1).
    """
    if len(log) == 0:
        return math.nan
    q, q_v, qdot_prev = log["q"], log["q_v"], log.qdot_prev
    medians = []
    for _ in range(max(1, int(repeats))):
        controller.reset(q[0].copy())
        medians.append(float(np.median(controller.time_steps(q, q_v, qdot_prev))))
    return min(medians) / 1000.0


# -- all at once ----------------------------------------------------------------------------
def log_metrics(log: SimLog) -> dict[str, Any]:
    """Every measure of the log but the step time, as plain JSON-able values (NaN and
    ``None`` where a measure has no value, e.g. an empty log).

    Returns:
        ``sim_time`` (s), ``completed`` (bool), ``tasks`` (name -> ``final_error``,
        ``inside_fraction``, ``entered_at``), ``violations`` (:func:`limit_violations`),
        ``jerk`` (rad/s^2, summed over joints) and ``jerk_per_joint``, ``status_counts``
        (status code as a string -> steps, JSON keys being strings).
    """
    rows = len(log)
    per_joint = integrated_jerk(log) if rows else np.zeros(0)
    return {
        "sim_time": rows / float(log.meta["rate"]),
        "completed": bool(log.meta.get("completed", False)),
        "tasks": {
            name: {
                "final_error": final_task_error(log, name),
                "inside_fraction": task_inside_fraction(log, name),
                "entered_at": task_entered_at(log, name),
            }
            for name in log.task_names
        },
        "violations": limit_violations(log),
        "jerk": float(per_joint.sum()) if rows else math.nan,
        "jerk_per_joint": [float(v) for v in per_joint],
        "status_counts": {str(code): count for code, count in status_counts(log).items()},
    }
