"""``taskdsl tune``: Optuna chooses the values of ``--param`` keys, Dask simulates the trials.

Trials are asked in batches of one per worker, run on the same cluster a sweep uses, and
told back in trial order, so a study with a given ``--seed`` (Optuna's TPE sampler) is the
same however the workers finish. ``--constraint 'METRIC OP NUMBER'`` marks trials feasible
or not (Optuna's constrained TPE); a trial whose run failed or is infeasible cannot be best.
Output: ``study.csv`` / ``study.parquet`` (one row per trial: its values, objective,
feasibility and every metric), ``best_spec.yaml`` (a copy of the spec with the best values
written in) and ``plan.json``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import operator
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from taskdsl.errors import Location, SpecError, ToolchainError
from taskdsl.outdir import check_target, claim_folder
from taskdsl.spec import Spec
from taskdsl.spec.dump import dump_spec
from taskdsl.sweep import execute, results
from taskdsl.sweep.driver import OUTPUT_KIND, Prepared, compile_variants, run_tasks
from taskdsl.sweep.keys import CODE, SCENE, Key
from taskdsl.sweep.plan import Plan, Run, parse_random, run_seed
from taskdsl.sweep.worker import OK

_CONSTRAINT = re.compile(r"^\s*([A-Za-z_][\w.]*)\s*(==|<=|>=|<|>)\s*([-+0-9.eE]+)\s*$")
_COMPARE = {"==": operator.eq, "<=": operator.le, ">=": operator.ge, "<": operator.lt, ">": operator.gt}
BEST_SPEC = "best_spec.yaml"


@dataclass(frozen=True)
class Constraint:
    metric: str
    op: str
    bound: float

    def violation(self, value: float) -> float:
        """Optuna's convention: <= 0 feasible."""
        if not math.isfinite(value):
            return math.inf
        if self.op == "==":
            return abs(value - self.bound)
        if self.op in ("<=", "<"):
            return value - self.bound if not _COMPARE[self.op](value, self.bound) else min(value - self.bound, 0.0)
        return self.bound - value if not _COMPARE[self.op](value, self.bound) else min(self.bound - value, 0.0)

    def holds(self, value: float) -> bool:
        return math.isfinite(value) and _COMPARE[self.op](value, self.bound)


def parse_constraint(text: str, columns: list[str]) -> Constraint:
    match = _CONSTRAINT.match(text)
    where = Location("--constraint")
    if match is None:
        raise SpecError(f"'{text}': expected 'METRIC OP NUMBER' with OP one of == <= >= < >", where)
    if match[1] not in columns:
        raise SpecError(f"unknown metric '{match[1]}'; available: {', '.join(columns)}", where)
    return Constraint(match[1], match[2], float(match[3]))


@dataclass
class TuneOutcome:
    out: Path
    objective: str
    best: dict[str, Any] | None
    written: list[Path]

    def summary(self) -> str:
        if self.best is None:
            return f"no feasible trial; {self.objective} not improved (see the study table)"
        values = ", ".join(f"{k}={v:.6g}" for k, v in self.best["params"].items())
        return f"best trial {self.best['trial']}: {self.objective} = {self.best['value']:.6g} with {values}"


def spec_with_values(spec: Spec, values: dict[str, float]) -> Spec:
    """``spec`` with tuned scalar values written into its fields (what ``best_spec.yaml`` holds)."""
    controller, limits, tasks = spec.controller, spec.limits, list(spec.tasks)
    for name, value in values.items():
        section, _, field_name = name.rpartition(".")
        if section == "controller" and field_name in ("regularization", "stiffness"):
            setting: dict[str, Any] = {field_name: value if field_name == "regularization" else (value,)}
            controller = dataclasses.replace(controller, **setting)
        elif section == "limits" and field_name in ("velocity", "acceleration", "torque"):
            limit: dict[str, Any] = {field_name: (value,)}
            limits = dataclasses.replace(limits, **limit)
        elif field_name == "gain" and any(t.name == section for t in tasks):
            tasks = [dataclasses.replace(t, gain=value) if t.name == section else t for t in tasks]
        else:
            raise SpecError(f"'{name}' cannot be tuned (not a spec field taskdsl can write back)", Location("--param"))
    robot = spec.robot
    if robot.urdf is not None and not Path(robot.urdf).is_absolute() and spec.base_dir is not None:
        # The copy lives in another folder: its URDF path must not depend on where the spec was.
        robot = dataclasses.replace(robot, urdf=str((Path(spec.base_dir) / robot.urdf).resolve()))
    return dataclasses.replace(spec, controller=controller, limits=limits, tasks=tuple(tasks), robot=robot)


