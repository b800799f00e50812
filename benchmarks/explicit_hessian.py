"""DAQP's LDPs with the explicit identity Hessian or ``H = NULL``: ``python benchmarks/explicit_hessian.py``.

Every DAQP-based strategy (cascade, hqp, ghc) writes its QPs as least-distance problems
min 1/2 |z|^2, whose Hessian is the identity. ``codegen/templates/_daqp_ldp.c.j2`` hands DAQP
that identity explicitly (``qp.H = L->H``); with ``H = NULL`` DAQP treats the problem as an
LDP outright and skips its primal refinement. This benchmark settles the choice on the Table
II spec: per strategy, the generated sources are built twice with the library's own flags,
once as shipped and once with ``-DTASKDSL_LDP_NULL_HESSIAN`` (the only difference), and both
builds run the same states through the C step harness:

* ``trajectory``: the consecutive states of a simulated run (how a controller is called;
  the cascade warm-starts each level);
* ``random``: independent random states (every level cold; large slacks are common).

It records the step time (median and p99 over the timed passes, the fastest of ROUNDS
alternating runs of each build) and the accuracy of the
command against the interpreted reference of the strategy (qpOASES through CasADi:
:mod:`taskdsl.runtime.reference` for the cascade, ``reference_hqp``, ``reference_ghc``) on
a subset of the states, and the largest difference between the two builds. One run, one
machine (named in the result): compare the two columns, not figures across machines.
Results: ``benchmarks/results/explicit_hessian.json``.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
import shutil  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks.suite.common import machine, random_states, stats_us, trajectory_states, write_result  # noqa: E402
from benchmarks.suite.harness import run_timed, step_harness  # noqa: E402

STRATEGIES = ("cascade", "hqp", "ghc")
BUILDS = {"explicit_H": "-DTASKDSL_EXPLICIT_HESSIAN_BUILD", "H_NULL": "-DTASKDSL_LDP_NULL_HESSIAN"}
SPEC = ROOT / "specs" / "table2_point_to_point.yaml"
ROUNDS = 3  # timed runs of each build, alternating


def reference_of(strategy: str, hierarchy):
    """solve(q, q_v, qdot_prev, p, t) -> qdot_v and status of the strategy's interpreted reference."""
    from taskdsl.runtime.reference import ReferenceSolver
    from taskdsl.runtime.reference_ghc import GhcReference
    from taskdsl.runtime.reference_hqp import HqpReference

    if strategy == "cascade":
        cascade = ReferenceSolver(hierarchy, "qpoases")
        return lambda q, q_v, qdot_prev, p, t: cascade.solve(q, q_v, qdot_prev, p)
    if strategy == "hqp":
        hqp = HqpReference(hierarchy)
        return lambda q, q_v, qdot_prev, p, t: hqp.solve(q, q_v, qdot_prev, p)
    ghc = GhcReference(hierarchy)
    return lambda q, q_v, qdot_prev, p, t: ghc.solve(q, q_v, qdot_prev, p, t)


