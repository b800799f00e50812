"""``taskdsl compare``: one spec, several resolution strategies, one figure and one table.

Each strategy named in ``--strategies`` (default: every registered one) resolves the same
spec: the spec is copied with ``controller.strategy`` (and its ``name``, so that each copy
gets its own C prefix and build folder) replaced, compiled, and simulated on the same
scene for the same duration. A strategy whose ``check`` (or lowering) rejects the spec is
reported as *not applicable* with the located message; a run that goes unstable is
reported as *failed* and scored on the log up to then.

Measures, per strategy (all computed from the simulation log):

* per task, the **final error** :math:`\\|e(t_N)\\|_2` with the row-wise distance to the
  range :math:`e_r = \\max(\\sigma_{m,r} - \\sigma_r,\\; \\sigma_r - \\sigma_{M,r},\\; 0)`
  (task units; for an equality task the distance to its target), and the **fraction of
  the run inside the bounds**: the share of control steps at which every row lies within
  the summary's tolerance ``ENTER_ABS_TOL + ENTER_REL_TOL * max|bound|``;
* the **hard-limit violations**: the largest violation of each joint limit kind (position
  of ``q_v``, velocity ``qdot_v``, acceleration of ``q_v``, static torque ``K (q_v - q)``),
  as in :func:`taskdsl.sim.summary.limit_rows`;
* the **integrated joint jerk** of the GHC paper's Figs. 11/14 (Liu, Tan & Padois), for the
  virtual joints: :math:`\\sum_i \\int_0^{t_N} |\\dddot q_{v,i}|\\,dt` (rad/s^2), with
  :math:`\\dddot q_v = \\ddot{\\dot q}_v` the second backward difference of the logged
  ``qdot_v`` over T^2, the arm at rest before t = 0;
* the **median compiled step time**: the generated ``<prefix>_step_call`` (the step with its
  arguments bound once; no Python-side copies inside the timing) once per logged state, in the
  logged order after a ``reset``; the smallest median of three replays (a shared machine
  slows single calls); the time includes the ctypes call overhead (< 1 us).

Output (in ``DIR``, default ``build/compare/<spec name>``): ``compare.png``, ``compare.md``,
``compare.json``, and per strategy ``<strategy>/controller`` (the build) and
``<strategy>/log.npz|csv``.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from taskdsl import pipeline
from taskdsl.errors import Location, SimulationError, SpecError
from taskdsl.levels import STRATEGIES
from taskdsl.model import load_robot
from taskdsl.sim.log import SimLog
from taskdsl.sim.run import simulate
from taskdsl.sim.summary import ENTER_ABS_TOL, ENTER_REL_TOL, excess, limit_rows, open_sides
from taskdsl.spec import Spec
from taskdsl.spec.types import STRATEGIES as KNOWN_STRATEGIES

DEFAULT_OUT_ROOT = Path("build") / "compare"
FIGURE = "compare.png"
TABLE_MD = "compare.md"
TABLE_JSON = "compare.json"

#: Hard-limit kinds in table order: the log's :func:`limit_rows` name -> short column name.
LIMIT_KINDS = {
    "position q_v": "position",
    "velocity qdot_v": "velocity",
    "acceleration of q_v": "acceleration",
    "static torque K(q_v - q)": "torque",
}
_LIMIT_UNITS = {"position": "rad", "velocity": "rad/s", "acceleration": "rad/s^2", "torque": "Nm"}
# Units of task rows by row name (the manifest's ``rows``); joint rows by task type.
_ROW_UNITS = {
    "x": "m",
    "y": "m",
    "z": "m",
    "rx": "rad",
    "ry": "rad",
    "rz": "rad",
    "fx": "N",
    "fy": "N",
    "fz": "N",
    "tx": "Nm",
    "ty": "Nm",
    "tz": "Nm",
}
_TYPE_UNITS = {"joint_position": "rad", "joint_torque": "Nm"}


class RunStatus(str, enum.Enum):
    """How a strategy's run ended."""

    OK = "ok"
    NOT_APPLICABLE = "not applicable"  # the strategy's check / lowering rejected the spec
    NOT_AVAILABLE = "not available"  # a known strategy that is not registered in this build
    FAILED = "failed"  # the simulation went unstable (scored on the partial log)


