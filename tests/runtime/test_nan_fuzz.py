"""Extreme finite inputs never give NaN, an unflagged broken limit, or a wrong fallback.

Every strategy's generated step, through the one shared post-check (_step_guard.c.j2): a
bounded fuzz (tests/runtime/nan_fuzz.py, 2500 steps per strategy), and the two states of
issue 12.3 replayed exactly (before the post-check both returned NaN with status 0).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from tests.runtime.nan_fuzz import COUNTS, KEEPS_COMMAND, extreme_inputs, fuzz, fuzz_specs, start_of

SPECS = fuzz_specs()
STEPS = 2500


def documented_statuses(controller) -> set[int]:
    codes = {int(code) for code in controller.manifest["status_codes"] if code != "k>0"}
    return codes | set(range(1, controller.level_count + 1))


@pytest.mark.parametrize("strategy", sorted(SPECS))
def test_extreme_finite_inputs_give_defined_results(strategy, compiled):
    controller, _ = compiled(SPECS[strategy])
    counts = fuzz(controller, start_of(SPECS[strategy]), STEPS, seed=12)
    assert {k: counts[k] for k in COUNTS} == dict.fromkeys(COUNTS, 0), counts
    assert set(map(int, counts["statuses"])) <= documented_statuses(controller), counts["statuses"]
    assert counts["statuses"].get("0", 0) >= 0.05 * STEPS  # the fuzz also reaches solved states


def assert_safe(result) -> None:
    """Finite everywhere; a failure answers with the fallback (zero clipped to the bounds)."""
    doubles, _ = result.raw
    assert np.all(np.isfinite(doubles))
    lower, upper = result.joint_velocity_lower, result.joint_velocity_upper
    assert np.all(lower <= result.qdot_v) and np.all(result.qdot_v <= upper)
    if result.status not in KEEPS_COMMAND:
        np.testing.assert_array_equal(result.qdot_v, np.clip(0.0, lower, upper))


def replay(controller, spec, seed: int, index: int) -> dict:
    """The ``index``-th input of the fuzz with ``seed`` (inputs do not depend on results)."""
    return next(itertools.islice(extreme_inputs(controller, start_of(spec), seed), index, None))


# Fuzz inputs (seed 0) whose qdot_v was NaN with status 0 before the post-check (measured).
NAN_BEFORE = {"hqp": (904, 909, 1014), "ghc": (6578, 17804, 30385)}


@pytest.mark.parametrize("strategy, index", [(s, i) for s, indices in NAN_BEFORE.items() for i in indices])
def test_states_that_gave_nan_are_safe(strategy, index, compiled):
    controller, _ = compiled(SPECS[strategy])
    inputs = replay(controller, SPECS[strategy], 0, index)
    controller.qdot_prev = inputs["qdot_prev"]
    result = controller.step(inputs["q"], inputs["q_v"], inputs["p"])
    assert_safe(result)
    assert result.status != 0


def test_hqp_huge_stiffness_or_gain_entry_is_never_nan(compiled):
    """Issue 12.3: one entry of a gain matrix at 1e308 (finite); here a stiffness of 1e308
    gave NaN with status 0 before the post-check (measured), as the issue's gain entries did."""
    controller, _ = compiled(SPECS["hqp"])
    q = start_of(SPECS["hqp"])
    base = controller.initial_parameters(q, controller.default_parameters())
    failed = 0
    for parameter in controller.manifest["parameters"]:
        if not (parameter["name"].endswith(".gain") or parameter["name"] == "controller.stiffness"):
            continue
        for entry in range(parameter["offset"], parameter["offset"] + parameter["shape"][0] * parameter["shape"][1]):
            params = base.copy()
            params[entry] = 1e308
            controller.qdot_prev = np.zeros(controller.n)
            result = controller.step(q, q, params)
            assert_safe(result)
            failed += result.status != 0
    assert failed > 0  # the stiffness entries overflow: the status says so


@pytest.mark.parametrize("value", [-1e300, 1e300])
def test_ghc_encoder_glitch_in_q_is_never_nan(value, compiled):
    """Issue 12.3: a measured q[2] = -1e300 (an encoder glitch) made the ghc step return NaN."""
    controller, _ = compiled(SPECS["ghc"])
    q0 = start_of(SPECS["ghc"])
    controller.params = controller.initial_parameters(q0, controller.default_parameters())
    for joint in range(controller.n):
        q = q0.copy()
        q[joint] = value
        controller.qdot_prev = np.zeros(controller.n)
        result = controller.step(q, q0)
        assert_safe(result)
        # The torque window q +- tau_max / K left behind: reaching it breaks the acceleration limit.
        assert result.status == -7, joint