def tune(
    prepared: Prepared,
    params: list[str],
    *,
    objective: str,
    maximize: bool,
    trials: int,
    constraints: list[str],
    out: str | os.PathLike,
    workers: int = 2,
    scheduler: str | None = None,
    duration: float | None = None,
    seed: int = 0,
    progress: bool = True,
) -> TuneOutcome:
    """Run the study; every check (keys, ranges, metric, constraints, folder) before anything is written."""
    from taskdsl.sweep.metrics import metric_columns

    try:
        import optuna
    except ImportError:
        raise ToolchainError("taskdsl tune needs Optuna: pip install 'taskdsl[sweep]'") from None
    execute.check_scheduler(scheduler)
    tuned: list[tuple[Key, float, float]] = [parse_random(p, prepared.catalog) for p in params]
    for key, _, _ in tuned:
        if key.kind in (CODE, SCENE):
            raise SpecError(f"'{key.name}': tune takes runtime parameters only", Location("--param"))
        spec_with_values(prepared.spec, {key.name: 0.0})  # can it be written back?
    columns = metric_columns([t.name for t in prepared.spec.tasks])
    if objective not in columns:
        raise SpecError(f"unknown metric '{objective}'; available: {', '.join(columns)}", Location("--objective"))
    conditions = [parse_constraint(c, columns) for c in constraints]
    if trials < 1:
        raise SpecError(f"--trials takes N >= 1; got {trials}", Location("--trials"))
    keys = [k.name for k, _, _ in tuned]
    plan = Plan(prepared.spec.name, keys, [], [()], duration, None, {"tune": objective, "seed": seed})

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sampler = optuna.samplers.TPESampler(
        seed=seed, constraints_func=(lambda t: t.user_attrs.get("constraints", [math.inf])) if conditions else None
    )
    study = optuna.create_study(direction="maximize" if maximize else "minimize", sampler=sampler)
    batch = max(1, workers) if scheduler is None else 2
    rows: list[dict[str, Any]] = []
    check_target(out, OUTPUT_KIND)
    with contextlib.ExitStack() as stack:
        client = (
            None
            if (workers == 0 and scheduler is None)
            else stack.enter_context(execute.dask_client(workers, scheduler))
        )
        folder = claim_folder(out, OUTPUT_KIND)  # after the cluster: one that cannot start writes nothing
        prepared.variants = [prepared.spec]
        compile_variants(prepared, progress)
        bar = execute.RunProgress(trials, enabled=progress, label="tune")
        if client is not None and scheduler is not None:
            batch = max(1, len(client.scheduler_info().get("workers", {})))
        while len(rows) < trials:
            asked = [study.ask() for _ in range(min(batch, trials - len(rows)))]
            runs = [
                Run(
                    t.number,
                    run_seed(seed, t.number),
                    tuple((k.name, t.suggest_float(k.name, lo, hi)) for k, lo, hi in tuned),
                )
                for t in asked
            ]
            got: dict[int, dict[str, Any]] = {}

            def collect(row: dict[str, Any], got: dict[int, dict[str, Any]] = got) -> None:
                got[row["run"]] = row
                bar.update(row["status"] == OK)

            run_tasks(
                prepared,
                plan,
                runs,
                workers=workers,
                scheduler=scheduler,
                log_dir=None,
                on_row=collect,
                client=client,
            )
            for trial in asked:  # in trial order: the same study however the workers finished
                row = got[trial.number]
                value = float(row.get(objective, math.nan))
                feasible = row["status"] == OK and all(c.holds(float(row.get(c.metric, math.nan))) for c in conditions)
                trial.set_user_attr(
                    "constraints", [c.violation(float(row.get(c.metric, math.nan))) for c in conditions] or [0.0]
                )
                if row["status"] == OK and math.isfinite(value):
                    study.tell(trial, value)
                else:
                    study.tell(trial, state=optuna.trial.TrialState.FAIL)
                rows.append({"trial": trial.number, "objective": value, "feasible": feasible, **row})
    bar.close()
    feasible_rows = [r for r in rows if r["feasible"] and math.isfinite(r["objective"])]
    best = None
    if feasible_rows:
        pick = max if maximize else min
        chosen = pick(
            feasible_rows, key=lambda r: (r["objective"], -r["trial"]) if maximize else (r["objective"], r["trial"])
        )
        best = {"trial": chosen["trial"], "value": chosen["objective"], "params": {k: float(chosen[k]) for k in keys}}
    results.write_plan(folder, plan)
    written = results.write_tables(folder, rows, keys, stem="study", lead=("trial", "objective", "feasible"))
    if best is not None:
        best_spec = spec_with_values(prepared.spec, best["params"])
        header = (
            f"# Tuned by taskdsl tune from {prepared.spec.source or prepared.spec.name}: trial {best['trial']} of "
            f"{trials}, {objective} = {best['value']!r} ({'max' if maximize else 'min'}imized"
            + (
                ", subject to " + " and ".join(f"{c.metric} {c.op} {c.bound:g}" for c in conditions)
                if conditions
                else ""
            )
            + ")\n# "
            + ", ".join(f"{k} = {v!r}" for k, v in best["params"].items())
            + "\n"
        )
        path = folder / BEST_SPEC
        path.write_text(header + dump_spec(best_spec))
        written.append(path)
    return TuneOutcome(folder, objective, best, written)
