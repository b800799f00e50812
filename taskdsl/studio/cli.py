"""``taskdsl studio SPEC [--port P] [--no-browser]`` and ``taskdsl studio --replay OUT_DIR``.

Starts the studio's server on 127.0.0.1, prints ``studio: http://127.0.0.1:P/?token=...``
and opens a browser on it (unless ``--no-browser``); runs until Ctrl-C (status 130).
"""

from __future__ import annotations

import argparse
import importlib.util
import sys

from taskdsl.errors import SpecError, ToolchainError, exit_code_help


def add_studio_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Adds the ``studio`` command to the ``taskdsl`` command line."""
    p = subparsers.add_parser(
        "studio",
        help="watch, tune and edit a spec live in the browser (local web server on 127.0.0.1)",
        description=__doc__.splitlines()[0],
        epilog=exit_code_help(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("spec", nargs="?", help="the spec file (YAML); omitted with --replay")
    p.add_argument("--replay", metavar="OUT_DIR", help="scrub a `taskdsl sim` output folder instead")
    p.add_argument("--port", type=int, default=0, metavar="P", help="port on 127.0.0.1 (default: a free one)")
    p.add_argument("--no-browser", action="store_true", help="print the URL only, do not open a browser")
    p.add_argument("--paused", action="store_true", help="start the simulation paused")
    p.set_defaults(func=run_studio_command)
    return p


def run_studio_command(args: argparse.Namespace) -> int:
    """Runs the studio until it is stopped.

    Raises:
        SpecError: the spec does not validate, or the arguments do not fit (status 2).
        OSError: the port is taken (status 1).
        ToolchainError: starlette or uvicorn is not installed (status 3).
    """
    if (args.spec is None) == (args.replay is None):
        raise SpecError("give a spec file, or --replay OUT_DIR (not both)")
    if not 0 <= args.port <= 65535:
        raise SpecError(f"--port must be 0 (a free port) to 65535; got {args.port}")
    missing = [name for name in ("starlette", "uvicorn") if importlib.util.find_spec(name) is None]
    if missing:
        raise ToolchainError(
            f"taskdsl studio needs {' and '.join(missing)}: pip install 'taskdsl[studio]' (in a clone: -e '.[studio]')"
        )
    from taskdsl.studio.app import open_studio

    return open_studio(
        spec=args.spec,
        replay=args.replay,
        port=args.port,
        browser=not args.no_browser,
        paused=args.paused,
        out=sys.stdout,
    )
