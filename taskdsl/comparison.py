"""``taskdsl compare``: one spec, several resolution strategies, one figure and one table.

Each strategy named in ``--strategies`` (default: every registered one,
:data:`taskdsl.levels.STRATEGIES`) resolves the same spec: the spec is copied with
``controller.strategy`` (and its ``name``, so that each copy gets its own C prefix and build
folder) replaced, compiled, and simulated on the same scene for the same duration. A
strategy whose ``check`` (or lowering) rejects the spec is reported as *not applicable* with
the located message; a run that goes unstable is reported as *failed* and scored on the log
up to then.

This module is the orchestration (it crosses the stages, as :mod:`taskdsl.pipeline` does)
and the comparison's records; the measures are :mod:`taskdsl.sim.metrics`' and the figure
:func:`taskdsl.sim.plot.plot_comparison`. Per strategy, all from the simulation log:

* per task, the **final error** :math:`\\|e(t_N)\\|_2` with the row-wise distance to the
  range :math:`e_r = \\max(\\sigma_{m,r} - \\sigma_r,\\; \\sigma_r - \\sigma_{M,r},\\; 0)`
  (task units; for an equality task the distance to its target), and the **fraction of
  the run inside the bounds**: the share of control steps at which every row lies within
  the tolerance ``ENTER_ABS_TOL + ENTER_REL_TOL * max|bound|``;
* the **hard-limit violations**: the largest violation of each joint limit kind (position
  of ``q_v``, velocity ``qdot_v``, acceleration of ``q_v``, static torque ``K (q_v - q)``),
  as in :func:`taskdsl.sim.metrics.limit_rows`;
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
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from taskdsl import pipeline
from taskdsl.errors import Location, SimulationError, SpecError
from taskdsl.levels import STRATEGIES
from taskdsl.model import Robot, load_robot
from taskdsl.sim.log import SimLog
from taskdsl.sim.metrics import (
    ENTER_ABS_TOL,
    ENTER_REL_TOL,
    LIMIT_UNITS,
    final_task_error,
    integrated_jerk,
    limit_violations,
    median_step_time,
    task_inside_fraction,
)
from taskdsl.sim.plot import plot_comparison
from taskdsl.sim.run import simulate
from taskdsl.spec import Spec
from taskdsl.spec.task_types import task_unit

DEFAULT_OUT_ROOT = Path("build") / "compare"
FIGURE = "compare.png"
TABLE_MD = "compare.md"
TABLE_JSON = "compare.json"


Report = Callable[[str], None]


class RunStatus(enum.StrEnum):
    """How a strategy's run ended."""

    OK = "ok"
    NOT_APPLICABLE = "not applicable"  # the strategy's check / lowering rejected the spec
    FAILED = "failed"  # the simulation went unstable (scored on the partial log)