@dataclass(frozen=True)
class TaskScore:
    """One task under one strategy.

    Attributes:
        name: task name.
        unit: unit of the task's rows ('' when the rows mix units).
        final_error: distance of the final value to its [min, max] range (2-norm over rows).
        inside_fraction: fraction of the control steps with every row inside its bounds
            (up to the summary's tolerance).
    """

    name: str
    unit: str
    final_error: float
    inside_fraction: float


@dataclass(frozen=True)
class StrategyScore:
    """The measures of one strategy (``None``: not measured, e.g. not applicable).

    Attributes:
        strategy: the strategy name.
        status: how the run ended.
        message: why it was not applicable / not available / failed ('' when ok).
        sim_time: simulated seconds in the log.
        tasks: one :class:`TaskScore` per task, in the hierarchy's order.
        violations: limit kind (:data:`LIMIT_KINDS` values) -> largest violation (0: kept).
        jerk: integrated joint jerk, summed over joints, rad/s^2.
        jerk_per_joint: the same per joint.
        step_time_us: median compiled step time, microseconds.
        compile_time: seconds to compile (or to find the unchanged build).
        wall_time: seconds of the simulation loop.
    """

    strategy: str
    status: RunStatus
    message: str = ""
    sim_time: float = 0.0
    tasks: tuple[TaskScore, ...] = ()
    violations: dict[str, float] = field(default_factory=dict)
    jerk: float | None = None
    jerk_per_joint: tuple[float, ...] = ()
    step_time_us: float | None = None
    compile_time: float | None = None
    wall_time: float | None = None

    @property
    def ran(self) -> bool:
        """Whether there is a log to score (ok or failed part-way)."""
        return self.status in (RunStatus.OK, RunStatus.FAILED)


