"""Real-time figures of the robot over UDP: ``python benchmarks/udp_realtime.py [--runs 3] [--seconds 8]``.

Runs ``taskdsl serve specs/table2_point_to_point.yaml --udp 127.0.0.1:0`` (the stand-in
robot, Python) and the generated ``rt_client`` (C) against it on loopback, ``--runs`` times,
and writes both reports per run (deadline misses, wake-up latency, worst cycle and step,
round trip, the server's tick lateness, the final contact force), the machine and its load
to ``benchmarks/results/udp_realtime.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import select
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SPEC = ROOT / "specs" / "table2_point_to_point.yaml"
BUILD = ROOT / "benchmarks" / "build" / "udp_realtime"
RESULT = ROOT / "benchmarks" / "results" / "udp_realtime.json"


def _report(text: str) -> dict[str, str]:
    return dict(m.groups() for m in re.finditer(r"^([a-z][^:\n]*): (.*)$", text, re.MULTILINE))


def _serve(seconds: float) -> tuple[subprocess.Popen, int]:
    command = [sys.executable, "-m", "taskdsl", "serve", str(SPEC), "--udp", "127.0.0.1:0", "--out", str(BUILD)]
    proc = subprocess.Popen([*command, "--duration", str(seconds)], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    assert proc.stdout is not None
    seen = b""
    until = time.monotonic() + 300
    while time.monotonic() < until and proc.poll() is None:
        if select.select([proc.stdout], [], [], 1.0)[0]:
            seen += os.read(proc.stdout.fileno(), 4096)
            found = re.search(rb"^listening on 127\.0\.0\.1:(\d+)$", seen, re.MULTILINE)
            if found:
                return proc, int(found.group(1))
    proc.kill()
    raise SystemExit("the server did not start: " + seen.decode())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=8.0)
    args = parser.parse_args()
    runs = []
    for _ in range(args.runs):
        load = os.getloadavg()[0]
        proc, port = _serve(args.seconds)
        controller = BUILD / "controller"
        manifest = json.loads((controller / "manifest.json").read_text())
        if not (controller / "rt_client").exists():
            subprocess.run(manifest["rt_client_build"], shell=True, cwd=controller, check=True)
        client = subprocess.run([str(controller / "rt_client"), "127.0.0.1", str(port)], capture_output=True, text=True)
        server_out, _ = proc.communicate(timeout=120)
        runs.append({"load_before": load, "client": _report(client.stdout), "server": _report(server_out.decode())})
        print(json.dumps(runs[-1], indent=1))
    cpu = next((line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name")), "")
    result = {
        "machine": {"cpu": cpu, "cores": os.cpu_count(), "kernel": platform.release()},
        "seconds": args.seconds,
        "runs": runs,
    }
    RESULT.write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {RESULT}")


if __name__ == "__main__":
    main()
