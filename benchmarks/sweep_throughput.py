"""Throughput of ``taskdsl sweep`` on a local Dask cluster: runs per minute, serially and on 1 and 2 workers.

20 runs of 2 s Table II simulations (``specs/table2_point_to_point.yaml``, reach.gain over 20
values: one compiled controller), on a loopback LocalCluster of W single-threaded worker
processes. Each cluster is warmed up first (one run per worker: imports, the controller
found by the worker), then the 20 runs are timed from submission to the last result, three
times; the best of the three is reported (all three are in the JSON). Overhead per run:
(elapsed x W - sum of the runs' own time inside the worker) / runs, i.e. what scheduling,
transfer and the driver cost each run (and, on a busy machine, the time the OS gave other
processes), compared with the run itself and with the 2 s simulated; and the difference
between 1 Dask worker and a plain loop in this process over the same runs.
Writes benchmarks/results/sweep_throughput.json.

    python benchmarks/sweep_throughput.py   (needs pip install -e '.[sweep]')
"""

from __future__ import annotations

import contextlib
import json
import platform
import statistics
import subprocess
import time
from pathlib import Path

from taskdsl.sweep import execute
from taskdsl.sweep.driver import check_variants, compile_variants, prepare, run_tasks
from taskdsl.sweep.plan import build_plan

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "specs" / "table2_point_to_point.yaml"
RUNS, DURATION, REPEATS = 20, 2.0, 3


def machine() -> str:
    out = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
    model = next((line.split(":", 1)[1].strip() for line in out.splitlines() if line.startswith("Model name")), "?")
    return f"{model}, {len(__import__('os').sched_getaffinity(0))} cores, {platform.platform()}"


def measure(prepared, workers: int) -> dict:
    """The best of REPEATS sweeps of the same 20 runs (a shared machine slows some of them)."""
    plan = build_plan(prepared.catalog, [f"reach.gain=0.5:5:{RUNS}"], [], samples=None, seeds=1, pushes=None,
                      duration=DURATION, base_seed=0, push_body=None)  # fmt: skip
    warm = build_plan(prepared.catalog, [f"reach.gain=1:2:{max(workers, 1)}"], [], samples=None, seeds=1, pushes=None,
                      duration=0.2, base_seed=1, push_body=None)  # fmt: skip
    with contextlib.ExitStack() as stack:
        client = stack.enter_context(execute.dask_client(workers, None)) if workers else None

        def sweep(runs, rows: list) -> float:
            start = time.perf_counter()
            run_tasks(prepared, plan, runs, workers=workers, scheduler=None, log_dir=None, on_row=rows.append,
                      client=client)  # fmt: skip
            return time.perf_counter() - start

        sweep(warm.runs, [])
        trials = []
        for _ in range(REPEATS):
            rows: list[dict] = []
            trials.append(summary(workers, rows, sweep(plan.runs, rows)))
    best = max(trials, key=lambda t: t["runs_per_minute"])
    return {**best, "runs_per_minute_of_each_repeat": [t["runs_per_minute"] for t in trials]}


def summary(workers: int, rows: list[dict], elapsed: float) -> dict:
    run_times = [r["run_time"] for r in rows]
    overhead = (elapsed * max(workers, 1) - sum(run_times)) / len(rows)
    return {
        "workers": workers,
        "runs": len(rows),
        "ok": sum(r["status"] == "ok" for r in rows),
        "elapsed_s": elapsed,
        "runs_per_minute": 60.0 * len(rows) / elapsed,
        "median_run_s": statistics.median(run_times),
        "median_sim_loop_s": statistics.median(r["wall_time"] for r in rows),
        "overhead_per_run_s": overhead,
        "overhead_share_of_run": overhead / statistics.median(run_times),
        "overhead_share_of_simulated_2s": overhead / DURATION,
    }


def main() -> None:
    prepared = prepare(SPEC)
    plan = build_plan(prepared.catalog, [], [], samples=None, seeds=1, pushes=None, duration=DURATION, base_seed=0,
                      push_body=None)  # fmt: skip
    check_variants(prepared, plan)
    compile_variants(prepared, progress=False)
    load = Path("/proc/loadavg").read_text().split()[:3]
    results = [measure(prepared, 0), measure(prepared, 1), measure(prepared, 2)]
    serial, one, two = results
    report = {
        "machine": machine(),
        "load_average_before": load,
        "load_average_after": Path("/proc/loadavg").read_text().split()[:3],
        "spec": SPEC.name,
        "runs": RUNS,
        "duration_s": DURATION,
        "results": results,
        "speedup_2_over_1": two["runs_per_minute"] / one["runs_per_minute"],
        # What Dask adds per run: one worker against the same runs in a plain loop.
        "dask_overhead_per_run_s": (one["elapsed_s"] - serial["elapsed_s"]) / RUNS,
    }
    out = ROOT / "benchmarks" / "results" / "sweep_throughput.json"
    out.write_text(json.dumps(report, indent=2) + "\n")
    for r in results:
        print(
            f"{r['workers'] or 'serial, no'} worker(s): {r['runs_per_minute']:.0f} runs/min, "
            f"median run {r['median_run_s'] * 1e3:.0f} ms, "
            f"overhead {r['overhead_per_run_s'] * 1e3:.1f} ms/run ({100 * r['overhead_share_of_run']:.1f} % of a run, "
            f"{100 * r['overhead_share_of_simulated_2s']:.2f} % of 2 s simulated)"
        )
    print(
        f"speed-up 2/1: {report['speedup_2_over_1']:.2f}x; Dask adds {report['dask_overhead_per_run_s'] * 1e3:.1f} ms "
        f"per run over a plain loop; load {load}; {report['machine']}; wrote {out}"
    )


if __name__ == "__main__":
    main()
