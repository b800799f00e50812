"""The cascade's own level solver (codegen/templates/_cascade_solver.c.j2) and its DAQP fallback.

A level the solver cannot solve goes to the DAQP path of cascade.c.j2 and is counted in the
step's output (``fallbacks``). Checked here: no fallback along short simulated runs of the
shipped cascade specs (the states replayed in order, warm as in use), and, with the solver
switched off at build time (``-DTASKDSL_CASCADE_FORCE_FALLBACK``), every level counted as a
fallback while the steps return the statuses and commands of the normal build; with the joint
bounds' signed swaps switched off (``-DTASKDSL_CASCADE_NO_SWAPS``), the same commands to the bit;
and a Table II run state with nearly dependent hard rows, against the qpOASES reference.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from taskdsl import pipeline
from taskdsl.runtime.reference import ReferenceSolver
from taskdsl.sim.run import simulate
from tests.codegen.step_harness import build_step_harness, write_states
from tests.conftest import CASCADE_SPECS

ROOT = Path(__file__).resolve().parents[2]
TABLE2 = ROOT / "specs" / "table2_point_to_point.yaml"
RUN_SECONDS = 1.0


@pytest.mark.parametrize("spec", CASCADE_SPECS, ids=lambda p: p.stem)
def test_no_fallback_along_a_simulated_run(spec, compiled):
    controller, _ = compiled(spec)
    loaded = pipeline.load(spec)
    robot, _ = pipeline.bind(loaded)
    log = simulate(loaded, controller, robot, duration=RUN_SECONDS, progress=False).log
    q, q_v = log["q"], log["q_v"]
    controller.reset(q[0])
    fallbacks = statuses = 0
    for k in range(len(q)):
        result = controller.step(q[k], q_v[k])
        fallbacks += result.fallbacks
        statuses += result.status not in (0, -7)
    assert len(q) >= 0.9 * RUN_SECONDS * controller.rate
    assert statuses == 0
    assert fallbacks == 0


def test_nearly_dependent_rows_give_the_reference_answer(compiled):
    """A Table II run state where the posture level's hard rows (the levels above) are nearly
    dependent: their multipliers are ~1e6, so members held a few 1e-9 off their bounds (a restart
    from the command above used to keep them so) put the answer 0.04 rad/s off the optimum, with
    status ok. The step now agrees with qpOASES level by level."""
    controller, hierarchy = compiled(TABLE2)
    state = json.loads((Path(__file__).parent / "table2_dependent_rows_state.json").read_text())
    q, q_v, qdot_prev, p = (np.array(state[key]) for key in ("q", "q_v", "qdot_prev", "p"))
    reference = ReferenceSolver(hierarchy, method="qpoases").solve(q, q_v, qdot_prev, p)
    controller.qdot_prev = qdot_prev
    result = controller.step(q, q_v, p)
    assert result.status == 0 and reference.status == 0
    assert np.max(np.abs(np.asarray(result.qdot_v) - reference.qdot_v)) <= 1e-6
    assert np.max(np.abs(np.asarray(result.slack) - reference.slack)) <= 1e-6


def _states(controller, path: Path, count: int, rng) -> None:
    """Random states within the limits (the harness's file layout), a few far outside them."""
    n = controller.n
    lower = controller.parameter("limits.position_lower").ravel()
    upper = controller.parameter("limits.position_upper").ravel()
    q = lower + (upper - lower) * rng.uniform(0.05, 0.95, (count, n))
    q_v = q + rng.uniform(-0.05, 0.05, (count, n))
    q_v[::7] += rng.uniform(-2.0, 2.0, (len(q_v[::7]), n))  # torque limits broken: failed statuses
    qdot_prev = rng.uniform(-0.3, 0.3, (count, n))
    p = np.array([controller.initial_parameters(q_v[k]) for k in range(count)])
    write_states(path, q, q_v, qdot_prev, p)


def _run(exe: Path, states: Path, qdot: Path) -> dict:
    result = subprocess.run(
        [str(exe), str(states), "0", "1", str(qdot.with_suffix(".t")), str(qdot)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout.strip().splitlines()[-1])


def test_forced_fallback_is_counted_and_keeps_the_statuses(compiled, tmp_path):
    controller, hierarchy = compiled(TABLE2)
    count = 300
    states = tmp_path / "states.bin"
    _states(controller, states, count, np.random.default_rng(16))
    own = _run(build_step_harness(controller.folder, tmp_path / "own"), states, tmp_path / "own.qdot")
    forced = _run(
        build_step_harness(controller.folder, tmp_path / "forced", ["-DTASKDSL_CASCADE_FORCE_FALLBACK"]),
        states,
        tmp_path / "forced.qdot",
    )
    # Every level of every step whose evaluation succeeded went to DAQP (a failed level stops
    # the step, so the count is at most levels per step), and was counted.
    assert forced["fallbacks"] > 0.5 * count * len(hierarchy.levels)
    assert forced["fallbacks"] <= count * len(hierarchy.levels)
    assert own["fallbacks"] == 0
    # The same number of failed steps (the documented statuses) and the same commands.
    assert own["failures"] == forced["failures"] > 0
    a = np.fromfile(tmp_path / "own.qdot")
    b = np.fromfile(tmp_path / "forced.qdot")
    assert a.shape == b.shape == (count * controller.n,)
    assert np.max(np.abs(a - b)) <= 1e-6


def test_joint_bound_swaps_equal_the_reflections(compiled, tmp_path):
    """While only joint bounds are members, Q is a signed permutation and the solver swaps its
    columns instead of reflecting and rotating them (cs_append_joint, cs_remove). The claim is
    exactness: the same commands, to the bit, as the build that reflects and rotates, on random
    states (cold working sets) and along a simulated run (warm)."""
    controller, _ = compiled(TABLE2)
    loaded = pipeline.load(TABLE2)
    robot, _ = pipeline.bind(loaded)
    log = simulate(loaded, controller, robot, duration=RUN_SECONDS, progress=False).log
    p = np.tile(controller.params, (len(log), 1))  # what the run's reset made them (no schedule)
    swaps = build_step_harness(controller.folder, tmp_path / "swaps")
    reflections = build_step_harness(controller.folder, tmp_path / "reflections", ["-DTASKDSL_CASCADE_NO_SWAPS"])
    for name in ("random", "run"):
        states = tmp_path / f"{name}.bin"
        if name == "random":
            _states(controller, states, 400, np.random.default_rng(25))
        else:
            write_states(states, log["q"], log["q_v"], log.qdot_prev, p)
        a = _run(swaps, states, tmp_path / f"{name}.swaps.qdot")
        b = _run(reflections, states, tmp_path / f"{name}.reflections.qdot")
        assert a["fallbacks"] == b["fallbacks"] == 0
        assert a["failures"] == b["failures"]
        swapped, reflected = (np.fromfile(tmp_path / f"{name}.{build}.qdot") for build in ("swaps", "reflections"))
        assert np.array_equal(swapped, reflected)
