"""Cascade levels on badly scaled specs: ``python benchmarks/badly_scaled.py``.

Random specs on the built-in LWR whose rows are large (wrench tasks on inner links and
joint torque tasks with stiffness up to 500: rows of norm up to ~1e4) beside ordinary
position, orientation, joint and expression tasks, solved at rho in {0, 1e-6, 1e-4} (0 runs
as the floor 1e-6) on random states. Per state it records the controller's status and level
flags, and compares every level's achieved violation with an independent lexicographic
solve (qpOASES through casadi, the property tests' reference) at the property tests'
tolerance. It reports the rates of failed levels (status > 0; also by the state's largest row
norm), of levels solved only on a retry (+10) or flagged suboptimal (+20), and of levels
found above the lexicographic optimum ("unflagged": those that said solved without a flag). Results go to
``benchmarks/results/badly_scaled.json``; the machine is named there.

Run it on two commits to compare them (``--out`` to keep both files); the spec generator and
the states depend on ``--seed`` only.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
RESULT = ROOT / "benchmarks" / "results" / "badly_scaled.json"
RHOS = (0.0, 1e-6, 1e-4)
#: States are also counted by the largest row norm of their task Jacobians.
NORM_CLASSES = (("<=1e3", 1e3), ("<=1e4", 1e4), (">1e4", float("inf")))
FRAMES = ("tool", "link7", "link5", "link4")
JOINTS = tuple(f"joint{i}" for i in range(1, 8))


def random_spec(rng: np.random.Generator, index: int):
    """A spec with 2-5 tasks at priorities 1-3, at least one with large rows."""
    from taskdsl.spec import ControllerSpec, LimitsSpec, Spec, TaskSpec

    tasks = []
    count = int(rng.integers(2, 6))
    for i in range(count):
        kind = (
            "wrench"
            if i == 0
            else str(rng.choice(["wrench", "joint_torque", "position", "orientation", "joint_position", "expression"]))
        )
        priority = int(rng.integers(1, 4))
        weight = float(rng.choice([1.0, 10.0, 0.1]))
        equality = bool(rng.random() < 0.6)
        common = dict(
            name=f"t{i}_{kind}", type=kind, priority=priority, weight=weight, gain=float(rng.uniform(0.5, 20))
        )
        if kind == "wrench":
            rows = tuple(
                sorted(
                    rng.choice(["fx", "fy", "fz", "tx", "ty", "tz"], size=int(rng.integers(1, 7)), replace=False),
                    key=["fx", "fy", "fz", "tx", "ty", "tz"].index,
                )
            )
            frame = str(rng.choice(FRAMES))
            bounds = (
                dict(target="initial")
                if equality
                else dict(min=(float(rng.uniform(-15, 0)),), max=(float(rng.uniform(0, 15)),))
            )
            tasks.append(TaskSpec(frame=frame, subspace=rows, **bounds, **common))
        elif kind == "joint_torque":
            bounds = dict(target=(0.0,)) if equality else dict(min=(-5.0,), max=(5.0,))
            tasks.append(TaskSpec(**bounds, **common))
        elif kind == "position":
            frame = str(rng.choice(FRAMES))
            bounds = (
                dict(target=tuple(float(v) for v in rng.uniform(-0.5, 0.8, 3)))
                if equality
                else dict(min=(-0.3, -0.3, 0.2), max=(0.6, 0.6, 0.9))
            )
            tasks.append(TaskSpec(frame=frame, **bounds, **common))
        elif kind == "orientation":
            tasks.append(TaskSpec(frame="tool", target="initial", **common))
        elif kind == "joint_position":
            bounds = dict(target="initial") if equality else dict(min=(-1.0,), max=(1.0,))
            tasks.append(TaskSpec(subspace=(str(rng.choice(JOINTS)),), **bounds, **common))
        else:
            tasks.append(TaskSpec(expr="atan2(position(tool).y, position(tool).x + 3)", target=(0.3,), **common))
    controller = ControllerSpec(
        rate=float(rng.choice([500.0, 1000.0])), stiffness=(float(rng.uniform(200, 500)),), regularization=0.0
    )
    limits = LimitsSpec(velocity=(float(rng.uniform(0.3, 2.0)),))
    return Spec(name=f"scaled{index}", tasks=tuple(tasks), controller=controller, limits=limits)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--specs", type=int, default=50, help="random specs (default 50)")
    parser.add_argument("--states", type=int, default=200, help="random states per spec (default 200: 10 000 in all)")
    parser.add_argument("--seed", type=int, default=1, help="seed of the specs and states (default 1)")
    parser.add_argument("--out", type=Path, default=RESULT, help=f"result file (default {RESULT.relative_to(ROOT)})")
    args = parser.parse_args(argv)

    from taskdsl import pipeline
    from tests.properties.test_random_specs import lexicographic, priority_tolerance, random_state, violation

    rng = np.random.default_rng(args.seed)
    counts = dict(
        states=0,
        failed_states=0,
        levels=0,
        retried_levels=0,
        flagged_suboptimal_levels=0,
        compared_levels=0,
        above_optimum_levels=0,
        above_optimum_unflagged_levels=0,
    )
    by_rho = {repr(rho): dict(states=0, failed_states=0) for rho in RHOS}
    by_row_norm = {label: dict(states=0, failed_states=0) for label, _ in NORM_CLASSES}
    largest_row = 0.0
    started = time.time()
    work = Path(tempfile.mkdtemp(prefix="taskdsl_scaled_"))
    try:
        for index in range(args.specs):
            spec = random_spec(rng, index)
            controller = pipeline.compile(spec, work / spec.name)
            robot, kinematics = pipeline.bind(spec)
            hierarchy = pipeline.lower(spec, robot, kinematics)
            params0 = controller.params.copy()
            for state in range(args.states):
                rho = RHOS[state % len(RHOS)]
                q, q_v, qdot_prev, _ = random_state(controller, rng, params0)
                controller.set_parameter("controller.regularization", rho)
                params = controller.params.copy()
                controller.qdot_prev = qdot_prev.copy()
                result = controller.step(q, q_v, params)
                counts["states"] += 1
                by_rho[repr(rho)]["states"] += 1
                flags = [int(f) for f in result.level_status]
                counts["levels"] += len(flags)
                counts["retried_levels"] += sum(1 for f in flags if f % 20 > 10)
                counts["flagged_suboptimal_levels"] += sum(1 for f in flags if f > 20)
                out = hierarchy.problem(q, q_v, qdot_prev, params)
                A = np.array(out[0]).reshape(hierarchy.rows, hierarchy.n)
                row_norm = float(np.max(np.linalg.norm(A, axis=1)))
                largest_row = max(largest_row, row_norm)
                size = next(label for label, limit in NORM_CLASSES if row_norm <= limit)
                by_row_norm[size]["states"] += 1
                if result.status > 0:
                    counts["failed_states"] += 1
                    by_rho[repr(rho)]["failed_states"] += 1
                    by_row_norm[size]["failed_states"] += 1
                    continue
                if result.status not in (0, -7):  # -7: solved, the acceleration limit yielded to position/torque
                    continue
                vel_lower, vel_upper = np.array(out[1]).ravel(), np.array(out[2]).ravel()
                reference = lexicographic(
                    hierarchy,
                    A,
                    vel_lower,
                    vel_upper,
                    result.joint_velocity_lower,
                    result.joint_velocity_upper,
                    float(out[8]),
                )
                if not reference.ok:
                    continue
                retried = any(f > 10 for f in flags)
                for level, flag, achieved_ref in zip(hierarchy.levels, flags, reference.violations, strict=False):
                    rows = slice(level.offset, level.offset + level.dim)
                    s = violation(A[rows], result.qdot_v, vel_lower[rows], vel_upper[rows])
                    achieved = float(np.sqrt(np.sum(np.asarray(level.weights) * s**2)))
                    tol = priority_tolerance(reference, level.weights, retried)
                    counts["compared_levels"] += 1
                    if achieved > achieved_ref + tol:
                        counts["above_optimum_levels"] += 1
                        counts["above_optimum_unflagged_levels"] += flag < 20
                    if achieved < achieved_ref - tol:
                        break  # strictly better at a higher level: lower ones may trade against it
    finally:
        shutil.rmtree(work, ignore_errors=True)

    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True
    ).stdout.strip()
    cpu = next(
        (
            line.split(":", 1)[1].strip()
            for line in Path("/proc/cpuinfo").read_text().splitlines()
            if line.startswith("model name")
        ),
        platform.processor(),
    )
    result = {
        "what": "cascade on random badly scaled LWR specs (rho in {0, 1e-6, 1e-4}, rows of large norm)",
        "commit": commit,
        "machine": f"{cpu}, {os.cpu_count()} cores",
        "seconds": round(time.time() - started, 1),
        "specs": args.specs,
        "seed": args.seed,
        "largest_row_norm": largest_row,
        **counts,
        "failed_state_rate": counts["failed_states"] / max(counts["states"], 1),
        "above_optimum_rate": counts["above_optimum_levels"] / max(counts["compared_levels"], 1),
        "by_rho": by_rho,
        "by_largest_row_norm": by_row_norm,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
