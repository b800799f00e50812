"""Extreme finite inputs through a compiled controller's step, and what came back.

Shared by tests/runtime/test_nan_fuzz.py (a few thousand steps per strategy) and, run as a
script, the one-off measurement of the README's "never NaN" promise (40 000 steps each):

    python -m tests.runtime.nan_fuzz [STEPS]

Each step starts from a plausible state (q near the spec's initial configuration, q_v within
0.05 rad of it, qdot_prev within 0.3 rad/s, the parameters the spec gives with the initial
targets taken at q) and puts extreme but finite values into one or more entries of q, q_v,
qdot_prev or p (a gain entry more often than the others): +-1e300, +-1e308, +-DBL_MAX,
+-1e150, +-1e20, tiny ones (1e-300, the smallest subnormal) and mixtures. Counted per run:
steps whose qdot_v is not finite (with status 0 apart), steps with any non-finite output,
steps that said "ok" (status 0) although qdot_v left the joint safety bounds or the
acceleration window |qdot_v - qdot_prev| <= a_max T, steps whose qdot_v left the returned
joint bounds at all, and failed steps whose qdot_v is not the documented fallback.

Measured with seed 0, 40 000 steps per strategy (2026-12-16): before the shared post-check
(_step_guard.c.j2) hqp returned NaN with status 0 on 70 steps, ghc on 5 (cascade and
reverse_priority 0), and status 0 came with qdot_v outside the acceleration window on 9475
(cascade), 9473 (hqp), 15167 (ghc) and 22266 (reverse_priority) steps; after it, every count
is 0 (those steps say -7, or -4/-5 where the fuzz made a limit or gain negative).
"""

from __future__ import annotations

import dataclasses
import json
import sys
from collections import Counter
from pathlib import Path

import numpy as np

from taskdsl import pipeline

ROOT = Path(__file__).resolve().parents[2]
SPECS = ROOT / "specs"
DBL_MAX = float(np.finfo(float).max)
EXTREMES = np.array(
    [1e300, -1e300, 1e308, -1e308, DBL_MAX, -DBL_MAX, 1e150, -1e150, 1e20, -1e20, 1e-300, -1e-300, 5e-324, 0.0]
)
# Violations smaller than this (relative) are round-off of the solvers, not broken limits.
LIMIT_TOLERANCE = 1e-6
# Statuses whose qdot_v is the solved command (ok, acceleration limit broken, clipped); every
# other status promises the fallback, zero clipped to the joint safety bounds, except a failed
# level k > 1 of the cascade, which returns the answer of the levels above (checked to lie
# inside the joint bounds like every command).
KEEPS_COMMAND = (0, -7, -8)
COUNTS = (
    "nan_qdot",
    "nan_qdot_status_0",
    "nonfinite_output",
    "ok_outside_joint_bounds",
    "ok_outside_acceleration_window",
    "outside_joint_bounds",
    "not_the_fallback",
)


def fuzz_specs() -> dict:
    """One spec per strategy: name -> Spec."""
    table3 = pipeline.load(SPECS / "table3_cup_holding.yaml")
    return {
        "cascade": table3,
        "hqp": dataclasses.replace(
            table3, name="table3_hqp", controller=dataclasses.replace(table3.controller, strategy="hqp")
        ),
        "ghc": pipeline.load(SPECS / "ghc_priority_switch.yaml"),
        "reverse_priority": pipeline.load(SPECS / "rp_planar6r_sim1.yaml"),
    }


def start_of(spec) -> np.ndarray:
    """The spec's initial configuration (its scene's), the state the fuzz varies around."""
    return np.asarray(spec.scene.initial, dtype=float)


def _gain_entries(controller) -> np.ndarray:
    entries = [
        np.arange(p["offset"], p["offset"] + p["shape"][0] * p["shape"][1])
        for p in controller.manifest["parameters"]
        if p["name"].endswith(".gain")
    ]
    return np.concatenate(entries) if entries else np.arange(controller.params.size)


def _extreme(rng, size=None):
    return rng.choice(EXTREMES, size=size) * rng.uniform(0.5, 1.0, size=size)