@dataclass(frozen=True)
class Comparison:
    """The outcome of :func:`compare`.

    Attributes:
        spec: the spec's name.
        source: the spec file (or ``None`` for a spec built in Python).
        duration: simulated seconds requested per strategy.
        scores: one :class:`StrategyScore` per requested strategy, in the requested order.
        logs: strategy -> its simulation log (strategies that ran).
        out_dir: where the per-strategy builds and logs were written (or ``None``).
    """

    spec: str
    source: str | None
    duration: float
    scores: tuple[StrategyScore, ...]
    logs: dict[str, SimLog] = field(default_factory=dict, repr=False)
    out_dir: Path | None = None

    @property
    def task_names(self) -> tuple[str, ...]:
        """The task names (from the first strategy that ran)."""
        return next((tuple(t.name for t in s.tasks) for s in self.scores if s.ran), ())

    @property
    def all_ran(self) -> bool:
        """No applicable strategy failed."""
        return not any(s.status is RunStatus.FAILED for s in self.scores)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able form (non-finite numbers as ``None``)."""
        return _finite_or_none(
            {
                "spec": self.spec,
                "source": self.source,
                "duration": self.duration,
                "measures": {
                    "final_error": "2-norm over rows of the distance of the final task value to [min, max] (task units)",
                    "inside_fraction": f"fraction of control steps with every row within {ENTER_ABS_TOL:g} + {ENTER_REL_TOL:g} max|bound| of [min, max]",
                    "violations": "largest violation of each hard joint limit over the run (0: kept): "
                    + ", ".join(f"{k} [{u}]" for k, u in _LIMIT_UNITS.items()),
                    "jerk": "sum over joints of the integral of |d^3 q_v/dt^3| = |d^2 qdot_v/dt^2| dt (rad/s^2), from the logged qdot_v, at rest before t = 0",
                    "step_time_us": "median time of one raw ctypes call of the generated <prefix>_step_call over the logged states, smallest of 3 replays (microseconds)",
                },
                "strategies": [
                    {
                        "strategy": s.strategy,
                        "status": s.status.value,
                        "message": s.message,
                        "sim_time": s.sim_time,
                        "tasks": {
                            t.name: {"unit": t.unit, "final_error": t.final_error, "inside_fraction": t.inside_fraction}
                            for t in s.tasks
                        },
                        "violations": dict(s.violations),
                        "jerk": s.jerk,
                        "jerk_per_joint": list(s.jerk_per_joint),
                        "step_time_us": s.step_time_us,
                        "compile_time": s.compile_time,
                        "wall_time": s.wall_time,
                    }
                    for s in self.scores
                ],
            }
        )

    def to_markdown(self) -> str:
        """The comparison table (one row per strategy) with its heading and notes."""
        names = self.task_names
        units = next(({t.name: t.unit for t in s.tasks} for s in self.scores if s.ran), {})
        header = ["strategy", "status"]
        header += [
            f"{n}: final error [{units[n]}] / inside" if units.get(n) else f"{n}: final error / inside" for n in names
        ]
        header += [f"max violation {k} [{u}]" for k, u in _LIMIT_UNITS.items()]
        header += ["joint jerk [rad/s^2]", "median step [us]"]
        rows = []
        for s in self.scores:
            if not s.ran:
                rows.append([s.strategy, f"{s.status.value}: {s.message}"] + [""] * (len(header) - 2))
                continue
            status = "ok" if s.status is RunStatus.OK else f"failed at {s.sim_time:.3f} s: {s.message}"
            by_name = {t.name: t for t in s.tasks}
            row = [s.strategy, status]
            for n in names:
                t = by_name.get(n)
                row.append("-" if t is None else f"{_num(t.final_error)} / {100 * t.inside_fraction:.0f} %")
            row += [_num(s.violations.get(k)) for k in _LIMIT_UNITS]
            row += [_num(s.jerk), _num(s.step_time_us)]
            rows.append(row)
        lines = [
            f"# {self.spec}: strategies compared over {self.duration:g} s",
            "",
            _markdown_table(header, rows),
            "",
            "- final error: distance of the task's final value to its [min, max] range (2-norm over its rows); "
            f"inside: share of the control steps with every row in its bounds (tolerance {ENTER_ABS_TOL:g} + {ENTER_REL_TOL:g} max|bound|).",
            "- max violation: largest excess over each hard joint limit during the run (0: kept); "
            "position and velocity of q_v / qdot_v, acceleration (qdot_v[k] - qdot_v[k-1]) / T, static torque K (q_v - q).",
            "- joint jerk: sum over joints of the integral of |d^3 q_v / dt^3| = |d^2 qdot_v / dt^2| over the run "
            "(second backward difference of the logged qdot_v, at rest before t = 0), as in Liu, Tan & Padois, Figs. 11/14.",
            "- median step: median time of one raw ctypes call of the generated `<prefix>_step_call` (the step, its arguments bound once), "
            "replayed over the logged states after a reset (smallest median of 3 replays); includes the ctypes call overhead.",
        ]
        return "\n".join(lines)


def _num(value: float | None) -> str:
    if value is None or not math.isfinite(value):
        return "-"
    return "0" if value == 0 else f"{value:.3g}"


def _markdown_table(header: list[str], rows: list[list[str]]) -> str:
    widths = [max([len(h)] + [len(r[i]) for r in rows]) for i, h in enumerate(header)]
    line = lambda cells: "| " + " | ".join(c.ljust(w) for c, w in zip(cells, widths, strict=False)) + " |"  # noqa: E731
    return "\n".join([line(header), "|" + "|".join("-" * (w + 2) for w in widths) + "|"] + [line(r) for r in rows])


def _finite_or_none(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _finite_or_none(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite_or_none(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


# -- choosing the strategies ------------------------------------------------------------
def parse_strategies(text: str | None) -> list[str] | None:
    """The ``--strategies`` argument as a list of names (``None``: every registered one).

    Raises:
        SpecError: an empty list or a name that no strategy has (usage, exit 2); the message lists the
            known strategies.
    """
    if text is None:
        return None
    names = [part.strip() for part in text.split(",") if part.strip()]
    if not names:
        raise SpecError(
            f"no strategy named; give a comma-separated list of: {', '.join(_known())}", Location("--strategies")
        )
    unknown = [n for n in names if n not in _known()]
    if unknown:
        raise SpecError(f"unknown strategy '{unknown[0]}'; available: {', '.join(_known())}", Location("--strategies"))
    return list(dict.fromkeys(names))


def _known() -> list[str]:
    """The spec format's strategies plus any registered at run time (registered first)."""
    return list(dict.fromkeys([*STRATEGIES, *KNOWN_STRATEGIES]))


def strategy_variant(spec: Spec, strategy: str) -> Spec:
    """``spec`` resolved by ``strategy``: its ``controller.strategy`` and its name replaced.

    The name becomes ``<name>_<strategy>`` so that each variant has its own C prefix.
    """
    return dataclasses.replace(
        spec, name=f"{spec.name}_{strategy}", controller=dataclasses.replace(spec.controller, strategy=strategy)
    )


