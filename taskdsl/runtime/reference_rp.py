"""The reference path of ``strategy: reverse_priority``: the RP recursion in numpy.

It evaluates the same symbolic ``problem`` function the C code is generated from and runs the
recursion of :mod:`taskdsl.levels.reverse_priority` with numpy's symmetric eigensolver, where
the generated C uses its own Jacobi eigensolver; the tests compare the two on random states.

The arithmetic (Flacco & De Luca, eqs. 6-8, 12-24), for one stage with rows J (m x n), on
top of the rows G = sum_i w_i J_i^T J_i of the stages already processed (below it):

* damped pseudo-inverse of the reverse augmented Jacobian through its Gram matrix:
  J_RA^{#d} = F(J_RA^T J_RA) J_RA^T with F = sum_i f(sigma_i^2) v_i v_i^T, so that

      T = F(G + J^T J) J^T,       f(sigma^2) = 1 / (sigma^2 + mu_i^2),

  mu_i^2 = (1 - (sigma_i / epsilon)^2) mu_max^2 when sigma_i < epsilon, else 0 (eq. 7 applied
  to each singular value: exactly dependent rows - two sides of one bound, an inactive
  constraint - would otherwise damp the whole stack); f = 0 for sigma_i <= 1e-6 sigma_max
  (rank-deficient directions, which J^T does not reach);
* (J T)^{#d} = sum_i d(s_i) w_i w_i^T over the eigenpairs of the symmetric J T, with
  d(s) = s / (s^2 + mu(s)^2) (eq. 6);
* an equality stage adds  T (J T)^{#d} (xdot_des - J qdot)  (eq. 12), rows scaled by
  sqrt(weight); a constraint row c adds, per side, h T (c T)^{#d} (v_bound - c qdot) with
  h = h_P h_V (eqs. 20-23), v_bound = Lambda (bound - sigma) (0 at the bound, pulling back
  beyond it). Once processed, an active row (h = 1) is added to G for every stage above, an
  inactive one (h = 0) is not, and partly active ones are blended: a stage above uses
  K = sum_S w_S T_S (J T_S)^{#d} over the subsets S of the partly active rows (each T_S with
  the rows of S added to G), w_S = prod_{i in S} h_i prod_{i not in S} (1 - h_i), so that the
  hierarchy varies continuously with h. Beyond MAX_PARTIAL such rows, a row counts as active
  from h >= 1/2. With ``reverse_priority.blend = 0`` a row counts as active once h > 0 (the
  paper: J_RA then jumps at activation, and only lambda smooths the command).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from taskdsl.levels import Hierarchy, evaluate_problem
from taskdsl.levels.reverse_priority import (
    ACTIVATION_SUFFIX,
    BLEND,
    DAMPING,
    DEACTIVATION_SUFFIX,
    EQUALITY,
    JOINT,
    JOINT_BUFFER,
    LAMBDA,
    THRESHOLD,
    stages,
)

UNBOUNDED = 1e20  # |bound| at or beyond this: that side does not exist (as in taskdsl.tasks.base)
RANK_TOL = 1e-6  # singular values below RANK_TOL * sigma_max are treated as zero
MAX_PARTIAL = 2  # partly active rows blended exactly (as in the generated C)


@dataclass(frozen=True)
class RPResult:
    """One step of the reference.

    Attributes:
        qdot_v: the command (clipped to the joint safety bounds).
        status: 0 ok, k > 0: level k produced a non-finite value (then qdot_v is the fallback).
        level_status: per spec level, 1 ok, 2 ok with damping active in one of its stages.
        slack: per row, A qdot_v - clip(A qdot_v, sigma_dot_m, sigma_dot_M).
        activation_lower / activation_upper: per row, h_C of the lower / upper side (0 for
            equality rows).
        joint_activation_lower / joint_activation_upper: per joint, h of the safety bounds.
        stages: number of stages computed (inactive constraints are skipped).
    """

    qdot_v: np.ndarray
    status: int
    level_status: tuple[int, ...]
    slack: np.ndarray
    activation_lower: np.ndarray
    activation_upper: np.ndarray
    joint_activation_lower: np.ndarray
    joint_activation_upper: np.ndarray
    stages: int


def quintic(a: float) -> float:
    """g(a) = 6 a^5 - 15 a^4 + 10 a^3 on [0, 1] (eq. 24), 0 below and 1 above."""
    a = min(max(a, 0.0), 1.0)
    return a * a * a * (10.0 + a * (6.0 * a - 15.0))


def ramp(excess: float, buffer: float) -> float:
    """g((excess + buffer) / buffer): 1 once ``excess >= 0``, 0 below ``-buffer`` (eqs. 21-22)."""
    if buffer <= 0.0:
        return 1.0 if excess >= 0.0 else 0.0
    return quintic((excess + buffer) / buffer)


def _gram_weight(lam: float, sigma_max: float, eps: float, mu: float) -> float:
    sigma = np.sqrt(max(lam, 0.0))
    if sigma <= RANK_TOL * sigma_max:
        return 0.0
    if sigma >= eps:
        return 1.0 / lam
    return 1.0 / (lam + (1.0 - (sigma / eps) ** 2) * mu * mu)


def _inverse_weight(s: float, s_max: float, eps: float, mu: float) -> float:
    s = max(s, 0.0)
    if s <= RANK_TOL * s_max:
        return 0.0
    if s >= eps:
        return 1.0 / s
    return s / (s * s + (1.0 - (s / eps) ** 2) * mu * mu)


def damped_gram_inverse(G: np.ndarray, eps: float, mu: float) -> tuple[np.ndarray, bool]:
    """F(G) with G = J^T J, so that F J^T is the damped pseudo-inverse of J; and whether it damped."""
    lam, V = np.linalg.eigh(0.5 * (G + G.T))
    sigma_max = np.sqrt(max(lam.max(initial=0.0), 0.0))
    weights = np.array([_gram_weight(x, sigma_max, eps, mu) for x in lam])
    damped = mu > 0 and any(RANK_TOL * sigma_max < np.sqrt(max(x, 0.0)) < eps for x in lam)
    return (V * weights) @ V.T, damped


def damped_inverse(M: np.ndarray, eps: float, mu: float) -> tuple[np.ndarray, bool]:
    """Damped pseudo-inverse of a symmetric positive semi-definite M (eqs. 6-7)."""
    s, W = np.linalg.eigh(0.5 * (M + M.T))
    s_max = max(s.max(initial=0.0), 0.0)
    weights = np.array([_inverse_weight(x, s_max, eps, mu) for x in s])
    damped = mu > 0 and any(RANK_TOL * s_max < x < eps for x in s)
    return (W * weights) @ W.T, damped


def equality_velocity(lower: np.ndarray, upper: np.ndarray, current: np.ndarray) -> np.ndarray:
    """Desired velocity of equality rows: Lambda (target - sigma), i.e. the midpoint of the two
    velocity bounds (equal unless min != max was set at run time); one side if the other is
    open; the current velocity (no request) if both are open."""
    low_ok, high_ok = np.abs(lower) < UNBOUNDED, np.abs(upper) < UNBOUNDED
    return np.where(low_ok & high_ok, 0.5 * (lower + upper), np.where(low_ok, lower, np.where(high_ok, upper, current)))


class ReversePriorityReference:
    """Runs a hierarchy's RP recursion in numpy (same inputs and outputs as the C step)."""

    def __init__(self, hierarchy: Hierarchy) -> None:
        self.hierarchy = hierarchy
        self.stages = stages(hierarchy)
        self._offsets = {p.name: p.offset for p in hierarchy.parameters.parameters}
        self._weights = np.array([w for level in hierarchy.levels for w in level.weights])
        self._task_offset = {t.name: t.offset for t in hierarchy.tasks}

    def _param(self, params: np.ndarray, name: str, index: int = 0) -> float:
        return float(params[self._offsets[name] + index])

    def solve(self, q, q_v, qdot_prev, params) -> RPResult:
        h = self.hierarchy
        n, rows = h.n, h.rows
        params = np.asarray(params, dtype=float)
        data = evaluate_problem(h, q, q_v, qdot_prev, params)
        A, vel_lower, vel_upper = data.A, data.vel_lower, data.vel_upper
        qdot_lower, qdot_upper = data.qdot_lower, data.qdot_upper
        sigma, sigma_lower, sigma_upper = data.sigma, data.sigma_lower, data.sigma_upper
        lam = self._param(params, LAMBDA)
        mu = self._param(params, DAMPING)
        eps = self._param(params, THRESHOLD)
        blend = self._param(params, BLEND) != 0.0

        qdot = lam * np.asarray(qdot_prev, dtype=float)  # eq. (15)
        G = np.zeros((n, n))  # rows every stage above must respect: equality and active rows
        partial: list[tuple[np.ndarray, float]] = []  # partly active rows (c, h), blended
        h_lower, h_upper = np.zeros(rows), np.zeros(rows)
        hj_lower, hj_upper = np.zeros(n), np.zeros(n)
        damped_levels: set[int] = set()
        computed = 0

        def gain(J: np.ndarray) -> tuple[np.ndarray, bool]:
            """K = sum_S w_S T_S (J T_S)^#d (see the module docstring)."""
            K = np.zeros((n, J.shape[0]))
            damped = False
            for subset in range(1 << len(partial)):
                weight = 1.0
                G_stage = G + J.T @ J
                for i, (c_i, h_i) in enumerate(partial):
                    if (subset >> i) & 1:
                        weight *= h_i
                        G_stage = G_stage + np.outer(c_i, c_i)
                    else:
                        weight *= 1.0 - h_i
                if weight == 0.0:
                    continue
                F, damped_f = damped_gram_inverse(G_stage, eps, mu)
                T = F @ J.T
                M_inv, damped_m = damped_inverse(J @ T, eps, mu)
                K += weight * (T @ M_inv)
                damped = damped or damped_f or damped_m
            return K, damped

        for stage in reversed(self.stages):  # lowest priority first
            if stage.kind == EQUALITY:
                index = list(stage.rows)
                root = np.sqrt(self._weights[index])
                J = root[:, None] * A[index]
                desired = equality_velocity(vel_lower[index], vel_upper[index], A[index] @ qdot)
                error = root * (desired - A[index] @ qdot)
                K, damped = gain(J)
                qdot = qdot + K @ error  # eq. (12)
                G = G + J.T @ J
                computed += 1
                if damped:
                    damped_levels.add(stage.level)
                continue

            if stage.kind == JOINT:
                j = stage.rows[0]
                c = np.eye(n)[j]
                buffer = self._param(params, JOINT_BUFFER, j)
                # Joint safety bounds are velocity bounds already (they shrink near a position
                # or torque limit): only the velocity part h_V of the activation applies.
                sides: list[tuple[float, float | None, float, int]] = [
                    (qdot_lower[j], None, buffer, -1),
                    (qdot_upper[j], None, buffer, +1),
                ]
            else:
                r, task = stage.rows[0], str(stage.task)  # a range stage names its task
                c = A[r]
                i = r - self._task_offset[task]
                beta_p = self._param(params, task + ACTIVATION_SUFFIX, i)
                beta_v = self._param(params, task + DEACTIVATION_SUFFIX, i)
                sides = []
                if sigma_lower[r] > -UNBOUNDED:
                    sides.append((vel_lower[r], ramp(sigma_lower[r] - sigma[r], beta_p), beta_v, -1))
                if sigma_upper[r] < UNBOUNDED:
                    sides.append((vel_upper[r], ramp(sigma[r] - sigma_upper[r], beta_p), beta_v, +1))

            def activation(side, xd):
                bound, h_p, beta, sign = side
                return (1.0 if h_p is None else h_p) * ramp(sign * (xd - bound), beta)

            xd = float(c @ qdot)
            if all(activation(side, xd) == 0.0 for side in sides):
                continue  # inactive: no change, no row in J_RA for the stages above
            K, damped = gain(c[None, :])
            computed += 1
            if damped:
                damped_levels.add(stage.level)
            h_max = 0.0
            for side in sides:  # lower side first, then upper with the updated nominal
                xd = float(c @ qdot)
                h_side = activation(side, xd)
                if h_side > 0.0:
                    qdot = qdot + K[:, 0] * (h_side * (side[0] - xd))  # eq. (20)
                h_max = max(h_max, h_side)
                target = (hj_lower, hj_upper) if stage.kind == JOINT else (h_lower, h_upper)
                target[0 if side[3] < 0 else 1][stage.rows[0]] = h_side
            if h_max > 0.0 and not blend:
                h_max = 1.0  # the paper's switch: in J_RA once h > 0
            if 0.0 < h_max < 1.0 and len(partial) < MAX_PARTIAL:
                partial.append((c.copy(), h_max))
            elif h_max >= 0.5:
                G = G + np.outer(c, c)

        status = 0
        levels = tuple(
            2 if (k + 1) in damped_levels or (k == 0 and 0 in damped_levels) else 1 for k in range(len(h.levels))
        )
        if not np.all(np.isfinite(qdot)):
            status = 1
            qdot = np.clip(np.zeros(n), qdot_lower, qdot_upper)
        # The safety net: rank conflicts or damping can leave a joint slightly outside its
        # bounds after its own constraint stage; the command never does.
        qdot = np.clip(qdot, qdot_lower, qdot_upper)
        achieved = A @ qdot
        slack = achieved - np.clip(achieved, vel_lower, vel_upper)
        return RPResult(qdot, status, levels, slack, h_lower, h_upper, hj_lower, hj_upper, computed)
