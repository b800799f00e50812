"""The reference path: the same cascade solved in Python with CasADi's interpreted solvers.

It evaluates the same symbolic ``problem`` function the C code is generated from, and
solves each level's QP in its original (unscaled) form

    min 1/2 rho |qdot|^2 + 1/2 sum w_r s_r^2  over x = [qdot; s]

with qpOASES (``casadi.conic``) or Ipopt (``casadi.nlpsol``). The cascade rule is the one
of the generated C: slacks passed down are recomputed from the achieved qdot. It is slow
(tens of microseconds to milliseconds per level) and exists to check the compiled code and
to show what taskdsl saves.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from taskdsl.levels import SHIFT_TOL, Hierarchy, evaluate_problem

METHODS = ("qpoases", "ipopt")
_QPOASES_OPTIONS: dict[str, Any] = {"printLevel": "none", "error_on_fail": False, "terminationTolerance": 1e-12}


class QpoasesQP:
    """A dense QP of fixed size solved with CasADi's qpOASES, made afresh after a failed solve.

    CasADi's qpOASES hot-starts from its previous problem and, once a solve failed ("TQ
    factorisation"), refuses every later one ("Unable to perform homotopy as previous QP is
    not solved"): a failed solve gets a fresh solver and one cold retry, so one hard state
    does not fail the states after it.
    """

    def __init__(self, name: str, variables: int, constraints: int) -> None:
        self._make = lambda: ca.conic(
            name,
            "qpoases",
            {"h": ca.Sparsity.dense(variables, variables), "a": ca.Sparsity.dense(constraints, variables)},
            _QPOASES_OPTIONS,
        )
        self._solver = self._make()

    def solve(self, **arguments: Any) -> tuple[Any, bool]:
        """The solution (``x`` ...) and whether qpOASES solved the problem."""
        sol = self._solver(**arguments)
        if self._solver.stats()["success"]:
            return sol, True
        self._solver = self._make()
        sol = self._solver(**arguments)
        return sol, bool(self._solver.stats()["success"])


@dataclass(frozen=True)
class ReferenceResult:
    qdot_v: np.ndarray
    slack: np.ndarray
    status: int  # 0 ok, k > 0: level k failed
    sigma: np.ndarray
    qdot_lower: np.ndarray
    qdot_upper: np.ndarray


class ReferenceSolver:
    """Solves a hierarchy's cascade level by level with an interpreted CasADi solver."""

    def __init__(self, hierarchy: Hierarchy, method: str = "qpoases") -> None:
        if method not in METHODS:
            raise ValueError(f"unknown method '{method}'; available: {', '.join(METHODS)}")
        self.hierarchy = hierarchy
        self.method = method
        self._solvers = [self._make_solver(level.offset + level.dim, level.dim) for level in hierarchy.levels]

    def _make_solver(self, rows: int, dim: int):
        n = self.hierarchy.n
        nvar = n + dim
        if self.method == "qpoases":
            return QpoasesQP("level", nvar, rows)
        x = ca.SX.sym("x", nvar)
        h = ca.SX.sym("h", nvar)  # diagonal of the Hessian
        c = ca.SX.sym("c", rows, nvar)
        problem = {"x": x, "p": ca.vertcat(h, ca.vec(c)), "f": 0.5 * ca.dot(h * x, x), "g": ca.mtimes(c, x)}
        options: dict[str, Any] = {
            "print_time": False,
            "error_on_fail": False,
            "ipopt": {"print_level": 0, "tol": 1e-12, "sb": "yes"},
        }
        return ca.nlpsol("level", "ipopt", problem, options)

    def _solve_level(self, index: int, arguments: dict[str, Any]) -> tuple[Any, bool]:
        solver = self._solvers[index]
        if isinstance(solver, QpoasesQP):
            return solver.solve(**arguments)
        sol = solver(**arguments)
        return sol, bool(solver.stats()["success"])

    def solve(self, q, q_v, qdot_prev, params) -> ReferenceResult:
        h = self.hierarchy
        n = h.n
        data = evaluate_problem(h, q, q_v, qdot_prev, params)
        A, vel_lower, vel_upper = data.A, data.vel_lower, data.vel_upper
        qdot_lower, qdot_upper, sigma, rho = data.qdot_lower, data.qdot_upper, data.sigma, data.rho
        shift_lower, shift_upper = np.zeros(h.rows), np.zeros(h.rows)
        slack = np.zeros(h.rows)
        qdot = np.clip(np.zeros(n), qdot_lower, qdot_upper)
        for index, level in enumerate(h.levels):
            rows = level.offset + level.dim
            k = level.dim
            C = np.zeros((rows, n + k))
            C[:, :n] = A[:rows]
            C[level.offset :, n:] = -np.eye(k)
            lba = np.concatenate([shift_lower[: level.offset], vel_lower[level.offset : rows]])
            uba = np.concatenate([shift_upper[: level.offset], vel_upper[level.offset : rows]])
            hess = np.concatenate([np.full(n, rho), np.asarray(level.weights)])
            lbx = np.concatenate([qdot_lower, np.full(k, -np.inf)])
            ubx = np.concatenate([qdot_upper, np.full(k, np.inf)])
            lba, uba = np.where(lba <= -1e20, -np.inf, lba), np.where(uba >= 1e20, np.inf, uba)
            if self.method == "qpoases":
                arguments = {"h": np.diag(hess), "g": np.zeros(n + k), "a": C, "lba": lba, "uba": uba}
            else:
                p = np.concatenate([hess, C.ravel(order="F")])
                arguments = {"x0": np.zeros(n + k), "p": p, "lbg": lba, "ubg": uba}
            sol, solved = self._solve_level(index, {**arguments, "lbx": lbx, "ubx": ubx})
            if not solved:
                return ReferenceResult(
                    np.clip(np.zeros(n), qdot_lower, qdot_upper), slack, level.index + 1, sigma, qdot_lower, qdot_upper
                )
            qdot = np.clip(np.array(sol["x"]).ravel()[:n], qdot_lower, qdot_upper)
            own = slice(level.offset, rows)
            achieved = A[own] @ qdot
            s = achieved - np.clip(achieved, vel_lower[own], vel_upper[own])
            slack[own] = s
            lo, hi = vel_lower[own] + s, vel_upper[own] + s
            shift_lower[own] = lo - SHIFT_TOL * (1 + np.abs(lo))
            shift_upper[own] = hi + SHIFT_TOL * (1 + np.abs(hi))
        return ReferenceResult(qdot, slack, 0, sigma, qdot_lower, qdot_upper)