# -- measures -----------------------------------------------------------------------------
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
    """Share of the rows of the log with every task row inside its bounds.

    The tolerance is the summary's (:data:`~taskdsl.sim.summary.ENTER_ABS_TOL` +
    :data:`~taskdsl.sim.summary.ENTER_REL_TOL` times the largest finite bound magnitude).
    """
    if len(value) == 0:
        return math.nan
    lower, upper = open_sides(lower), open_sides(upper)
    bounds = np.concatenate([lower[np.isfinite(lower)], upper[np.isfinite(upper)], [0.0]])
    tol = ENTER_ABS_TOL + ENTER_REL_TOL * float(np.max(np.abs(bounds)))
    inside = np.all(excess(value, lower, upper) <= tol, axis=1)
    return float(np.mean(inside))


def joint_jerk(log: SimLog) -> np.ndarray:
    """``d^3 q_v / dt^3`` per row and joint: the second backward difference of ``qdot_v``
    over T^2, with ``qdot_v = 0`` before t = 0 (the arm starts at rest). Shape (N, n), rad/s^3."""
    qdot_v = np.asarray(log["qdot_v"], dtype=float)
    rate = float(log.meta["rate"])
    padded = np.vstack([np.zeros((2, qdot_v.shape[1])), qdot_v])
    return (padded[2:] - 2.0 * padded[1:-1] + padded[:-2]) * rate**2


def integrated_jerk(log: SimLog) -> np.ndarray:
    """Per joint, the integral of ``|d^3 q_v / dt^3|`` over the run (rad/s^2): the GHC
    paper's Figs. 11/14 measure at the end of the log."""
    return np.sum(np.abs(joint_jerk(log)), axis=0) / float(log.meta["rate"])


def cumulative_jerk(log: SimLog) -> np.ndarray:
    """The running integral of ``sum_i |d^3 q_v,i / dt^3|`` over time, shape (N,), rad/s^2."""
    return np.cumsum(np.sum(np.abs(joint_jerk(log)), axis=1)) / float(log.meta["rate"])


def median_step_time(controller, log: SimLog, repeats: int = 3) -> float:
    """Median time of the generated ``<prefix>_step``, microseconds, over the logged states.

    The controller is reset at the log's first ``q`` (for a scheduled strategy this restarts
    its clock) and the bound C entry (``<prefix>_step_call``) is called with each logged ``(q, q_v)`` and the
    previous logged ``qdot_v``, in the logged order, with the controller's parameters. The
    replay runs ``repeats`` times and the smallest median is returned, which keeps other
    processes on a shared machine from inflating the figure.

    Args:
        controller: the :class:`taskdsl.runtime.Controller` the log was recorded with.
        log: the log (its ``q``, ``q_v``, ``qdot_v``).
        repeats: number of replays (at least 1).
    """
    rows = len(log)
    if rows == 0:
        return math.nan
    q, q_v, qdot_v = log["q"], log["q_v"], log["qdot_v"]
    # The fixed input buffers the controller's bound C call reads (see Controller.step).
    q_in, q_v_in, qdot_in, call = controller._q, controller._q_v, controller._qdot, controller._call
    clock = time.perf_counter_ns
    times = np.empty(rows)
    medians = []
    for _ in range(max(1, int(repeats))):
        controller.reset(q[0].copy())
        for k in range(rows):
            q_in[:] = q[k]
            q_v_in[:] = q_v[k]
            if k:
                qdot_in[:] = qdot_v[k - 1]
            start = clock()
            call()
            times[k] = clock() - start
        medians.append(float(np.median(times)))
    return min(medians) / 1000.0


def _task_unit(task: dict[str, Any]) -> str:
    if task.get("type") in _TYPE_UNITS:
        return _TYPE_UNITS[task["type"]]
    units = {_ROW_UNITS.get(r, "") for r in task.get("rows", ())}
    return units.pop() if len(units) == 1 else ""


def score_log(strategy: str, log: SimLog, manifest: dict[str, Any], **extra: Any) -> StrategyScore:
    """The measures of one strategy's log (without the step time, which needs the controller).

    Args:
        strategy: the strategy name.
        log: its simulation log.
        manifest: the compiled controller's manifest (task types and row names, for units).
        **extra: further :class:`StrategyScore` fields (status, message, times).
    """
    by_name = {t["name"]: t for t in manifest.get("tasks", ())}
    tasks = []
    for name in log.task_names:
        value, lower, upper = log.task(name)
        final = float(task_error(value[-1:], lower[-1:], upper[-1:])[0]) if len(log) else math.nan
        tasks.append(TaskScore(name, _task_unit(by_name.get(name, {})), final, inside_fraction(value, lower, upper)))
    violations = {LIMIT_KINDS[r.name]: r.max_violation for r in limit_rows(log) if r.name in LIMIT_KINDS}
    per_joint = integrated_jerk(log) if len(log) else np.zeros(0)
    extra.setdefault("status", RunStatus.OK)
    return StrategyScore(
        strategy,
        tasks=tuple(tasks),
        violations=violations,
        jerk=float(per_joint.sum()) if len(log) else math.nan,
        jerk_per_joint=tuple(float(v) for v in per_joint),
        sim_time=len(log) / float(log.meta["rate"]),
        **extra,
    )


