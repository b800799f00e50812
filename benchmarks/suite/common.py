"""Shared pieces of the benchmark suite: settings, states, timing statistics, result files.

Every comparison runs in its own process (see ``benchmarks/run.py``) and reads the same
state file, so both sides of a comparison see identical numbers.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

BENCH_DIR = Path(__file__).resolve().parent.parent
REPO = BENCH_DIR.parent
RESULTS = BENCH_DIR / "results"
BUILD = BENCH_DIR / "build"  # ignored (the repository ignores every build/ folder)
TABLE2_SPEC = REPO / "specs" / "table2_point_to_point.yaml"
TABLE2_BUILD = BUILD / "table2"
TABLE2_STATES = BUILD / "table2_states.bin"
TABLE2_TRAJECTORY = BUILD / "table2_trajectory.bin"
BASELINE = "issue16_baseline"  # results/issue16_baseline.json: the summary before the solver work of issue 16


@dataclass(frozen=True)
class Settings:
    """How much work each comparison does.

    Attributes:
        quick: the reduced run (``--quick``).
        states: random states of the Table II spec (each used once per pass).
        warmup: untimed calls before timing.
        c_passes: timed passes of the C harness over all states.
        python_calls: timed ``Controller.step`` calls (cycling through the states).
        reference_states: states solved by the interpreted qpOASES cascade.
        pink_calls: timed pink ``solve_ik`` calls.
        scaling_joints: joint counts of the synthetic chains.
        scaling_levels: priority level counts of the synthetic specs.
        scaling_states: states per synthetic controller.
        compile_repeats: timed compiles of the Table II spec (bridge cached).
        alloc_steps: steps of the malloc-counting harness.
        bridge: also time a fresh bridge build in an empty cache (about 2 minutes).
        profile: run callgrind on the Table II step.
    """

    quick: bool
    states: int
    warmup: int
    c_passes: int
    python_calls: int
    reference_states: int
    pink_calls: int
    scaling_joints: tuple[int, ...]
    scaling_levels: tuple[int, ...]
    scaling_states: int
    compile_repeats: int
    alloc_steps: int
    bridge: bool
    profile: bool

    @staticmethod
    def make(quick: bool, bridge: bool | None = None, profile: bool | None = None) -> Settings:
        """The settings of a full or a quick run (``bridge``/``profile`` override the default)."""
        if quick:
            return Settings(
                True,
                1000,
                500,
                3,
                3000,
                200,
                1000,
                (7, 14, 28),
                (1, 2, 4, 8),
                500,
                2,
                10_000,
                bool(bridge),
                bool(profile),
            )
        return Settings(
            False,
            5000,
            2000,
            4,
            10_000,
            1500,
            3000,
            (7, 14, 28),
            tuple(range(1, 9)),
            2000,
            5,
            10_000,
            True if bridge is None else bridge,
            True if profile is None else profile,
        )

    def to_json(self) -> str:
        return json.dumps(asdict(self))

    @staticmethod
    def from_json(text: str) -> Settings:
        data = json.loads(text)
        for key in ("scaling_joints", "scaling_levels"):
            data[key] = tuple(data[key])
        return Settings(**data)


# -- states ---------------------------------------------------------------------------
@dataclass(frozen=True)
class States:
    """Controller inputs of many steps: q, q_v, qdot_prev (count x n) and p (count x np)."""

    q: np.ndarray
    q_v: np.ndarray
    qdot_prev: np.ndarray
    p: np.ndarray

    @property
    def count(self) -> int:
        return self.q.shape[0]

    def save(self, path: Path) -> None:
        """Writes the binary layout the C harness reads (int64 n, np, count; float64 arrays)."""
        path.parent.mkdir(parents=True, exist_ok=True)
        count, n = self.q.shape
        with open(path, "wb") as f:
            np.array([n, self.p.shape[1], count], dtype=np.int64).tofile(f)
            for array in (self.q, self.q_v, self.qdot_prev, self.p):
                np.ascontiguousarray(array, dtype=np.float64).tofile(f)

    @staticmethod
    def load(path: Path) -> States:
        with open(path, "rb") as f:
            n, n_p, count = (int(v) for v in np.fromfile(f, dtype=np.int64, count=3))
            q, q_v, qdot_prev = (np.fromfile(f, dtype=np.float64, count=count * n).reshape(count, n) for _ in range(3))
            p = np.fromfile(f, dtype=np.float64, count=count * n_p).reshape(count, n_p)
        return States(q, q_v, qdot_prev, p)


def random_states(controller, count: int, seed: int) -> States:
    """Random but realistic controller inputs for a compiled controller.

    q is uniform within 90% of the position limits, q_v = q + d with |K d| below 80% of the
    torque limit (the impedance's static torque stays admissible), qdot_prev is uniform within
    half the velocity limit, and the parameters are the spec's with every ``target: initial``
    resolved at a pose near q_v (so orientation targets are reachable ones).

    Args:
        controller: a :class:`taskdsl.runtime.Controller`.
        count: number of states.
        seed: seed of the generator (the suite uses fixed seeds).

    Returns:
        The states.
    """
    rng = np.random.default_rng(seed)
    n = controller.n
    lower = controller.parameter("limits.position_lower").ravel()
    upper = controller.parameter("limits.position_upper").ravel()
    stiffness = controller.parameter("controller.stiffness").ravel()
    torque = controller.parameter("limits.torque").ravel()
    velocity = controller.parameter("limits.velocity").ravel()
    mid, half = 0.5 * (lower + upper), 0.5 * (upper - lower)
    q = mid + 0.9 * half * rng.uniform(-1.0, 1.0, (count, n))
    q_v = q + 0.8 * (torque / stiffness) * rng.uniform(-1.0, 1.0, (count, n))
    qdot_prev = 0.5 * velocity * rng.uniform(-1.0, 1.0, (count, n))
    base = controller.default_parameters()
    p = np.empty((count, base.size))
    for k in range(count):
        p[k] = controller.initial_parameters(q_v[k] + rng.normal(0.0, 0.05, n), base)
    return States(q, q_v, qdot_prev, p)


def trajectory_states(controller, spec, robot, duration: float) -> States:
    """The controller inputs of consecutive steps of a simulation of ``spec``.

    This is how a controller is called in use: each state follows the previous one, so the
    QP of each level starts from the working set of the step before.
    """
    from taskdsl.sim.run import simulate

    log = simulate(spec, controller, robot, duration=duration, progress=False).log
    # The parameters stay what reset() made them (no schedule in the spec).
    p = np.tile(controller.params, (len(log), 1))
    return States(log["q"], log["q_v"], log.qdot_prev, p)


# -- statistics and results ------------------------------------------------------------
def stats_us(times_ns) -> dict:
    """Median, p99 and friends of per-call times, in microseconds."""
    t = np.asarray(times_ns, dtype=float) / 1e3
    return {
        "calls": int(t.size),
        "median_us": float(np.median(t)),
        "p99_us": float(np.percentile(t, 99)),
        "p90_us": float(np.percentile(t, 90)),
        "mean_us": float(t.mean()),
        "min_us": float(t.min()),
        "max_us": float(t.max()),
    }


def write_result(name: str, data: dict | list) -> Path:
    """Writes ``results/<name>.json`` (atomically, through a .tmp file)."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / f"{name}.json"
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=False) + "\n")
    os.replace(tmp, path)
    return path


def read_result(name: str) -> dict | None:
    path = RESULTS / f"{name}.json"
    return json.loads(path.read_text()) if path.exists() else None


def machine() -> dict:
    """The machine the figures come from (``lscpu`` model name, cores, date)."""
    model, cores = platform.processor() or "unknown", os.cpu_count()
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=False).stdout
    except OSError:
        out = ""
    for line in out.splitlines():
        key, _, value = line.partition(":")
        if key.strip() == "Model name":
            model = value.strip()
    load = os.getloadavg()
    return {
        "cpu": model,
        "cores": cores,
        "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
        "load_average": [round(v, 2) for v in load],
        "python": platform.python_version(),
    }


def single_thread_env() -> dict:
    """The environment of a worker process: one thread for every math library."""
    env = dict(os.environ)
    for key in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
        env[key] = "1"
    return env
