"""The ``taskdsl`` command line: validate, schema, robots, inspect, compile, compare, sim, serve, studio, sweep, tune.

Errors taskdsl raises on purpose (:class:`~taskdsl.errors.TaskdslError`) are printed as
located messages, without a traceback, and exit with their class's status
(:data:`~taskdsl.errors.EXIT_CODES`, shown by ``--help``); Ctrl-C exits with 130; only an
unexpected exception (a bug) prints its traceback, with status 70.
"""

from __future__ import annotations

import argparse
import json
import sys
import traceback
from collections.abc import Sequence

from taskdsl.errors import SpecError, TaskdslError, exit_code_help, exit_code_of


def _cmd_validate(args: argparse.Namespace) -> int:
    from taskdsl import pipeline

    print(pipeline.validate(args.spec).summary())
    return 0


def _cmd_schema(args: argparse.Namespace) -> int:
    from taskdsl.pipeline import json_schema  # with the model's built-in robots

    print(json.dumps(json_schema(), indent=2))
    return 0


def _cmd_inspect(args: argparse.Namespace) -> int:
    from taskdsl import pipeline

    print(pipeline.validate(args.spec).describe())
    return 0


def _cmd_compile(args: argparse.Namespace) -> int:
    from taskdsl import pipeline

    controller = pipeline.compile(args.spec, args.out, solver=args.solver, progress=True, force=args.force)
    print(f"{controller.folder}/{controller.manifest['library']}")
    print(f"example without Python: cd {controller.folder} && {controller.manifest['example_build']} && ./example")
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    from taskdsl import pipeline
    from taskdsl.comparison import DEFAULT_OUT_ROOT, compare, parse_strategies, write_comparison
    from taskdsl.outdir import claim_folder

    spec = pipeline.load(args.spec)
    strategies = parse_strategies(args.strategies)
    out = claim_folder(args.out or DEFAULT_OUT_ROOT / spec.name, "compare")
    comparison = compare(spec, strategies, duration=args.duration, out_dir=out, progress=not args.no_progress)
    written = write_comparison(comparison)
    print(comparison.to_markdown())
    print("\nwrote " + ", ".join(str(p) for p in written))
    return 0 if comparison.all_ran else 1


def _cmd_robots(args: argparse.Namespace) -> int:
    from taskdsl.model.robot import describe_robot, load_robot, robot_catalog
    from taskdsl.spec.types import RobotSpec

    if args.name is None:
        print("\n".join(robot_catalog()))
        return 0
    if args.name.endswith((".urdf", ".xml")):
        key = "urdf" if args.name.endswith(".urdf") else "mjcf"
        spec = RobotSpec(builtin=None, **{key: args.name})
    else:
        spec = RobotSpec(builtin=args.name)
    print("\n".join(describe_robot(load_robot(spec, "."))))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="taskdsl",
        description=__doc__.splitlines()[0],
        epilog=exit_code_help(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("validate", help="check a spec; print a one-line summary or every error")
    p.add_argument("spec")
    p.set_defaults(func=_cmd_validate)

    p = sub.add_parser("schema", help="print the JSON Schema of the spec format")
    p.set_defaults(func=_cmd_schema)

    p = sub.add_parser("robots", help="list the robots a spec may name; with NAME, its joints and frames")
    p.add_argument("name", nargs="?", help="a robot name, or a URDF/MJCF file")
    p.set_defaults(func=_cmd_robots)

    p = sub.add_parser("inspect", help="print the resolved hierarchy: levels, tasks, dimensions, bounds")
    p.add_argument("spec")
    p.set_defaults(func=_cmd_inspect)

    from taskdsl.spec.types import SOLVERS

    p = sub.add_parser("compile", help="compile a spec to a C controller library in DIR")
    p.add_argument("spec")
    p.add_argument(
        "-o",
        "--out",
        required=True,
        metavar="DIR",
        help="output folder: new, empty or an earlier taskdsl output (replaced as a whole)",
    )
    p.add_argument("--solver", choices=SOLVERS, default=None, help="embedded QP solver (default: the spec's)")
    p.add_argument("--force", action="store_true", help="rebuild even if the spec is unchanged")
    p.set_defaults(func=_cmd_compile)

    p = sub.add_parser(
        "compare", help="simulate a spec under several strategies; write compare.png, compare.md, compare.json"
    )
    p.add_argument("spec")
    p.add_argument("--strategies", metavar="A,B", help="comma-separated strategies (default: every registered one)")
    p.add_argument("--duration", type=float, metavar="S", help="simulated seconds (default: the scene's duration)")
    p.add_argument("--out", metavar="DIR", help="output folder (default: build/compare/<spec name>)")
    p.add_argument("--no-progress", action="store_true", help="no progress on stderr")
    p.set_defaults(func=_cmd_compare)

    try:
        from taskdsl.sim.cli import add_serve_parser, add_sim_parser
    except ImportError:  # the simulation layer is optional at import time
        pass
    else:
        add_sim_parser(sub)
        add_serve_parser(sub)  # the robot over UDP (issue 15.6)

    from taskdsl.studio.cli import add_studio_parser  # needs no optional package until it runs

    add_studio_parser(sub)

    from taskdsl.sweep.cli import add_sweep_parser, add_tune_parser  # loads neither Dask nor Optuna

    add_sweep_parser(sub)
    add_tune_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except SpecError as exc:
        for diagnostic in exc.diagnostics:
            print(diagnostic, file=sys.stderr)
        return exc.exit_code
    except TaskdslError as exc:
        print(f"taskdsl: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt as exc:
        print(f"taskdsl: {exc or 'interrupted'}", file=sys.stderr)
        return exit_code_of(exc)
    except BrokenPipeError:  # e.g. `taskdsl schema | head`
        sys.stderr.close()
        return 0
    except OSError as exc:  # a file that cannot be read or written: the message names it
        print(f"taskdsl: error: {exc}", file=sys.stderr)
        return exit_code_of(exc)
    except Exception as exc:  # noqa: BLE001  (a bug: the traceback is for its report)
        traceback.print_exc()
        print(
            f"taskdsl: internal error ({type(exc).__name__}); please report it with the traceback above",
            file=sys.stderr,
        )
        return exit_code_of(exc)
