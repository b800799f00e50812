"""``taskdsl serve SPEC --udp 127.0.0.1:PORT [--duration S] [--out DIR] [--mcap]``.

Compiles the spec (reusing an unchanged build in ``DIR/controller``, which holds the
real-time client ``rt_client.c``), then serves the spec's MuJoCo arm over UDP as a stand-in
robot paced at real time (:mod:`taskdsl.sim.udp_robot`) to one client, and prints a report.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from taskdsl.errors import ClientSilent, Location, SimulationError, SpecError, exit_code_help

DEFAULT_OUT_ROOT = Path("build") / "serve"


def add_serve_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``serve`` command to the ``taskdsl`` command line."""
    p = subparsers.add_parser(
        "serve",
        help="serve the spec's MuJoCo arm over UDP as a real-time stand-in robot for rt_client",
        description=__doc__.splitlines()[0],
        epilog=exit_code_help(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("spec", help="the spec file (YAML)")
    p.add_argument("--udp", required=True, metavar="HOST:PORT", help="address to listen on (port 0: any free one)")
    p.add_argument("--allow-remote", action="store_true", help="allow a non-loopback HOST (no authentication!)")
    p.add_argument("--duration", type=float, metavar="S", help="seconds of real time (default: the scene's duration)")
    p.add_argument("--wait", type=float, default=60.0, metavar="S", help="seconds to wait for a client (default 60)")
    p.add_argument(
        "--timeout", type=float, default=0.1, metavar="S", help="hold position after S without a command (default 0.1)"
    )
    p.add_argument("--out", metavar="DIR", help="output folder (default: build/serve/<spec name>)")
    p.add_argument("--mcap", action="store_true", help="write DIR/serve.mcap (pip install taskdsl[mcap])")
    p.set_defaults(func=run_serve_command)
    return p


def _positive(value: float | None, flag: str, upper: float = math.inf) -> None:
    if value is not None and not (math.isfinite(value) and 0 < value <= upper):
        raise SpecError(f"must be a positive number of seconds, at most {upper:g}; got {value!r}", Location(flag))


def run_serve_command(args: argparse.Namespace) -> int:
    """Run ``taskdsl serve`` for parsed ``args``; 0 when the run ended as planned.

    Raises:
        SpecError: a bad spec or option (``--udp`` not loopback without ``--allow-remote``).
        SimulationError: no client came within ``--wait``, or the address cannot be bound.
        ClientSilent: the client went silent; the arm held position (after the report).
    """
    from taskdsl import pipeline
    from taskdsl.model import load_robot
    from taskdsl.outdir import claim_folder
    from taskdsl.sim.measurements import per_joint
    from taskdsl.sim.scene import build_scene, initial_configuration, scene_of
    from taskdsl.sim.udp_robot import MAX_RECORDED_SECONDS, ServeRecord, ServeReport, UdpRobot, parse_udp_address

    address = parse_udp_address(args.udp, allow_remote=args.allow_remote)
    _positive(args.duration, "--duration", MAX_RECORDED_SECONDS if args.mcap else 1e6)
    _positive(args.wait, "--wait", 1e6)
    _positive(args.timeout, "--timeout", 60.0)
    if args.mcap:
        from taskdsl.sim.mcap_log import require_mcap

        require_mcap()
    spec = pipeline.load(args.spec)
    duration = float(args.duration if args.duration is not None else scene_of(spec).duration)
    if args.mcap and duration > MAX_RECORDED_SECONDS:
        raise SpecError(f"--mcap records at most {MAX_RECORDED_SECONDS:g} s; give --duration", Location("--duration"))
    out = claim_folder(Path(args.out) if args.out else DEFAULT_OUT_ROOT / spec.name, "serve")
    controller = pipeline.compile(spec, out / "controller", progress=True)
    robot = load_robot(spec.robot, spec.base_dir)
    rate = float(controller.rate)
    manifest = controller.manifest
    scene = build_scene(spec, robot, control_rate=rate)
    try:
        server = UdpRobot(
            scene,
            per_joint(spec.controller.stiffness, robot.nq, 0.0),
            rate,
            initial_configuration(spec, robot),
            manifest["spec_digest"],
            manifest["rows"],
            address,
            timeout=args.timeout,
        )
    except OSError as exc:
        raise SimulationError(f"cannot listen on {address[0]}:{address[1]}: {exc.strerror}") from None
    report = ServeReport()
    with server:
        host, port = server.address
        print(f"client: cd {out / 'controller'} && {manifest['rt_client_build']} && ./rt_client {host} {port}")
        print(f"listening on {host}:{port}", flush=True)
        client = server.wait_for_client(args.wait, report)
        if client is None:
            raise SimulationError(f"no client greeted the robot within {args.wait:g} s (refused: {report.refused})")
        record = (
            ServeRecord.allocate(int(round(duration * rate)) + 1, robot.nq, manifest["rows"]) if args.mcap else None
        )
        server.run(client, duration, report, record)
    print("\n".join(report.lines()))
    if record is not None:
        from taskdsl.sim.mcap_log import write_serve_mcap

        path = write_serve_mcap(out / "serve.mcap", record.truncated(), manifest)
        print(f"wrote {path}")
    if report.held:
        raise ClientSilent(report.end)
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m taskdsl.sim.serve_cli SPEC ...``: the same as ``taskdsl serve SPEC ...``."""
    from taskdsl.cli import main as taskdsl_main

    return taskdsl_main(["serve", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    raise SystemExit(main())
