"""``taskdsl sim SPEC [--duration S] [--out DIR] [--plot] [--video] [--viewer] [--mcap]``.

Compiles the spec (reusing an unchanged build in ``DIR/controller``), simulates its scene,
writes the log (``log.npz``, ``log.csv``) into ``DIR`` (default ``build/sim/<spec name>``)
and prints the summary table. :func:`add_sim_parser` adds the command to the ``taskdsl``
parser.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from taskdsl.errors import SimulationError, exit_code_help

DEFAULT_OUT_ROOT = Path("build") / "sim"
# What a sim folder may hold from before taskdsl marked its output folders (taskdsl.outdir).
SIM_OUTPUTS = ("log.npz", "log.csv", "scene.xml", "video.mp4", "tasks.png", "joints.png", "wrench.png", "controller")


def add_sim_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``sim`` command to the ``taskdsl`` command line.

    Args:
        subparsers: what ``parser.add_subparsers()`` returned.

    Returns:
        The ``sim`` sub-parser (its ``func`` default runs the command).
    """
    p = subparsers.add_parser(
        "sim",
        help="simulate a spec on the MuJoCo arm under joint impedance; print a summary",
        description=__doc__.splitlines()[0],
        epilog=exit_code_help(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("spec", help="the spec file (YAML)")
    p.add_argument("--duration", type=float, metavar="S", help="simulated seconds (default: the scene's duration)")
    p.add_argument("--out", metavar="DIR", help="output folder (default: build/sim/<spec name>)")
    p.add_argument("--plot", action="store_true", help="write tasks.png, joints.png, wrench.png (paper Fig. 4 style)")
    p.add_argument("--video", action="store_true", help="write video.mp4, rendered offscreen (works headless)")
    p.add_argument("--viewer", action="store_true", help="open MuJoCo's interactive viewer (needs a display)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument("--mcap", action="store_true", help="write log.mcap, ROS 2 messages (pip install taskdsl[mcap])")
    p.set_defaults(func=run_sim_command)
    return p


def run_sim_command(args: argparse.Namespace) -> int:
    """Run ``taskdsl sim`` for parsed ``args``; returns the exit status (0: completed).

    Raises:
        SpecError: bad spec or scene (the CLI prints it located).
        SimulationError: the run cannot run as asked, or (``SimulationUnstable``) went
            unstable; the summary of a partial log is printed first and the log is kept in
            the output folder (marked partial).
        Interrupted: Ctrl-C during the run: the same, for the rows simulated until then.
    """
    from taskdsl import pipeline
    from taskdsl.model import load_robot
    from taskdsl.outdir import claim_folder
    from taskdsl.sim.run import simulate
    from taskdsl.sim.summary import format_summary

    if args.mcap:  # refused before the run when the packages are missing
        from taskdsl.sim.mcap_log import require_mcap

        require_mcap()
    spec = pipeline.load(args.spec)
    out = claim_folder(Path(args.out) if args.out else DEFAULT_OUT_ROOT / spec.name, "sim", legacy=SIM_OUTPUTS)
    controller = pipeline.compile(spec, out / "controller", progress=not args.no_progress)
    robot = load_robot(spec.robot, spec.base_dir)
    try:
        result = simulate(
            spec,
            controller,
            robot,
            duration=args.duration,
            out_dir=out,
            progress=not args.no_progress,
            video=args.video,
            viewer=args.viewer,
        )
    except (SimulationError, KeyboardInterrupt) as exc:
        log = getattr(exc, "log", None)
        if log is not None and len(log):
            print(format_summary(log))
            if args.plot:
                _plot(log, out)
        raise
    print(format_summary(result.log))
    written = [out / "log.npz", out / "log.csv"]
    if args.plot:
        written += _plot(result.log, out)
    if result.video_path is not None:
        written.append(result.video_path)
    if args.mcap:
        from taskdsl.sim.mcap_log import write_sim_mcap

        written.append(write_sim_mcap(result.log, out / "log.mcap"))
    print("\nwrote " + ", ".join(str(p) for p in written))
    return 0


def _plot(log, out: Path) -> list[Path]:
    from taskdsl.sim.plot import plot_log

    return plot_log(log, out)


def main(argv: list[str] | None = None) -> int:
    """``python -m taskdsl.sim.cli SPEC ...``: the same as ``taskdsl sim SPEC ...``."""
    from taskdsl.cli import main as taskdsl_main

    return taskdsl_main(["sim", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    raise SystemExit(main())
