"""``taskdsl sweep`` and ``taskdsl tune``: their argument parsers and commands.

Importing this module loads neither Dask nor Optuna (they load when a command runs).
"""

from __future__ import annotations

import argparse
import math

from taskdsl.errors import Location, SpecError, exit_code_help


def _execution_options(p: argparse.ArgumentParser) -> None:
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=int,
        default=2,
        metavar="W",
        help="worker processes of a local Dask cluster on 127.0.0.1 (default 2; 0: run serially in this process)",
    )
    where.add_argument("--scheduler", metavar="ADDR", help="a running Dask scheduler, e.g. tcp://HOST:8786")
    p.add_argument("--duration", type=float, metavar="S", help="simulated seconds per run (default: the scene's)")
    p.add_argument("--seed", type=int, default=0, help="base seed of the plan (random samples, run seeds); default 0")
    p.add_argument("--out", metavar="DIR", help="output folder (new, empty or this command's own); required")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def add_sweep_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "sweep",
        help="simulate a spec over a grid / random samples of runtime parameters and scene values (Dask)",
        description="Run many simulations of one spec; write DIR/results.csv, results.parquet, summary.png.",
        epilog=exit_code_help(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("spec")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=V1,V2|START:STOP:N",
        help="a grid axis; KEY: a runtime parameter by its manifest name (reach.gain), scene.initial, "
        "scene.disturbances.I.force, <task>.priority, controller.strategy (--list-keys lists them)",
    )
    p.add_argument("--list-keys", action="store_true", help="print the spec's sweep keys and their values, then exit")
    p.add_argument("--random", action="append", default=[], metavar="KEY=LO:HI", help="a uniformly sampled key")
    p.add_argument("--samples", type=int, metavar="N", help="number of random samples (with --random)")
    p.add_argument("--seeds", type=int, default=1, metavar="K", help="runs per point, each with its own seed")
    p.add_argument("--pushes", metavar="random:N", help="N random pushes on the tool link per run, from its seed")
    p.add_argument("--resume", action="store_true", help="continue the sweep in DIR (the same command line)")
    p.add_argument("--keep-logs", action="store_true", help="keep each run's log in DIR/logs/run-<index>")
    p.add_argument("--metric", help="the heatmap's metric with two keys (default: the first task's final error)")
    _execution_options(p)
    p.set_defaults(func=run_sweep_command)
    return p


def add_tune_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "tune",
        help="tune runtime parameters of a spec with Optuna, trials simulated on Dask",
        description="Tune KEYs within [LO, HI] for an objective metric; write DIR/best_spec.yaml and DIR/study.csv.",
        epilog=exit_code_help(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("spec")
    p.add_argument("--objective", required=True, metavar="METRIC", help="a results column, e.g. reach.final_error")
    direction = p.add_mutually_exclusive_group()
    direction.add_argument("--minimize", dest="maximize", action="store_false", help="(default)")
    direction.add_argument("--maximize", dest="maximize", action="store_true")
    p.set_defaults(maximize=False)
    p.add_argument("--param", action="append", default=[], required=True, metavar="KEY=LO:HI", help="a tuned key")
    p.add_argument("--trials", type=int, required=True, metavar="N")
    p.add_argument(
        "--constraint",
        action="append",
        default=[],
        metavar="'METRIC OP NUMBER'",
        help="a feasibility condition, e.g. 'violations == 0' (OP: == <= >= < >)",
    )
    _execution_options(p)
    p.set_defaults(func=run_tune_command)
    return p


def _compact(key) -> str:
    """A key's default for --list-keys: one number for a constant block, the diagonal of a diagonal matrix."""
    import numpy as np

    if not isinstance(key.default, tuple):
        return str(key.default)
    values = np.asarray(key.default)
    rows, cols = key.shape
    form = ""
    if cols > 1:
        matrix = values.reshape(rows, cols, order="F")
        diagonal = rows == cols and np.array_equal(matrix, np.diag(np.diag(matrix)))
        values, form = (np.diag(matrix), "diagonal") if diagonal else (values, "column-major")
    if np.all(values == values[0]):
        return f"{values[0]:g} ({form or 'all'})"
    return "[" + ", ".join(f"{v:g}" for v in values) + "]" + (f" ({form})" if form else "")


def _check_common(args: argparse.Namespace) -> None:
    if args.out is None:
        raise SpecError("--out DIR is required: the folder the results go to", Location("--out"))
    if args.workers is not None and args.workers < 0:
        raise SpecError(f"--workers takes W >= 0; got {args.workers}", Location("--workers"))
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise SpecError(
            f"the duration must be a positive number of seconds; got {args.duration!r}", Location("--duration")
        )


def run_sweep_command(args: argparse.Namespace) -> int:
    from taskdsl.sweep.driver import prepare, sweep
    from taskdsl.sweep.plan import build_plan

    prepared = prepare(args.spec)
    if args.list_keys:
        for key in prepared.catalog.keys.values():
            if key.name in prepared.catalog.initial:
                continue
            print(f"{key.name:40s} {key.kind:9s} {key.shape[0]}x{key.shape[1]:<4d} {_compact(key)}")
        return 0
    _check_common(args)
    if args.metric is not None:
        from taskdsl.sweep.metrics import metric_columns

        columns = metric_columns([t.name for t in prepared.spec.tasks])
        if args.metric not in columns:
            raise SpecError(f"unknown metric '{args.metric}'; available: {', '.join(columns)}", Location("--metric"))
    plan = build_plan(
        prepared.catalog,
        args.set,
        args.random,
        samples=args.samples,
        seeds=args.seeds,
        pushes=args.pushes,
        duration=args.duration,
        base_seed=args.seed,
        push_body=prepared.push_body,
    )
    outcome = sweep(
        prepared,
        plan,
        args.out,
        workers=args.workers,
        scheduler=args.scheduler,
        resume=args.resume,
        keep_logs=args.keep_logs,
        progress=not args.no_progress,
        metric=args.metric,
    )
    print(f"{len(outcome.rows)} runs, {outcome.failed} failed or not run (see the status and error columns)")
    print("wrote " + ", ".join(str(p) for p in outcome.written))
    return 0


def run_tune_command(args: argparse.Namespace) -> int:
    from taskdsl.sweep.driver import prepare
    from taskdsl.sweep.tune import tune

    _check_common(args)
    prepared = prepare(args.spec)
    outcome = tune(
        prepared,
        args.param,
        objective=args.objective,
        maximize=args.maximize,
        trials=args.trials,
        constraints=args.constraint,
        out=args.out,
        workers=args.workers,
        scheduler=args.scheduler,
        duration=args.duration,
        seed=args.seed,
        progress=not args.no_progress,
    )
    print(outcome.summary())
    print("wrote " + ", ".join(str(p) for p in outcome.written))
    return 0
