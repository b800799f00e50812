"""The joint safety bounds of Sec. III-D as a closed loop: q_v driven by the bounds alone."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from taskdsl.levels import joint_velocity_bounds

T = 0.002


@pytest.fixture(scope="module")
def bounds():
    q, q_v, qdot_prev, stiffness, lo, hi, v, a, tau = (
        ca.SX.sym(name) for name in ("q", "qv", "qd", "k", "lo", "hi", "v", "a", "tau")
    )
    lower, upper = joint_velocity_bounds(q, q_v, qdot_prev, T, stiffness, lo, hi, v, a, tau)
    return ca.Function("bounds", [q, q_v, qdot_prev, stiffness, lo, hi, v, a, tau], [lower, upper])


@pytest.mark.parametrize(
    "v_max,a_max,start", [(0.35, 17.45, 1.5), (3.0, np.radians(600.0), 1.234567), (3.0, np.radians(600.0), 1.9)]
)
@pytest.mark.parametrize("push", ["up", "down"])
def test_pushing_into_a_limit_respects_position_velocity_and_acceleration(bounds, push, v_max, a_max, start):
    """Always command the extreme bound: q_v must stop at the limit without exceeding the
    velocity or the acceleration limit, also in the step that lands on the limit (the
    braking term is the exact discrete staircase; the smooth one braked up to 12.5 % harder
    there, the continuous sqrt(2 a d) up to 100 %)."""
    limit = 2.0
    q_v, qdot = start if push == "up" else -start, 0.0
    for _ in range(2000):
        lower, upper = (float(x) for x in bounds(q_v, q_v, qdot, 200.0, -limit, limit, v_max, a_max, 15.0))
        assert lower <= upper
        command = upper if push == "up" else lower
        assert abs(command - qdot) <= a_max * T * (1 + 1e-9)
        assert abs(command) <= v_max + 1e-12
        q_v += T * command
        qdot = command
        assert -limit - 1e-12 <= q_v <= limit + 1e-12
    assert abs(abs(q_v) - limit) < 1e-6 and abs(qdot) < 1e-6


def test_torque_window_follows_the_measured_position(bounds):
    lower, upper = (float(x) for x in bounds(0.0, 0.0, 0.0, 200.0, -2.0, 2.0, 10.0, 1e4, 15.0))
    assert upper == pytest.approx(15.0 / 200.0 / T) or upper == pytest.approx(10.0)
    # q_v already at the torque edge: it may not move further out
    lower, upper = (float(x) for x in bounds(0.0, 15.0 / 200.0, 0.0, 200.0, -2.0, 2.0, 10.0, 1e4, 15.0))
    assert upper == pytest.approx(0.0, abs=1e-12) and lower < 0


def test_empty_windows_collapse_to_a_point_never_to_an_empty_interval(bounds):
    rng = np.random.default_rng(0)
    for _ in range(2000):
        q, q_v = rng.uniform(-3, 3, 2)
        lower, upper = (float(x) for x in bounds(q, q_v, rng.uniform(-1, 1), 200.0, -2.0, 2.0, 0.35, 17.45, 15.0))
        assert lower <= upper and np.isfinite(lower) and np.isfinite(upper)
