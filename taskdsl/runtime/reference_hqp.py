"""Reference of the ``hqp`` strategy: Kanoun et al.'s Algorithm 1 with CasADi's qpOASES.

It evaluates the same symbolic ``problem`` function the generated C is built from and
solves each level in its original (unscaled) form

.. math::

    \\min_{\\dot q, s} \\tfrac12 \\rho |\\dot q|^2 + \\tfrac12 \\sum_r w_r s_r^2 \\quad
    \\text{s.t. } \\dot\\sigma_m \\le A_k \\dot q - s \\le \\dot\\sigma_M,\\;
    \\dot q \\in S_k,\\; \\dot q_m \\le \\dot q \\le \\dot q_M,

then builds :math:`S_{k+1}` as Algorithm 1 does (satisfied rows stay inequalities, violated
and equality rows are fixed at their achieved value). It is slow and exists to check the
compiled code; :func:`lexicographic_costs` gives the quantity both must minimize.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from taskdsl.levels import SHIFT_TOL, Hierarchy, ProblemData, evaluate_problem
from taskdsl.runtime.reference import QpoasesQP, ReferenceResult

SATISFIED_TOL = 1e-8  # as in the generated C


def violations(A: np.ndarray, lower: np.ndarray, upper: np.ndarray, qdot: np.ndarray) -> np.ndarray:
    """s = A qdot - clip(A qdot, lower, upper): residuals of equality rows, distances of ranges."""
    achieved = A @ qdot
    return achieved - np.clip(achieved, lower, upper)


def lexicographic_costs(hierarchy: Hierarchy, A, lower, upper, qdot) -> np.ndarray:
    """The cost 1/2 sum_r w_r s_r^2 of each level at qdot (the vector HQP minimizes lexicographically)."""
    s = violations(A, lower, upper, qdot)
    return np.array(
        [
            0.5 * float(np.dot(level.weights, s[level.offset : level.offset + level.dim] ** 2))
            for level in hierarchy.levels
        ]
    )


class HqpReference:
    """Solves a hierarchy with Algorithm 1 level by level (qpOASES)."""

    def __init__(self, hierarchy: Hierarchy) -> None:
        self.hierarchy = hierarchy
        n = hierarchy.n
        self._solvers = [QpoasesQP("hqp_level", n + lv.dim, lv.offset + lv.dim) for lv in hierarchy.levels]

    def solve(self, q, q_v, qdot_prev, params) -> ReferenceResult:
        h = self.hierarchy
        n = h.n
        data = evaluate_problem(h, q, q_v, qdot_prev, params)
        A, lower, upper = data.A, data.vel_lower, data.vel_upper
        qdot_lower, qdot_upper, rho = data.qdot_lower, data.qdot_upper, data.rho
        fixed_lower, fixed_upper = np.zeros(h.rows), np.zeros(h.rows)
        slack = np.zeros(h.rows)
        qdot = np.clip(np.zeros(n), qdot_lower, qdot_upper)
        for level, solver in zip(h.levels, self._solvers, strict=False):
            rows, k = level.offset + level.dim, level.dim
            C = np.zeros((rows, n + k))
            C[:, :n] = A[:rows]
            C[level.offset :, n:] = -np.eye(k)
            own = slice(level.offset, rows)
            lba = np.concatenate([fixed_lower[: level.offset], lower[own]])
            uba = np.concatenate([fixed_upper[: level.offset], upper[own]])
            lba, uba = np.where(lba <= -1e20, -np.inf, lba), np.where(uba >= 1e20, np.inf, uba)
            hess = np.diag(np.concatenate([np.full(n, rho), np.asarray(level.weights)]))
            sol, solved = solver.solve(
                h=hess,
                g=np.zeros(n + k),
                a=C,
                lba=lba,
                uba=uba,
                lbx=np.concatenate([qdot_lower, np.full(k, -np.inf)]),
                ubx=np.concatenate([qdot_upper, np.full(k, np.inf)]),
            )
            if not solved:
                return ReferenceResult(
                    np.clip(np.zeros(n), qdot_lower, qdot_upper),
                    slack,
                    level.index + 1,
                    data.sigma,
                    qdot_lower,
                    qdot_upper,
                )
            qdot = np.clip(np.array(sol["x"]).ravel()[:n], qdot_lower, qdot_upper)
            achieved = A[own] @ qdot
            s = achieved - np.clip(achieved, lower[own], upper[own])
            bound = np.where(s > 0, upper[own], lower[own])
            satisfied = (lower[own] < upper[own]) & (np.abs(s) <= SATISFIED_TOL * (1 + np.abs(bound)))
            s[satisfied] = 0.0
            slack[own] = s
            # Algorithm 1: satisfied ranges stay ranges, the rest is fixed where achieved.
            fixed_lower[own] = np.where(
                satisfied,
                lower[own] - SHIFT_TOL * (1 + np.abs(lower[own])),
                achieved - SHIFT_TOL * (1 + np.abs(achieved)),
            )
            fixed_upper[own] = np.where(
                satisfied,
                upper[own] + SHIFT_TOL * (1 + np.abs(upper[own])),
                achieved + SHIFT_TOL * (1 + np.abs(achieved)),
            )
        return ReferenceResult(qdot, slack, 0, data.sigma, qdot_lower, qdot_upper)


def lexicographic_solve(
    hierarchy: Hierarchy, data: ProblemData, tolerance: float = 1e-9
) -> tuple[np.ndarray, np.ndarray]:
    """An independent lexicographic solve, without Proposition 4.1.

    Level k minimizes its own cost over everything that keeps the costs of the levels
    above at their optimum (up to ``tolerance``): a convex QCQP per level,

    .. math::

        V_k = \\min_{\\dot q, s} \\tfrac12 \\sum_{r \\in k} w_r s_r^2 \\;\\text{s.t. }
        \\tfrac12 \\sum_{r \\in j} w_r s_r^2 \\le V_j + \\epsilon\\; (j < k),\\;
        \\dot\\sigma_m \\le A \\dot q - s \\le \\dot\\sigma_M,\\; \\dot q_m \\le \\dot q \\le \\dot q_M,

    solved with Ipopt; no regularization, so it is the exact lexicographic optimum.

    Returns:
        ``(V, qdot)``: the optimal cost of every level and the last level's solution.
    """
    n, rows = hierarchy.n, hierarchy.rows
    A, lower, upper = data.A, data.vel_lower, data.vel_upper
    x = ca.SX.sym("x", n + rows)
    qdot, s = x[:n], x[n:]
    costs = [
        0.5 * ca.sum1(ca.DM(level.weights) * s[level.offset : level.offset + level.dim] ** 2)
        for level in hierarchy.levels
    ]
    g_rows = ca.mtimes(ca.DM(A), qdot) - s
    lbg_rows = np.where(lower <= -1e20, -np.inf, lower)
    ubg_rows = np.where(upper >= 1e20, np.inf, upper)
    lbx = np.concatenate([data.qdot_lower, np.full(rows, -np.inf)])
    ubx = np.concatenate([data.qdot_upper, np.full(rows, np.inf)])
    optimal: list[float] = []
    solution = np.zeros(n + rows)
    for k, cost in enumerate(costs):
        g = ca.vertcat(g_rows, *costs[:k])
        lbg = np.concatenate([lbg_rows, np.full(k, -np.inf)])
        ubg = np.concatenate([ubg_rows, [v + tolerance for v in optimal]])
        # A whisper of regularization keeps the QCQP's solution unique; 1e-12 moves V by
        # far less than the tolerance the tests use.
        solver = ca.nlpsol(
            "lex",
            "ipopt",
            {"x": x, "f": cost + 1e-12 * ca.sumsqr(qdot), "g": g},
            {
                "print_time": False,
                "ipopt": {
                    "print_level": 0,
                    "sb": "yes",
                    "tol": 1e-12,
                    "constr_viol_tol": 1e-11,
                    "acceptable_tol": 1e-10,
                    "acceptable_constr_viol_tol": 1e-10,
                },
            },
        )
        sol = solver(x0=solution, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        solution = np.array(sol["x"]).ravel()
        optimal.append(float(sol["f"]))
    return np.array(optimal), solution[:n]