@dataclass(frozen=True)
class TaskScore:
    """One task under one strategy.

    Attributes:
        name: task name.
        unit: unit of the task's rows ('' when the rows mix units).
        final_error: distance of the final value to its [min, max] range (2-norm over rows).
        inside_fraction: fraction of the control steps with every row inside its bounds
            (up to the tolerance of :mod:`taskdsl.sim.metrics`).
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
        message: why it was not applicable / failed ('' when ok).
        sim_time: simulated seconds in the log.
        tasks: one :class:`TaskScore` per task, in the hierarchy's order.
        violations: limit kind (:data:`~taskdsl.sim.metrics.LIMIT_UNITS` keys) -> largest violation (0: kept).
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
    def task_units(self) -> dict[str, str]:
        """Task name -> the unit of its error (from the first strategy that ran)."""
        return next(({t.name: t.unit for t in s.tasks} for s in self.scores if s.ran), {})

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
                    "final_error": "2-norm over rows of the distance of the final task value to [min, max] "
                    "(task units)",
                    "inside_fraction": "fraction of control steps with every row within "
                    f"{ENTER_ABS_TOL:g} + {ENTER_REL_TOL:g} max|bound| of [min, max]",
                    "violations": "largest violation of each hard joint limit over the run (0: kept): "
                    + ", ".join(f"{k} [{u}]" for k, u in LIMIT_UNITS.items()),
                    "jerk": "sum over joints of the integral of |d^3 q_v/dt^3| = |d^2 qdot_v/dt^2| dt (rad/s^2), "
                    "from the logged qdot_v, at rest before t = 0",
                    "step_time_us": "median time of one raw ctypes call of the generated <prefix>_step_call over "
                    "the logged states, smallest of 3 replays (microseconds)",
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
        units = self.task_units
        header = ["strategy", "status"]
        header += [
            f"{n}: final error [{units[n]}] / inside" if units.get(n) else f"{n}: final error / inside" for n in names
        ]
        header += [f"max violation {k} [{u}]" for k, u in LIMIT_UNITS.items()]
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
            row += [_num(s.violations.get(k)) for k in LIMIT_UNITS]
            row += [_num(s.jerk), _num(s.step_time_us)]
            rows.append(row)
        lines = [
            f"# {self.spec}: strategies compared over {self.duration:g} s",
            "",
            _markdown_table(header, rows),
            "",
            "- final error: distance of the task's final value to its [min, max] range (2-norm over its rows); "
            f"inside: share of the control steps with every row in its bounds (tolerance {ENTER_ABS_TOL:g} + "
            f"{ENTER_REL_TOL:g} max|bound|).",
            "- max violation: largest excess over each hard joint limit during the run (0: kept); "
            "position and velocity of q_v / qdot_v, acceleration (qdot_v[k] - qdot_v[k-1]) / T, static torque K (q_v "
            "- q).",
            "- joint jerk: sum over joints of the integral of |d^3 q_v / dt^3| = |d^2 qdot_v / dt^2| over the run "
            "(second backward difference of the logged qdot_v, at rest before t = 0), as in Liu, Tan & Padois, Figs. "
            "11/14.",
            "- median step: median time of one raw ctypes call of the generated `<prefix>_step_call` (the step, its "
            "arguments bound once), "
            "replayed over the logged states after a reset (smallest median of 3 replays); includes the ctypes call "
            "overhead.",
        ]
        return "\n".join(lines)


def _num(value: float | None) -> str:
    if value is None or not math.isfinite(value):
        return "-"
    return "0" if value == 0 else f"{value:.3g}"


def _markdown_table(header: list[str], rows: list[list[str]]) -> str:
    widths = [max([len(h)] + [len(r[i]) for r in rows]) for i, h in enumerate(header)]

    def line(cells: list[str]) -> str:
        return "| " + " | ".join(c.ljust(w) for c, w in zip(cells, widths, strict=False)) + " |"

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
def _unknown_strategy(name: str) -> SpecError:
    return SpecError(f"unknown strategy '{name}'; available: {', '.join(STRATEGIES)}", Location("--strategies"))


def parse_strategies(text: str | None) -> list[str] | None:
    """The ``--strategies`` argument as a list of names (``None``: every registered one).

    Raises:
        SpecError: an empty list or a name that no registered strategy has (usage, exit 2);
            the message lists the registered strategies.
    """
    if text is None:
        return None
    names = [part.strip() for part in text.split(",") if part.strip()]
    if not names:
        raise SpecError(
            f"no strategy named; give a comma-separated list of: {', '.join(STRATEGIES)}", Location("--strategies")
        )
    unknown = [n for n in names if n not in STRATEGIES]
    if unknown:
        raise _unknown_strategy(unknown[0])
    return list(dict.fromkeys(names))


def strategy_variant(spec: Spec, strategy: str) -> Spec:
    """``spec`` resolved by ``strategy``: its ``controller.strategy`` and its name replaced.

    The name becomes ``<name>_<strategy>`` so that each variant has its own C prefix.
    """
    return dataclasses.replace(
        spec, name=f"{spec.name}_{strategy}", controller=dataclasses.replace(spec.controller, strategy=strategy)
    )


# -- scores -----------------------------------------------------------------------------
def _task_unit(task: dict[str, Any]) -> str:
    return task_unit(str(task.get("type", "")), task.get("rows", ()))


def score_log(strategy: str, log: SimLog, manifest: dict[str, Any], **extra: Any) -> StrategyScore:
    """The measures of one strategy's log (without the step time, which needs the controller).

    Args:
        strategy: the strategy name.
        log: its simulation log.
        manifest: the compiled controller's manifest (task types and row names, for units).
        **extra: further :class:`StrategyScore` fields (status, message, times).
    """
    by_name = {t["name"]: t for t in manifest.get("tasks", ())}
    tasks = tuple(
        TaskScore(name, _task_unit(by_name.get(name, {})), final_task_error(log, name), task_inside_fraction(log, name))
        for name in log.task_names
    )
    per_joint = integrated_jerk(log) if len(log) else None
    extra.setdefault("status", RunStatus.OK)
    return StrategyScore(
        strategy,
        tasks=tasks,
        violations=limit_violations(log),
        jerk=float(per_joint.sum()) if per_joint is not None else math.nan,
        jerk_per_joint=tuple(float(v) for v in per_joint) if per_joint is not None else (),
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
        duration: simulated seconds; default: the scene's ``duration``.
        out_dir: where the builds and logs go; default ``build/compare/<spec name>``.
        progress: report the steps and draw the simulation's progress bar on stderr.

    Returns:
        The :class:`Comparison` (figure and table are written by :func:`write_comparison`).

    Raises:
        SpecError: the spec itself is invalid (located).
        SpecError: an unregistered strategy name; a non-positive duration (usage errors).
    """
    spec = pipeline.load(source)
    names = list(STRATEGIES) if strategies is None else list(strategies)
    unknown = [n for n in names if n not in STRATEGIES]
    if unknown:
        raise _unknown_strategy(unknown[0])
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


def _run_one(
    spec: Spec, name: str, robot: Robot, duration: float | None, out: Path, report: Report, progress: bool
) -> tuple[StrategyScore, SimLog | None]:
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
        partial: SimLog | None = getattr(exc, "log", None)
        if partial is None:
            raise
        log = partial
        status, message = RunStatus.FAILED, str(exc.__cause__ or exc)
        wall = float(log.meta.get("wall_time", math.nan))
    report(f"{name}: time the compiled step over {len(log)} logged states")
    score = score_log(
        name, log, controller.manifest, status=status, message=message, compile_time=compile_time, wall_time=wall
    )
    score = dataclasses.replace(score, step_time_us=median_step_time(controller, log))
    return score, log


# -- outputs ------------------------------------------------------------------------------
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
    skipped = [f"{s.strategy} ({s.status.value})" for s in comparison.scores if s.strategy not in comparison.logs]
    title = f"{comparison.spec}: strategies compared"
    if skipped:
        title += "; not run: " + ", ".join(skipped)
    figure = plot_comparison(
        out / FIGURE,
        comparison.logs,
        strategies=[s.strategy for s in comparison.scores],
        task_names=comparison.task_names,
        units=comparison.task_units,
        title=title,
    )
    return [figure, out / TABLE_MD, out / TABLE_JSON]
