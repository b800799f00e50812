"""Headless speed of ``taskdsl sim`` on the Table II spec: ``python benchmarks/sim_speed.py``.

Compiles ``specs/table2_point_to_point.yaml`` (reusing an unchanged build), simulates its
10 s scene headless a few times and reports the real-time ratio (simulated seconds per wall
second; the goal is at least 20). For scale it also times, each alone from Python, the
compiled controller's bare C call (replayed on the logged states) and MuJoCo's physics of
one control period (two 1 ms steps); in the run both are called from the C loop
(``sim/impedance_loop.c``), which adds next to nothing. Everything goes to
``benchmarks/results/sim_speed.json``.
"""

from __future__ import annotations

import os

# One thread for the math libraries, as in the rest of the benchmark suite: the runner is
# single-threaded and threads only add noise on a 2-core machine.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SPEC = ROOT / "specs" / "table2_point_to_point.yaml"
BUILD = ROOT / "benchmarks" / "build" / "sim_speed"
RESULT = ROOT / "benchmarks" / "results" / "sim_speed.json"
GOAL = 20.0


def _per_call(fn, calls: int) -> float:
    """Median over 5 rounds of the mean seconds per call of ``fn(i)``."""
    rounds = []
    for _ in range(5):
        start = time.perf_counter()
        for i in range(calls):
            fn(i)
        rounds.append((time.perf_counter() - start) / calls)
    return statistics.median(rounds)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="simulations to run (the best counts; default 3)")
    parser.add_argument("--duration", type=float, default=None, help="simulated seconds (default: the spec's 10 s)")
    parser.add_argument("--out", type=Path, default=RESULT, help=f"result file (default {RESULT.relative_to(ROOT)})")
    args = parser.parse_args(argv)

    import mujoco
    import numpy as np

    from taskdsl import pipeline
    from taskdsl.model import load_robot
    from taskdsl.sim.metrics import median_step_time
    from taskdsl.sim.run import simulate
    from taskdsl.sim.scene import build_scene

    spec = pipeline.load(SPEC)
    controller = pipeline.compile(spec, BUILD / "controller")
    robot = load_robot(spec.robot, spec.base_dir)

    runs = []
    log = None
    for _ in range(max(1, args.repeats)):
        cpu_start = time.process_time()
        result = simulate(spec, controller, robot, duration=args.duration, progress=False)
        cpu = time.process_time() - cpu_start
        runs.append(
            {
                "sim_time_s": result.sim_time,
                "wall_time_s": result.wall_time,
                "realtime_factor": result.realtime_factor,
                # CPU seconds of this process (including the log's post-processing): on a
                # shared machine the wall clock also counts time spent waiting for a core.
                "cpu_time_s": cpu,
                "cpu_realtime_factor": result.sim_time / cpu if cpu > 0 else None,
            }
        )
        log = result.log
    best = max(r["realtime_factor"] for r in runs)
    best_cpu = max(r["cpu_realtime_factor"] or 0.0 for r in runs)
    steps = len(log)
    step_s = min(r["wall_time_s"] for r in runs) / steps

    # For scale: the controller's bound C call replayed on the logged states (the replay
    # `taskdsl compare` times), and the physics of one period.
    q = log["q"]
    ctrl_s = median_step_time(controller, log) * 1e-6
    scene = build_scene(spec, robot, control_rate=controller.rate)
    model = scene.model
    data = mujoco.MjData(model)
    data.qpos[scene.qpos_adr] = q[steps // 2]
    substeps = int(round(1.0 / (controller.rate * model.opt.timestep)))
    physics_s = _per_call(lambda i: mujoco.mj_step(model, data, substeps), 2000)

    record = {
        "benchmark": "sim_speed",
        "spec": str(SPEC.relative_to(ROOT)),
        "goal_realtime_factor": GOAL,
        "realtime_factor": best,
        "cpu_realtime_factor": best_cpu,
        "meets_goal": best >= GOAL,
        "runs": runs,
        "control_steps": steps,
        "per_step_us": {
            "total": step_s * 1e6,
            "controller_c_call_alone": ctrl_s * 1e6,
            "physics_alone": physics_s * 1e6,
        },
        "completed": bool(log.meta.get("completed")),
        "machine": {
            "platform": platform.platform(),
            "python": platform.python_version(),
            "cpus": os.cpu_count(),
            "load_average_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
            "mujoco": mujoco.__version__,
            "numpy": np.__version__,
        },
        "measured_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(record, indent=2) + "\n")

    per = record["per_step_us"]
    print(f"Table II simulation ({runs[0]['sim_time_s']:.1f} s simulated, {steps} control steps)")
    for i, r in enumerate(runs, 1):
        print(
            f"  run {i}: {r['wall_time_s']:.3f} s wall, {r['realtime_factor']:.1f}x real time "
            f"({r['cpu_time_s']:.3f} s CPU: {r['cpu_realtime_factor']:.1f}x)"
        )
    print(
        f"best: {best:.1f}x real time (goal >= {GOAL:g}x: {'met' if best >= GOAL else 'NOT met'}); per control step "
        f"{per['total']:.0f} us (timed alone from Python: controller C step {per['controller_c_call_alone']:.0f} us, "
        f"physics {per['physics_alone']:.0f} us)"
    )
    load = record["machine"]["load_average_1min"]
    if load is not None and load > 1.5:
        print(f"note: load average {load:.1f} on {os.cpu_count()} CPUs; the wall-clock figure is pessimistic")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
