"""The compiled C cascade against the Python reference (CasADi qpOASES and Ipopt).

States: q uniform in +-1.5 rad, q_v within 0.05 rad of q (|K (q_v - q)| <= 10 Nm, inside
the torque limits of the shipped specs), qdot_prev within +-0.3 rad/s, and per state random
runtime parameters: rho in [0.005, 0.1], gains scaled by [0.5, 2], task targets and bounds of
`initial` tasks taken at q.

Tolerance: |qdot_C - qdot_ref| <= 1e-6 + 2e-8 max|s|. When a level's slack s is large
(Table III's torque task asks for ~1000 Nm/s), its cost 1/2 |s|^2 dominates 1/2 rho |qdot|^2
by ~1e6-1e8 and double precision resolves qdot only to about 1e-8 |s| (measured: up to
1.3e-8 |s| between DAQP and both references, which agree with each other to ~1e-7).
DAQP rarely reports a false infeasibility; the C then retries with the hard rows of the
higher levels widened by 1e-6 (relative) and flags the level (status + 10). Retried states
are compared at 1e-6 + 1e-6 max|s| (measured worst: 3e-7 |s|) and must stay below 10% of
these deliberately stressed states (measured: 0 to 8% by spec, 0 in the shipped
simulations); a level that still fails must stay below 0.5% and return the safe fallback.
"""

from __future__ import annotations

import numpy as np
import pytest

from taskdsl.runtime.reference import ReferenceSolver
from tests.conftest import CASCADE_SPECS, SPECS

STATES = 1000
# Statuses with a solved command: 0, and -7 (the acceleration window given up for the
# position and torque limits, which random qdot_prev and q near a limit can ask for).
SOLVED = (0, -7)


def tolerance(result, expected, base: float) -> float:
    """Allowed |qdot_C - qdot_ref| (see the module docstring)."""
    retried = any(flag > 10 for flag in result.level_status)
    return base + (1e-6 if retried else 2e-8) * np.max(np.abs(expected.slack), initial=0.0)


def random_case(controller, rng):
    n = controller.n
    q = rng.uniform(-1.5, 1.5, n)
    q_v = q + rng.uniform(-0.05, 0.05, n)
    qdot_prev = rng.uniform(-0.3, 0.3, n)
    params = controller.initial_parameters(q)
    controller.params = params
    controller.set_parameter("controller.regularization", rng.uniform(0.005, 0.1))
    for name in controller.parameter_names:
        if name.endswith(".gain"):
            controller.set_parameter(name, controller.parameter(name) * rng.uniform(0.5, 2.0))
    return q, q_v, qdot_prev, controller.params.copy()


@pytest.mark.parametrize("spec", CASCADE_SPECS, ids=lambda p: p.stem)
def test_compiled_cascade_matches_qpoases_reference(spec, compiled):
    controller, hierarchy = compiled(spec)
    reference = ReferenceSolver(hierarchy, "qpoases")
    rng = np.random.default_rng(20261212)
    failures = compared = retries = 0
    for _ in range(STATES):
        q, q_v, qdot_prev, params = random_case(controller, rng)
        controller.qdot_prev = qdot_prev.copy()
        result = controller.step(q, q_v, params)
        expected = reference.solve(q, q_v, qdot_prev, params)
        assert np.all(np.isfinite(result.qdot_v))
        if expected.status != 0:
            continue
        if result.status not in SOLVED:
            failures += 1
            assert result.status > 0, result.status
            if result.status == 1:
                np.testing.assert_array_equal(
                    result.qdot_v, np.clip(0.0, result.joint_velocity_lower, result.joint_velocity_upper)
                )
            continue
        compared += 1
        retries += any(flag > 10 for flag in result.level_status)
        allowed = tolerance(result, expected, 1e-6)
        error = np.max(np.abs(result.qdot_v - expected.qdot_v))
        assert error <= allowed, (error, allowed, result.level_status)
    assert failures <= 0.005 * STATES, failures
    assert retries <= 0.10 * STATES, retries
    assert compared >= 0.98 * STATES


@pytest.mark.parametrize(
    "spec", [SPECS / "table2_point_to_point.yaml", SPECS / "table3_cup_holding.yaml"], ids=lambda p: p.stem
)
def test_compiled_cascade_matches_ipopt_reference(spec, compiled):
    controller, hierarchy = compiled(spec)
    reference = ReferenceSolver(hierarchy, "ipopt")
    rng = np.random.default_rng(7)
    for _ in range(40):
        q, q_v, qdot_prev, params = random_case(controller, rng)
        controller.qdot_prev = qdot_prev.copy()
        result = controller.step(q, q_v, params)
        expected = reference.solve(q, q_v, qdot_prev, params)
        if result.status not in SOLVED or expected.status:
            continue
        # Ipopt (interior point, tol 1e-12) is looser than the active-set solvers near active bounds.
        assert np.max(np.abs(result.qdot_v - expected.qdot_v)) <= tolerance(result, expected, 1e-5)