def accuracy(errors: np.ndarray) -> dict:
    """Statistics of per-state max |qdot_v - reference| (rad/s)."""
    return {
        "states": int(errors.size),
        "median": float(np.median(errors)),
        "p99": float(np.percentile(errors, 99)),
        "max": float(errors.max()),
        "above_1e-6": int(np.sum(errors > 1e-6)),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a short run (fewer states and passes)")
    parser.add_argument("--out", type=Path, default=None, help="result file (default benchmarks/results/...)")
    args = parser.parse_args()
    duration, random_count, passes, checked = (2.0, 300, 2, 40) if args.quick else (12.0, 3000, 5, 300)

    from taskdsl import pipeline
    from taskdsl.model import load_robot

    base = pipeline.load(SPEC)
    robot = load_robot(base.robot, base.base_dir)
    results: dict = {
        "machine": machine(),
        "spec": SPEC.name,
        "builds": BUILDS,
        "settings": {"trajectory_s": duration, "random_states": random_count, "passes": passes, "checked": checked},
        "strategies": {},
    }
    with tempfile.TemporaryDirectory(prefix="explicit_hessian_") as tmp:
        work = Path(tmp)
        for strategy in STRATEGIES:
            spec = dataclasses.replace(
                base,
                name=f"{base.name}_{strategy}",
                controller=dataclasses.replace(base.controller, strategy=strategy),
            )
            folder = work / strategy / "controller"
            controller = pipeline.compile(spec, folder)
            bound, kinematics = pipeline.bind(spec)
            hierarchy = pipeline.lower(spec, bound, kinematics)
            sets = {
                "trajectory": trajectory_states(controller, spec, robot, duration),
                "random": random_states(controller, random_count, seed=13),
            }
            clock = controller.manifest["parameters"]
            time_offset = next((p["offset"] for p in clock if p["name"] == "ghc.time"), None)
            record: dict = {}
            for label, states in sets.items():
                times = np.arange(states.count) / controller.manifest["rate"]
                if time_offset is not None:  # ghc: the schedule time given per state, as the reference gets it
                    states = dataclasses.replace(states, p=states.p.copy())
                    states.p[:, time_offset] = times
                data = work / strategy / f"{label}.bin"
                states.save(data)
                outputs, entry = {}, {}
                exes = {
                    build: step_harness(folder, work / strategy / f"harness_{build}", extra_flags=(define,))
                    for build, define in BUILDS.items()
                }
                # The builds take turns, ROUNDS times; each keeps its fastest round (the machine is shared).
                for _ in range(ROUNDS):
                    for build, exe in exes.items():
                        report, step_ns, qdot = run_timed(
                            exe, data, states.count, passes, work / strategy, states.count, controller.n
                        )
                        timing = stats_us(step_ns)
                        best = entry.get(build)
                        if best is None or timing["median_us"] < best["timing"]["median_us"]:
                            entry[build] = {"timing": timing, "failures": report["failures"]}
                        if build in outputs and not np.array_equal(outputs[build], qdot):
                            raise RuntimeError(f"{strategy} {build}: two runs of one build differ")
                        outputs[build] = qdot
                solve = reference_of(strategy, hierarchy)
                picks = np.linspace(0, states.count - 1, min(checked, states.count)).astype(int)
                errors = {build: [] for build in BUILDS}
                for k in picks:
                    expected = solve(states.q[k], states.q_v[k], states.qdot_prev[k], states.p[k], times[k])
                    if expected.status != 0:
                        continue
                    for build in BUILDS:
                        errors[build].append(float(np.max(np.abs(outputs[build][k] - expected.qdot_v))))
                for build in BUILDS:
                    entry[build]["error_vs_reference_rad_s"] = accuracy(np.array(errors[build]))
                entry["max_difference_between_builds_rad_s"] = float(
                    np.max(np.abs(outputs["explicit_H"] - outputs["H_NULL"]))
                )
                entry["median_time_ratio_null_over_explicit"] = (
                    entry["H_NULL"]["timing"]["median_us"] / entry["explicit_H"]["timing"]["median_us"]
                )
                record[label] = entry
                print(
                    f"{strategy:8s} {label:10s} med {entry['explicit_H']['timing']['median_us']:7.2f} us (explicit H) "
                    f"{entry['H_NULL']['timing']['median_us']:7.2f} us (H = NULL); max error vs reference "
                    f"{entry['explicit_H']['error_vs_reference_rad_s']['max']:.2e} / "
                    f"{entry['H_NULL']['error_vs_reference_rad_s']['max']:.2e} rad/s",
                    flush=True,
                )
            results["strategies"][strategy] = record
            shutil.rmtree(work / strategy, ignore_errors=True)
    if args.out is not None:
        args.out.write_text(json.dumps(results, indent=2) + "\n")
    else:
        print(write_result("explicit_hessian", results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