# -- the run ------------------------------------------------------------------------------
def _stderr(message: str) -> None:
    sys.stderr.write(f"taskdsl compare: {message}\n")
    sys.stderr.flush()


def _quiet(message: str) -> None:
    return None


def compare(
    source: str | os.PathLike | Spec,
    strategies: Sequence[str] | None = None,
    *,
    duration: float | None = None,
    out_dir: str | os.PathLike | None = None,
    progress: bool = False,
) -> Comparison:
    """Simulate ``source`` once per strategy and score each run.

    Args:
        source: the spec file (or a loaded :class:`~taskdsl.spec.Spec`).
        strategies: strategy names in table order; default: every registered strategy.
            A name the spec format knows but that is not registered is reported as
            *not available*.
        duration: simulated seconds; default: the scene's ``duration``.
        out_dir: where the builds and logs go; default ``build/compare/<spec name>``.
        progress: report the steps and draw the simulation's progress bar on stderr.

    Returns:
        The :class:`Comparison` (figure and table are written by :func:`write_comparison`).

    Raises:
        SpecError: the spec itself is invalid (located).
        SpecError: an unknown strategy name; a non-positive duration (usage errors).
    """
    spec = pipeline.load(source)
    names = list(STRATEGIES) if strategies is None else list(strategies)
    unknown = [n for n in names if n not in _known()]
    if unknown:
        raise SpecError(f"unknown strategy '{unknown[0]}'; available: {', '.join(_known())}", Location("--strategies"))
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise SpecError(f"the duration must be a positive number of seconds; got {duration!r}", Location("--duration"))
    total = (
        float(duration) if duration is not None else float(spec.scene.duration) if spec.scene is not None else math.nan
    )
    out = Path(out_dir) if out_dir is not None else DEFAULT_OUT_ROOT / spec.name
    report = _stderr if progress else _quiet
    robot = load_robot(spec.robot, spec.base_dir)
    scores: list[StrategyScore] = []
    logs: dict[str, SimLog] = {}
    for name in names:
        score, log = _run_one(spec, name, robot, duration, out / name, report, progress)
        scores.append(score)
        if log is not None:
            logs[name] = log
    return Comparison(spec.name, spec.source, total, tuple(scores), logs, out)


def _run_one(spec: Spec, name: str, robot, duration: float | None, out: Path, report, progress: bool):
    if name not in STRATEGIES:
        message = f"strategy '{name}' is not registered in this build; registered: {', '.join(STRATEGIES)}"
        report(f"{name}: not available")
        return StrategyScore(name, RunStatus.NOT_AVAILABLE, message), None
    variant = strategy_variant(spec, name)
    report(f"{name}: compile into {out / 'controller'}")
    start = time.perf_counter()
    try:
        STRATEGIES[name].check(variant)
        controller = pipeline.compile(variant, out / "controller")
    except SpecError as exc:
        # The spec loaded and checked already, so what is left is this strategy's verdict.
        report(f"{name}: not applicable")
        return StrategyScore(name, RunStatus.NOT_APPLICABLE, "; ".join(str(d) for d in exc.diagnostics)), None
    compile_time = time.perf_counter() - start
    report(f"{name}: simulate")
    status, message = RunStatus.OK, ""
    try:
        result = simulate(variant, controller, robot, duration=duration, out_dir=out, progress=progress)
        log, wall = result.log, result.wall_time
    except SimulationError as exc:
        log = getattr(exc, "log", None)
        if log is None:
            raise
        status, message = RunStatus.FAILED, str(exc.__cause__ or exc)
        wall = float(log.meta.get("wall_time", math.nan))
    report(f"{name}: time the compiled step over {len(log)} logged states")
    score = score_log(
        name, log, controller.manifest, status=status, message=message, compile_time=compile_time, wall_time=wall
    )
    score = dataclasses.replace(score, step_time_us=median_step_time(controller, log))
    return score, log


