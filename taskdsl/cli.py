"""The ``taskdsl`` command line: validate, schema, inspect, compile, sim.

User errors (:class:`~taskdsl.errors.TaskdslError`) are printed as located messages and
exit with status 2; nothing else is printed for them (no traceback).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

from taskdsl.errors import SpecError, TaskdslError

EXIT_USER_ERROR = 2


def _cmd_validate(args: argparse.Namespace) -> int:
    from taskdsl import pipeline

    print(pipeline.validate(args.spec).summary())
    return 0


def _cmd_schema(args: argparse.Namespace) -> int:
    from taskdsl.spec import json_schema

    print(json.dumps(json_schema(), indent=2))
    return 0


def _cmd_inspect(args: argparse.Namespace) -> int:
    from taskdsl import pipeline

    print(pipeline.validate(args.spec).describe())
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="taskdsl", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("validate", help="check a spec; print a one-line summary or every error")
    p.add_argument("spec")
    p.set_defaults(func=_cmd_validate)

    p = sub.add_parser("schema", help="print the JSON Schema of the spec format")
    p.set_defaults(func=_cmd_schema)

    p = sub.add_parser("inspect", help="print the resolved hierarchy: levels, tasks, dimensions, bounds")
    p.add_argument("spec")
    p.set_defaults(func=_cmd_inspect)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except SpecError as exc:
        for diagnostic in exc.diagnostics:
            print(diagnostic, file=sys.stderr)
        return EXIT_USER_ERROR
    except TaskdslError as exc:
        print(f"taskdsl: error: {exc}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        return 130