def extreme_inputs(controller, q0: np.ndarray, seed: int):
    """Endless inputs as described above: dicts of q, q_v, qdot_prev and p (same seed, same list)."""
    rng = np.random.default_rng(seed)
    gains = _gain_entries(controller)
    while True:
        q = q0 + rng.uniform(-0.5, 0.5, controller.n)
        inputs = {
            "q": q,
            "q_v": q + rng.uniform(-0.05, 0.05, controller.n),
            "qdot_prev": rng.uniform(-0.3, 0.3, controller.n),
            "p": controller.initial_parameters(q, controller.default_parameters()),
        }
        mode = rng.uniform()
        if mode < 0.2:  # a whole state vector of extremes
            which = ("q", "q_v", "qdot_prev")[rng.integers(3)]
            inputs[which] = _extreme(rng, controller.n)
        else:  # one to four entries anywhere (gains favoured)
            for _ in range(1 if mode < 0.7 else int(rng.integers(2, 5))):
                which = ("q", "q_v", "qdot_prev", "p", "gain")[rng.integers(5)]
                if which == "gain":
                    inputs["p"][rng.choice(gains)] = _extreme(rng)
                else:
                    array = inputs[which]
                    array[rng.integers(array.size)] = _extreme(rng)
        yield inputs


def fuzz(controller, q0: np.ndarray, steps: int, seed: int = 0) -> dict:
    """``steps`` extreme steps through ``controller``; the counts described above."""
    names = controller.parameter_names
    acceleration = controller.manifest["parameters"][names.index("limits.acceleration")]
    a_slice = slice(acceleration["offset"], acceleration["offset"] + controller.n)
    counts = Counter()
    statuses = Counter()
    for _, inputs in zip(range(steps), extreme_inputs(controller, q0, seed), strict=False):
        controller.qdot_prev = inputs["qdot_prev"]
        result = controller.step(inputs["q"], inputs["q_v"], inputs["p"])
        statuses[result.status] += 1
        qdot, doubles = result.qdot_v, result.raw[0]
        if not np.all(np.isfinite(qdot)):
            counts["nan_qdot"] += 1
            counts["nan_qdot_status_0"] += result.status == 0
        counts["nonfinite_output"] += not np.all(np.isfinite(doubles))
        lower, upper = result.joint_velocity_lower, result.joint_velocity_upper
        counts["outside_joint_bounds"] += bool(np.any(qdot < lower) or np.any(qdot > upper))
        levels_above = result.status > 1 and controller.manifest["strategy"] == "cascade"
        if result.status not in KEEPS_COMMAND and not levels_above:
            counts["not_the_fallback"] += not np.array_equal(qdot, np.clip(0.0, lower, upper))
        if result.status == 0 and np.all(np.isfinite(qdot)):
            slack = LIMIT_TOLERANCE * np.maximum(1.0, np.maximum(np.abs(lower), np.abs(upper)))
            counts["ok_outside_joint_bounds"] += bool(np.any(qdot < lower - slack) or np.any(qdot > upper + slack))
            window = np.maximum(inputs["p"][a_slice], 0.0) * controller.period
            change = np.abs(qdot - inputs["qdot_prev"])
            counts["ok_outside_acceleration_window"] += bool(
                np.any(change > window + LIMIT_TOLERANCE * np.maximum(1.0, window))
            )
    return {
        "steps": steps,
        **{k: int(counts[k]) for k in COUNTS},
        "statuses": {str(k): v for k, v in sorted(statuses.items())},
    }


def main(argv: list[str]) -> int:
    import tempfile

    steps = int(argv[0]) if argv else 40000
    with tempfile.TemporaryDirectory(prefix="nan_fuzz_") as folder:
        specs = fuzz_specs()
        controllers = {strategy: pipeline.compile(spec, Path(folder) / strategy) for strategy, spec in specs.items()}
        for strategy, controller in controllers.items():
            sys.stdout.write(
                json.dumps({"strategy": strategy, **fuzz(controller, start_of(specs[strategy]), steps)}) + "\n"
            )
            sys.stdout.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
