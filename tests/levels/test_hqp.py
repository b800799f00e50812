"""The ``hqp`` strategy (Kanoun, Lamiraux & Wieber, Sec. V): generated C against the paper.

* Fig. 3: a primary equality and a secondary set of three inequalities without a common
  solution; among the points of the line at the least Euclidean distance, the one that
  satisfies two inequalities (P) is chosen over the one that satisfies only one (M).
* Random hierarchies (linear rows on 7 joints, equality / one-sided / two-sided rows,
  conflicting levels, sometimes tight joint bounds): the C solution is lexicographically
  optimal, checked against an independent lexicographic solve (Ipopt on the QCQP "minimize
  level k while no level above gets worse", no Proposition 4.1, no regularization), and it
  agrees with the qpOASES reference of Algorithm 1.
* The shipped Table 2 spec with hqp: random states agree with the reference.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from taskdsl.levels import evaluate_problem
from taskdsl.runtime.reference_hqp import HqpReference, lexicographic_costs, lexicographic_solve
from tests.conftest import SPECS
from tests.levels.problems import Row, at_rest, linear_spec

ANGLE = math.radians(30.0)


def fig3_rows(third_level: bool = False) -> list[Row]:
    """Fig. 3 in the (qdot_0, qdot_1) plane.

    Level 1: the line qdot_1 = 1. Level 2: c1: qdot_1 <= 0, c2: -sin(a) qdot_0 + cos(a) qdot_1 <= 0,
    c3: qdot_1 >= -5 (a = 30 deg: the set's vertex at the origin is obtuse). Every point
    (x, 1) with x >= 0 is at distance 1 from the set; M = (0, 1) violates c1 and c2, the points
    x >= cot(a) (P) violate only c1. The squared violations are 1 + (cos a - x sin a)^2 at
    0 <= x < cot(a) and 1 beyond: the QP prefers P.
    """
    rows = [
        Row(1, [0.0, 1.0], 1.0, 1.0),
        Row(2, [0.0, 1.0], None, 0.0),
        Row(2, [-math.sin(ANGLE), math.cos(ANGLE)], None, 0.0),
        Row(2, [0.0, 1.0], -5.0, None),
    ]
    if third_level:  # a lower level that wants M: it must not undo level 2's choice
        rows.append(Row(3, [1.0, 0.0], 0.0, 0.0))
    return rows


@pytest.mark.parametrize("third_level", [False, True], ids=["two_levels", "with_level_pulling_to_M"])
def test_fig3_prefers_the_point_satisfying_more_inequalities(third_level, compiled):
    controller, hierarchy = compiled(linear_spec(f"fig3_{int(third_level)}", fig3_rows(third_level), "hqp"))
    q, q_v = at_rest()
    result = controller.step(q, q_v)
    assert result.ok, result.level_status
    x = result.qdot_v
    assert x[1] == pytest.approx(1.0, abs=1e-5)  # on the primary line
    c = np.array([[0.0, 1.0], [-math.sin(ANGLE), math.cos(ANGLE)], [0.0, 1.0]])
    values = c @ x[:2]
    # The regularization of eq. (49) (rho = 1e-6) trades a violation of c2 of about
    # rho cot(a) / sin(a) = 3.5e-6 against the norm of qdot: "satisfied" up to 1e-5.
    satisfied = [values[0] <= 1e-5, values[1] <= 1e-5, values[2] >= -5 - 1e-5]
    assert satisfied == [False, True, True]  # P: two of three, where M = (0, 1) has one
    # The least violation (1, of c1 alone), with the least norm among those points: x_0 = cot(a).
    assert x[0] == pytest.approx(1.0 / math.tan(ANGLE), abs=2e-5)
    assert np.allclose(x[2:], 0.0, atol=1e-6)
    assert result.slacks[1] == pytest.approx([1.0, 0.0, 0.0], abs=1e-5)


def test_fig3_m_and_p_are_at_the_same_distance_from_the_set():
    """The geometry of the test above: M = (0, 1) and P = (cot a, 1) are both at the least
    Euclidean distance (1) from the secondary set, so only the violations tell them apart."""
    import casadi as ca

    c = np.array([[0.0, 1.0], [-math.sin(ANGLE), math.cos(ANGLE)], [0.0, -1.0]])
    d = np.array([0.0, 0.0, 5.0])
    z = ca.SX.sym("z", 2)
    point = ca.SX.sym("p", 2)
    solver = ca.qpsol(
        "projection",
        "qpoases",
        {"x": z, "p": point, "f": ca.sumsqr(z - point), "g": ca.mtimes(ca.DM(c), z)},
        {"printLevel": "none"},
    )

    def distance(p):
        sol = solver(p=p, ubg=d, lbg=-np.inf)
        return float(np.linalg.norm(np.array(sol["x"]).ravel() - p))

    m, p = np.array([0.0, 1.0]), np.array([1.0 / math.tan(ANGLE), 1.0])
    assert distance(m) == pytest.approx(1.0, abs=1e-9)
    assert distance(p) == pytest.approx(1.0, abs=1e-9)
    assert distance(np.array([-0.5, 1.0])) > 1.0  # the line's other side is farther


def random_rows(rng: np.random.Generator, n_levels: int) -> list[Row]:
    rows = []
    for level in range(1, n_levels + 1):
        for _ in range(int(rng.integers(1, 4))):
            c = rng.normal(size=7)
            c[rng.random(7) < 0.3] = 0.0  # some joints unused: the rows are not all generic
            if not c.any():
                c[0] = 1.0
            kind = rng.integers(0, 4)
            centre = float(rng.uniform(-2, 2))
            if kind == 0:
                rows.append(Row(level, list(c), centre, centre))
            elif kind == 1:
                rows.append(Row(level, list(c), None, centre))
            elif kind == 2:
                rows.append(Row(level, list(c), centre, None))
            else:
                rows.append(Row(level, list(c), centre, centre + float(rng.uniform(0.1, 1.5))))
    return rows


def level_costs(hierarchy, data, qdot):
    return lexicographic_costs(hierarchy, data.A, data.vel_lower, data.vel_upper, qdot)


def assert_lexicographically_optimal(achieved, optimal, regularization: float, what: str) -> None:
    """The level costs equal the lexicographic optimum, level by level, up to tolerances.

    Level by level from the top: a level may exceed its optimum by what the regularization
    of eq. (49) costs (about rho |qdot|^2, plus solver tolerances) and never undercut it.
    Once a level exceeds its optimum measurably, the levels below are compared to a
    different admissible set, so the comparison stops there (that is the lexicographic order).
    """
    for k, (mine, best) in enumerate(zip(achieved, optimal, strict=False)):
        tolerance = 1e-6 + 1e-4 * best + regularization
        message = f"{what}: level {k + 1} cost {mine!r}, lexicographic optimum {best!r} (costs {achieved} vs {optimal})"
        assert mine >= best - tolerance, message
        assert mine <= best + tolerance, message
        if mine > best + 1e-9 * (1 + best):
            break


def random_bounds(controller, rows, rng) -> None:
    """New bounds of the same structure: equality rows move, ranges move."""
    controller.params = controller.default_parameters()
    for k, row in enumerate(rows):
        shift = float(rng.uniform(-1, 1))
        for side, value in (("min", row.lower), ("max", row.upper)):
            if value is not None:
                controller.set_parameter(f"t{k}.{side}", value + shift)


# Two regimes. Wide joint bounds with rho = 1e-6: the regularized solution is within ~1e-5
# of the exact lexicographic optimum. Tight joint bounds (most joints saturate, S_0 matters)
# with rho = 1e-4: at rho = 1e-6 DAQP's active set becomes degenerate there (measured: 2 of
# 120 such states falsely infeasible, for the cascade as well), and the regularization then
# moves the level costs by up to rho |qdot|^2, which the tolerance allows.
REGIMES = {"wide_bounds": (1e-6, None), "tight_bounds": (1e-4, (0.3, 1.0))}


@pytest.mark.parametrize("regime", list(REGIMES))
@pytest.mark.parametrize("seed", range(6))
def test_random_hierarchies_are_lexicographically_optimal(seed, regime, compiled):
    rho, velocity = REGIMES[regime]
    rng = np.random.default_rng(1000 + seed)
    rows = random_rows(rng, n_levels=int(rng.integers(3, 5)))
    controller, hierarchy = compiled(linear_spec(f"random_hqp_{seed}", rows, "hqp"))
    reference = HqpReference(hierarchy)
    q, q_v = at_rest()
    for sample in range(4):
        random_bounds(controller, rows, rng)
        controller.set_parameter("controller.regularization", rho)
        controller.set_parameter("limits.velocity", 1000.0 if velocity is None else float(rng.uniform(*velocity)))
        params = controller.params.copy()
        controller.qdot_prev = np.zeros(7)
        result = controller.step(q, q_v, params)
        assert result.ok, (seed, sample, result.level_status)
        data = evaluate_problem(hierarchy, q, q_v, np.zeros(7), params)
        assert np.all(result.qdot_v >= data.qdot_lower - 1e-9) and np.all(result.qdot_v <= data.qdot_upper + 1e-9)
        # Against Algorithm 1 in Python (same algorithm, another solver).
        expected = reference.solve(q, q_v, np.zeros(7), params)
        assert expected.status == 0
        np.testing.assert_allclose(result.qdot_v, expected.qdot_v, atol=1e-6)
        # Against the independent lexicographic solve: the same cost at every level.
        optimal, exact = lexicographic_solve(hierarchy, data)
        achieved = level_costs(hierarchy, data, result.qdot_v)
        regularization = rho * float(max(exact @ exact, result.qdot_v @ result.qdot_v))
        assert_lexicographically_optimal(achieved, optimal, regularization, f"seed {seed}, sample {sample}")


def test_table2_with_hqp_matches_the_reference(compiled):
    from taskdsl import pipeline

    spec = pipeline.load(SPECS / "table2_point_to_point.yaml")
    spec = dataclasses.replace(spec, controller=dataclasses.replace(spec.controller, strategy="hqp"))
    controller, hierarchy = compiled(spec)
    assert controller.manifest["strategy"] == "hqp"
    reference = HqpReference(hierarchy)
    rng = np.random.default_rng(7)
    compared = 0
    for _ in range(200):
        q = rng.uniform(-1.5, 1.5, 7)
        q_v = q + rng.uniform(-0.05, 0.05, 7)
        qdot_prev = rng.uniform(-0.3, 0.3, 7)
        params = controller.initial_parameters(q)
        controller.params = params
        controller.qdot_prev = qdot_prev.copy()
        result = controller.step(q, q_v, params)
        assert np.all(np.isfinite(result.qdot_v))
        expected = reference.solve(q, q_v, qdot_prev, params)
        if expected.status != 0 or result.status != 0:
            continue
        compared += 1
        tolerance = 1e-6 + 2e-8 * float(np.max(np.abs(result.slack)))
        np.testing.assert_allclose(result.qdot_v, expected.qdot_v, atol=tolerance)
    assert compared >= 190