# -- outputs ------------------------------------------------------------------------------
_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:gray")


def plot_comparison(comparison: Comparison, path: str | os.PathLike) -> Path:
    """Write the comparison figure: left, per task its error over time (one line per
    strategy) and the cumulative joint jerk; right, per strategy the joint velocities
    ``qdot_v`` against their limits.

    Returns:
        The path written.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    names = comparison.task_names
    ran = [s for s in comparison.scores if s.strategy in comparison.logs]
    colors = {s.strategy: _COLORS[i % len(_COLORS)] for i, s in enumerate(comparison.scores)}
    units = next(({t.name: t.unit for t in s.tasks} for s in ran), {})
    rows = max(len(names) + 1, len(ran), 1)
    fig = Figure(figsize=(13.0, max(3.0, 2.1 * rows)), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, 2, sharex=True, squeeze=False)
    left, right = axes[:, 0], axes[:, 1]
    for ax, name in zip(left, names, strict=False):
        for s in ran:
            log = comparison.logs[s.strategy]
            if name in log.task_names:
                ax.plot(log.t, task_error(*log.task(name)), color=colors[s.strategy], lw=1.2, label=s.strategy)
        ax.set_title(f"task {name}: distance to [min, max]", fontsize=10, loc="left")
        ax.set_ylabel(units.get(name, ""))
        ax.grid(True, alpha=0.3)
        if ran:
            ax.legend(fontsize=7, loc="upper right")
    jerk_ax = left[len(names)]
    for s in ran:
        log = comparison.logs[s.strategy]
        jerk_ax.plot(log.t, cumulative_jerk(log), color=colors[s.strategy], lw=1.2, label=s.strategy)
    jerk_ax.set_title("integrated joint jerk: sum_i of the integral of |d^3 q_v,i/dt^3|", fontsize=10, loc="left")
    jerk_ax.set_ylabel("rad/s^2 (log)")
    if ran:
        jerk_ax.set_yscale("log")
    jerk_ax.grid(True, alpha=0.3)
    if ran:
        jerk_ax.legend(fontsize=7, loc="upper left")
    for ax in left[len(names) + 1 :]:
        ax.set_axis_off()
    for ax, s in zip(right, ran, strict=False):
        log = comparison.logs[s.strategy]
        joints = list(log.meta["joint_names"])
        limit = log.limit("velocity")
        for i, joint in enumerate(joints):
            color = _COLORS[i % len(_COLORS)]
            ax.plot(log.t, log["qdot_v"][:, i], color=color, lw=1.0, label=joint)
            for sign in (-1.0, 1.0):
                ax.axhline(sign * limit[i], color=color, lw=0.8, ls=":")
        ax.set_title(f"{s.strategy}: joint velocities qdot_v (dotted: limits)", fontsize=10, loc="left")
        ax.set_ylabel("rad/s")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=6, ncol=len(joints), loc="upper right")
    for ax in right[len(ran) :]:
        ax.set_axis_off()
    # The last panel in use of each column carries the time axis (sharex hides the others').
    for column, used in ((left, len(names) + 1), (right, max(len(ran), 1))):
        column[used - 1].set_xlabel("t [s]")
        column[used - 1].tick_params(labelbottom=True)
    skipped = [f"{s.strategy} ({s.status.value})" for s in comparison.scores if s.strategy not in comparison.logs]
    title = f"{comparison.spec}: strategies compared"
    if skipped:
        title += "; not run: " + ", ".join(skipped)
    fig.suptitle(title, fontsize=11)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    return out


def write_comparison(comparison: Comparison, out_dir: str | os.PathLike | None = None) -> list[Path]:
    """Write ``compare.png``, ``compare.md`` and ``compare.json`` into ``out_dir``
    (default: the comparison's own folder).

    Returns:
        The paths written.
    """
    out = Path(out_dir) if out_dir is not None else comparison.out_dir or DEFAULT_OUT_ROOT / comparison.spec
    out.mkdir(parents=True, exist_ok=True)
    (out / TABLE_MD).write_text(comparison.to_markdown() + "\n")
    (out / TABLE_JSON).write_text(json.dumps(comparison.to_dict(), indent=2, allow_nan=False) + "\n")
    return [plot_comparison(comparison, out / FIGURE), out / TABLE_MD, out / TABLE_JSON]
