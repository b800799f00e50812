"""Long simulations: ``python benchmarks/long_sim.py [--duration 120]``.

Two scenes, each run for ``--duration`` simulated seconds (default 120) in one MuJoCo run:

* **Table II, repeated contact and release**: the shipped spec with its wall. Every
  :data:`CYCLE` seconds the reach target goes into the wall (0.8, 0, 0.3) m with the force
  task's window at its spec value (5-10 N), for :data:`CONTACT` s; then out in front of it,
  :data:`RELEASE_TARGET`, with the force window opened to [-1000, 10] N (nothing forces
  contact) until the cycle ends. The schedule sets the runtime parameters ``reach.min/max``
  and ``contact_force.min`` between steps, through a wrapper around the compiled controller
  (:class:`ScheduledController`: ``simulate`` calls ``step(q, q_v)`` once per period).
* **Table III, cup holding with random pushes**: the shipped spec, its own push replaced by
  :func:`random_pushes` (seeded): forces of 8-25 N on link7 in random horizontal (and some
  vertical) directions, 0.3-2 s long, 0.5-3 s apart.

Checks, written to ``benchmarks/results/long_sim.json`` with the measured values:

* no NaN or inf anywhere in the log (q, qdot, q_v, qdot_v, torques, wrenches) and the run
  completed (no SimulationError);
* no hard-limit violation: q_v inside the position limits (1e-9 rad); |qdot_v| at most the
  velocity limit (1e-9); the static torque K (q_v[k+1] - q[k]) within the torque limit by
  at most one control step at the velocity limit (K v T: the window is taken at the measured
  q, which moves during the period) -- this is "no drift of q_v away from q beyond the
  torque limit";
* every step's status is 0 (the count of others is reported; DAQP's widened retries too);
* Table II: in the last second of every contact phase the measured contact force fx is
  within the force task's window (5-10 N, 1 N of margin), and in the last second of every
  release phase it is below 0.5 N (the tool is off the wall);
* memory flat, sampled every half simulated second after the first 10 % of the run
  (imports, log allocation, warm-up): the Python heap (tracemalloc: every object and numpy
  array allocated) grows by at most :data:`PYTHON_HEAP_GROWTH_LIMIT_KB`, and the resident
  set size steadily (in both halves of the settled run, see :func:`memory_figures`) by at
  most :data:`RSS_BYTES_PER_STEP_LIMIT` bytes per step. The simulation log and the loop's
  rows are allocated and filled up front (every page mapped before the run; ``np.zeros``
  would map them as rows are written), so nothing should grow. The compiled step itself
  allocates nothing (tests/codegen/test_no_allocation.py).

``tests/sim/test_long_run.py`` runs the same checks for 20 s in CI.

``--memory`` instead measures what a long run costs in memory when its log streams to disk
(``simulate(..., out_dir=...)``, as ``taskdsl sim`` runs it): the Table II spec simulated for
:data:`SHORT_RUN` s and for :data:`LONG_RUN` s (one hour), each in a fresh process, reporting
the peak resident set size after the run and after the summary table (which reads the
memory-mapped log a block of rows at a time, dropping the pages it has read), the resident
set sampled during the run, and the log's size on disk. The result goes under ``memory_one_hour`` in the
result file; the logs are deleted.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import resource  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import threading  # noqa: E402
import time  # noqa: E402
import tracemalloc  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from taskdsl import pipeline  # noqa: E402
from taskdsl.sim.log import WINDOW_STEPS  # noqa: E402
from taskdsl.sim.run import simulate  # noqa: E402
from taskdsl.spec.types import DisturbanceSpec  # noqa: E402

SPECS = ROOT / "specs"
BUILD = ROOT / "benchmarks" / "build" / "long_sim"
RESULT = ROOT / "benchmarks" / "results" / "long_sim.json"

CYCLE = 12.0  # s: one contact + release cycle of the Table II scene
CONTACT = 8.0  # s of each cycle with the target inside the wall
CONTACT_TARGET = (0.8, 0.0, 0.3)  # m, the spec's reach target (inside the wall)
RELEASE_TARGET = (0.52, 0.1, 0.45)  # m, 0.13 m in front of the wall face (x = 0.65 m)
RELEASE_FORCE_MIN = -1000.0  # N: the force window while released (no contact required)
# Resident memory growth allowed per step once settled: the log streams to disk a window at a
# time, so this is margin for the allocator; anything kept per step would exceed it.
RSS_BYTES_PER_STEP_LIMIT = 128
PYTHON_HEAP_GROWTH_LIMIT_KB = 256  # tracemalloc: objects and arrays allocated once the run has settled
SAMPLE_EVERY = 0.5  # s of simulated time between RSS samples (a 20 s run's settled halves then span a window each)
SHORT_RUN = 10.0  # s: the reference run of --memory
LONG_RUN = 3600.0  # s: the long run of --memory


def rss_kb() -> int:
    """Current resident set size of this process, kB (from /proc/self/statm)."""
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    return pages * (os.sysconf("SC_PAGE_SIZE") // 1024)


class ScheduledController:
    """A compiled controller whose runtime parameters follow a schedule of the step time.

    ``schedule(t, controller)`` runs before every step (t = k T); it may call
    ``controller.set_parameter``. The wrapper also samples the RSS every
    :data:`SAMPLE_EVERY` simulated seconds. Everything else is the wrapped controller's.
    """

    def __init__(self, controller, schedule=None):
        self._controller = controller
        self._schedule = schedule
        self._k = 0
        self._sample_steps = max(1, int(round(SAMPLE_EVERY * controller.rate)))
        self.rss: list[tuple[float, int]] = []  # (t, resident set size in kB)
        self.heap: list[tuple[float, int]] = []  # (t, Python heap traced by tracemalloc in kB)

    def __getattr__(self, name):
        return getattr(self._controller, name)

    def reset(self, q0) -> None:
        self._k = 0
        self._controller.reset(q0)

    def step(self, q, q_v):
        t = self._k / self._controller.rate
        if self._schedule is not None:
            self._schedule(t, self._controller)
        if self._k % self._sample_steps == 0:
            self.rss.append((t, rss_kb()))
            self.heap.append((t, tracemalloc.get_traced_memory()[0] // 1024 if tracemalloc.is_tracing() else 0))
        self._k += 1
        return self._controller.step(q, q_v)


def contact_schedule(force_min: float):
    """Table II: target into the wall for CONTACT s, out in front of it for the rest of each CYCLE."""
    state = {"phase": None}

    def schedule(t: float, controller) -> None:
        phase = "contact" if (t % CYCLE) < CONTACT else "release"
        if phase == state["phase"]:
            return
        state["phase"] = phase
        target = CONTACT_TARGET if phase == "contact" else RELEASE_TARGET
        controller.set_parameter("reach.min", target)
        controller.set_parameter("reach.max", target)
        controller.set_parameter("contact_force.min", force_min if phase == "contact" else RELEASE_FORCE_MIN)

    return schedule


def random_pushes(duration: float, seed: int) -> tuple[DisturbanceSpec, ...]:
    """Pushes on link7: 8-25 N, mostly horizontal, 0.3-2 s long, 0.5-3 s apart, from t = 1 s."""
    rng = np.random.default_rng(seed)
    pushes, t = [], 1.0
    while True:
        length = float(rng.uniform(0.3, 2.0))
        if t + length > duration - 0.5:
            break
        angle = rng.uniform(0, 2 * np.pi)
        magnitude = rng.uniform(8.0, 25.0)
        vertical = rng.uniform(-0.3, 0.3)
        force = magnitude * np.array([np.cos(angle), np.sin(angle), vertical]) / np.sqrt(1 + vertical**2)
        pushes.append(
            DisturbanceSpec(
                body="link7",
                force=tuple(float(v) for v in force),
                torque=(0.0, 0.0, 0.0),
                start=round(t, 3),
                end=round(t + length, 3),
            )
        )
        t += length + float(rng.uniform(0.5, 3.0))
    return tuple(pushes)


def check_log(log, stiffness: np.ndarray, limits: dict, period: float) -> dict:
    """The measured figures of one run and whether each check passed."""
    arrays = log.arrays
    keys = ("q", "qdot", "q_v", "qdot_v", "tau", "tau_impedance", "wrench_measured", "tool_position")
    nonfinite = {key: int(np.count_nonzero(~np.isfinite(arrays[key]))) for key in keys if key in arrays}
    q_v, qdot_v = arrays["q_v"], arrays["qdot_v"]
    lower, upper = np.asarray(limits["position_lower"]), np.asarray(limits["position_upper"])
    velocity, torque = np.asarray(limits["velocity"]), np.asarray(limits["torque"])
    position_excess = float(max(np.max(lower - q_v), np.max(q_v - upper), 0.0))
    velocity_excess = float(max(np.max(np.abs(qdot_v) - velocity), 0.0))
    static = np.abs(arrays["tau_impedance"])
    torque_excess = float(max(np.max(static - torque), 0.0))
    torque_allowance = float(np.max(stiffness * velocity * period))
    status = np.asarray(arrays["status"])
    level_status = np.asarray(arrays.get("level_status", np.zeros((len(status), 0))))
    figures = {
        "rows": len(log),
        "completed": bool(log.meta.get("completed")),
        "error": log.meta.get("error"),
        "nonfinite_values": nonfinite,
        "position_limit_excess_rad": position_excess,
        "velocity_limit_excess_rad_s": velocity_excess,
        "max_static_torque_over_limit": float(np.max(static / torque)),
        "static_torque_excess_nm": torque_excess,
        "static_torque_allowance_nm": torque_allowance,
        "max_abs_q_v_minus_q_rad": float(np.max(np.abs(q_v - arrays["q"]))),
        "steps_status_nonzero": int(np.count_nonzero(status)),
        "status_values": sorted(int(v) for v in np.unique(status)),
        "steps_with_retried_level": int(np.count_nonzero((level_status > 10).any(axis=1))) if level_status.size else 0,
    }
    figures["checks"] = {
        "completed": figures["completed"],
        "no_nan": not any(nonfinite.values()),
        "position_limits": position_excess <= 1e-9,
        "velocity_limits": velocity_excess <= 1e-9,
        "torque_window": torque_excess <= torque_allowance,
        "status_ok": figures["steps_status_nonzero"] == 0,
    }
    return figures


def memory_figures(rss: list[tuple[float, int]], heap: list[tuple[float, int]], duration: float, rate: float) -> dict:
    """Growth of the resident set and of the Python heap after the first 10 % of the run, or
    after the log's second window is written if that comes later (the windows' buffers are
    allocated and the allocator settles over the first two, then they are reused: a 20 s run
    would otherwise count that as growth, as one fresh-venv CI run did).

    The resident set's steady growth per step is the smaller of its two halves' (each at least
    a window long, else the whole settled part): a leak grows in both, but glibc's main heap
    can also grow once, at any window's write, by the CSV block's temporary (133 columns x 2048
    rows, 2.1 MB) when the free space it had is split by then, and keeps it: 2 of 48 20 s runs
    (+2.2 MB at the third write, 436-508 B/step over the settled part, flat before and after).
    """
    settle = max(0.1 * duration, (2 * WINDOW_STEPS + 1) / rate + 1.0)

    def settled(samples):
        return [(t, kb) for t, kb in samples if t >= settle]

    def growth(samples):  # (kB, s) from the first sample to the last
        return (samples[-1][1] - samples[0][1], samples[-1][0] - samples[0][0]) if len(samples) >= 2 else (0, 0.0)

    settled_rss = settled(rss)
    rss_kb_grown, _ = growth(settled_rss)
    heap_kb_grown, _ = growth(settled(heap))
    middle = len(settled_rss) // 2
    halves = [growth(settled_rss[: middle + 1]), growth(settled_rss[middle:])]
    if min(span for _, span in halves) < WINDOW_STEPS / rate:  # a half could miss a window's write
        halves = [growth(settled_rss)]
    per_step_by_half = [1024 * kb / max(span * rate, 1.0) for kb, span in halves]
    per_step = min(per_step_by_half)
    return {
        "rss_samples_kb": [[round(t, 3), kb] for t, kb in rss],
        "python_heap_samples_kb": [[round(t, 3), kb] for t, kb in heap],
        "rss_growth_after_10_percent_mb": round(rss_kb_grown / 1024, 3),
        "rss_growth_bytes_per_step_by_half": [round(b, 1) for b in per_step_by_half],
        "rss_growth_bytes_per_step": round(per_step, 1),
        "python_heap_growth_after_10_percent_kb": heap_kb_grown,
        "rss_flat": per_step <= RSS_BYTES_PER_STEP_LIMIT,
        "python_heap_flat": heap_kb_grown <= PYTHON_HEAP_GROWTH_LIMIT_KB,
    }


def _run(spec, schedule, duration: float, build: Path, out_dir: Path | None) -> dict:
    controller = pipeline.compile(spec, build)
    robot, _ = pipeline.bind(spec)
    wrapped = ScheduledController(controller, schedule)
    tracemalloc.start()
    start = time.perf_counter()
    try:
        result = simulate(spec, wrapped, robot, duration=duration, out_dir=out_dir, progress=False)
    finally:
        wall = time.perf_counter() - start
        tracemalloc.stop()
    meta = result.log.meta
    figures = check_log(result.log, np.asarray(meta["stiffness"]), meta["limits"], 1.0 / controller.rate)
    figures.update(memory_figures(wrapped.rss, wrapped.heap, duration, controller.rate))
    figures["checks"]["rss_flat"] = figures.pop("rss_flat")
    figures["checks"]["python_heap_flat"] = figures.pop("python_heap_flat")
    figures.update(
        {
            "duration_s": duration,
            "wall_time_s": round(wall, 2),
            "realtime_factor": round(duration / wall, 2),
            "note": "wall time under tracemalloc, about 3x slower than an untraced run",
        }
    )
    return figures, result.log


def contact_figures(log, force_min: float, force_max: float) -> dict:
    """Per cycle: the contact force at the end of the contact phase and at the end of the release."""
    t, fx = log.t, log["wrench_measured"][:, 0]
    cycles = []
    for start in np.arange(0.0, t[-1], CYCLE):
        contact_end = (t >= start + CONTACT - 1.0) & (t < start + CONTACT)  # the last second of contact
        release_end = (t >= start + CYCLE - 1.0) & (t < start + CYCLE)
        if not contact_end.any():
            break
        cycle = {
            "start_s": float(start),
            "fx_end_of_contact_N": [round(float(np.min(fx[contact_end])), 3), round(float(np.max(fx[contact_end])), 3)],
        }
        if release_end.any() and t[-1] >= start + CYCLE - 0.01:
            cycle["max_abs_fx_end_of_release_N"] = round(float(np.max(np.abs(fx[release_end]))), 3)
        cycles.append(cycle)
    pressed = all(
        force_min - 1.0 <= c["fx_end_of_contact_N"][0] and c["fx_end_of_contact_N"][1] <= force_max + 1.0
        for c in cycles
    )
    released = all(c.get("max_abs_fx_end_of_release_N", 0.0) < 0.5 for c in cycles)
    return {"cycles": cycles, "pressed_in_every_contact_phase": pressed, "released_in_every_release_phase": released}


def table2_contact_cycles(duration: float, build: Path = BUILD, out_dir: Path | None = None) -> dict:
    spec = pipeline.load(SPECS / "table2_point_to_point.yaml")
    force = spec.tasks[0]
    figures, log = _run(
        spec, contact_schedule(force.min[0]), duration, build / "table2", out_dir or build / "table2_log"
    )
    contact = contact_figures(log, force.min[0], force.max[0])
    figures["checks"]["pressed_in_every_contact_phase"] = contact.pop("pressed_in_every_contact_phase")
    figures["checks"]["released_in_every_release_phase"] = contact.pop("released_in_every_release_phase")
    figures["contact_cycles"] = contact["cycles"]
    return figures


def cup_holding_pushes(duration: float, seed: int = 7, build: Path = BUILD, out_dir: Path | None = None) -> dict:
    spec = pipeline.load(SPECS / "table3_cup_holding.yaml")
    pushes = random_pushes(duration, seed)
    spec = dataclasses.replace(spec, scene=dataclasses.replace(spec.scene, disturbances=pushes, duration=duration))
    figures, _ = _run(spec, None, duration, build / "table3", out_dir or build / "table3_log")
    figures["pushes"] = len(pushes)
    figures["push_seed"] = seed
    return figures


def peak_rss_kb() -> int:
    """The largest resident set size of this process so far, kB."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def _memory_child(duration: float, out_dir: Path) -> dict:
    """One streamed run in this (fresh) process: its peak RSS after the run and after the summary."""
    from taskdsl.sim.summary import format_summary

    spec = pipeline.load(SPECS / "table2_point_to_point.yaml")
    controller = pipeline.compile(spec, BUILD / "memory")
    robot, _ = pipeline.bind(spec)
    samples: list[tuple[float, int]] = []
    done = threading.Event()

    def sample() -> None:  # the C loop releases the GIL: a thread can watch the process
        start = time.perf_counter()
        while not done.wait(1.0):
            samples.append((round(time.perf_counter() - start, 1), rss_kb()))

    before = rss_kb()
    watcher = threading.Thread(target=sample, daemon=True)
    watcher.start()
    start = time.perf_counter()
    result = simulate(spec, controller, robot, duration=duration, out_dir=out_dir, progress=False)
    wall = time.perf_counter() - start
    done.set()
    watcher.join()
    after_run = peak_rss_kb()
    summary_start = time.perf_counter()
    format_summary(result.log)
    return {
        "duration_s": duration,
        "rows": len(result.log),
        "completed": result.completed,
        "wall_time_s": round(wall, 1),
        "summary_time_s": round(time.perf_counter() - summary_start, 1),
        "rss_before_run_kb": before,
        "peak_rss_after_run_kb": after_run,
        "peak_rss_after_summary_kb": peak_rss_kb(),
        "rss_samples_during_run_kb": samples[:: max(1, len(samples) // 20)],
        "log_npz_bytes": (out_dir / "log.npz").stat().st_size,
        "log_csv_bytes": (out_dir / "log.csv").stat().st_size,
    }


def memory_one_hour() -> dict:
    """Peak memory of a :data:`LONG_RUN` s run against a :data:`SHORT_RUN` s one, logs streamed."""
    runs = {}
    for name, duration in (("short", SHORT_RUN), ("long", LONG_RUN)):
        out = Path(tempfile.mkdtemp(prefix="long_sim_memory.", dir=BUILD.parent if BUILD.parent.exists() else None))
        try:
            child = subprocess.run(
                [sys.executable, __file__, "--memory-child", str(duration), str(out)],
                capture_output=True,
                text=True,
                check=True,
            )
            runs[name] = json.loads(child.stdout.splitlines()[-1])
        finally:
            shutil.rmtree(out, ignore_errors=True)
    short, long_ = runs["short"], runs["long"]
    return {
        "short": short,
        "long": long_,
        "peak_rss_ratio_after_run": round(long_["peak_rss_after_run_kb"] / short["peak_rss_after_run_kb"], 3),
        "peak_rss_growth_after_run_mb": round(
            (long_["peak_rss_after_run_kb"] - short["peak_rss_after_run_kb"]) / 1024, 1
        ),
        "peak_rss_growth_after_summary_mb": round(
            (long_["peak_rss_after_summary_kb"] - short["peak_rss_after_summary_kb"]) / 1024, 1
        ),
        "note": "peak RSS (ru_maxrss) of a fresh process per run; the summary reads the log memory-mapped "
        "and drops the pages it has read between blocks of rows",
    }


def main(argv: list[str] | None = None) -> int:
    if argv is None and sys.argv[1:2] == ["--memory-child"]:
        duration, out = float(sys.argv[2]), Path(sys.argv[3])
        print(json.dumps(_memory_child(duration, out)))
        return 0
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=120.0, help="simulated seconds per scene (default 120)")
    parser.add_argument("--seed", type=int, default=7, help="seed of the random pushes (default 7)")
    parser.add_argument("--out", type=Path, default=RESULT, help=f"result file (default {RESULT.relative_to(ROOT)})")
    parser.add_argument(
        "--memory",
        action="store_true",
        help=f"only the memory of a {LONG_RUN:g} s run against a {SHORT_RUN:g} s one (kept in the result file)",
    )
    args = parser.parse_args(argv)
    if args.memory:
        results = (
            json.loads(args.out.read_text())
            if args.out.exists()
            else {"generated": "DO NOT EDIT: written by benchmarks/long_sim.py"}
        )
        figures = memory_one_hour()
        figures["date_utc"] = time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime())
        results["memory_one_hour"] = figures
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(results, indent=2) + "\n")
        for name in ("short", "long"):
            r = figures[name]
            print(
                f"{r['duration_s']:g} s run: {r['wall_time_s']:g} s wall, peak RSS "
                f"{r['peak_rss_after_run_kb'] / 1024:.0f} MB "
                f"after the run, {r['peak_rss_after_summary_kb'] / 1024:.0f} MB after the summary; "
                f"log.npz {r['log_npz_bytes'] / 1e9:.3g} GB, log.csv {r['log_csv_bytes'] / 1e9:.3g} GB"
            )
        print(f"wrote {args.out}")
        return 0
    results = {
        "generated": "DO NOT EDIT: written by benchmarks/long_sim.py",
        "date_utc": time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime()),
        "machine": {
            "processor": platform.processor() or platform.machine(),
            "cpus": os.cpu_count(),
            "load_average": [round(v, 2) for v in os.getloadavg()],
        },
        "table2_contact_release": table2_contact_cycles(args.duration),
        "table3_random_pushes": cup_holding_pushes(args.duration, args.seed),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2) + "\n")
    scenes = ("table2_contact_release", "table3_random_pushes")
    failed = [f"{scene}: {name}" for scene in scenes for name, ok in results[scene]["checks"].items() if not ok]
    for scene in ("table2_contact_release", "table3_random_pushes"):
        r = results[scene]
        print(
            f"{scene}: {r['duration_s']:g} s in {r['wall_time_s']:g} s wall ({r['realtime_factor']:g}x), "
            f"status != 0 on {r['steps_status_nonzero']} steps, max K|q_v - q| / tau_max = "
            f"{r['max_static_torque_over_limit']:.4f}, RSS growth {r['rss_growth_bytes_per_step']:.0f} B/step, "
            f"Python heap growth {r['python_heap_growth_after_10_percent_kb']} kB"
        )
    print("all checks passed" if not failed else "FAILED: " + ", ".join(failed))
    print(f"wrote {args.out}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
