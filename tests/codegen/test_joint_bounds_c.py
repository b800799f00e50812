"""The generated C's joint safety bounds against the symbolic ones (taskdsl.levels.bounds).

The C evaluates them joint by joint and skips the braking term where it cannot bind; the
results must be the problem function's bit for bit, on both sides of that test and across
rates and limits (codegen/templates/_core.c.j2, ``joint_velocity_bounds``).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from taskdsl import pipeline
from taskdsl.levels import evaluate_problem
from taskdsl.levels.bounds import _braking_velocity
from taskdsl.runtime.controller import Controller
from taskdsl.spec.load import loads_spec
from tests.conftest import SPECS

# 333 Hz: a period and a rate that are not round in binary; per-joint limits of all sizes (SI units).
ODD_RATE = """taskdsl: 1
name: bounds_odd_rate
robot: lwr4
controller: {rate: 333 Hz, stiffness: [50, 80, 120, 200, 300, 500, 1000]}
limits:
  position: [-100 deg, 110 deg]
  velocity: [0.09, 0.17, 0.35, 0.7, 1.4, 2.8, 5.6]
  acceleration: [0.9, 1.7, 5.2, 17.5, 52, 175, 520]
  torque: [1, 3, 5, 10, 20, 40, 80]
tasks:
  - {name: posture, priority: 1, type: joint_position, target: 0, gain: 1}
"""


def _braking_skipped(distance, step, velocity, rate):
    """The C's test that the braking term cannot bind (joint_velocity_bounds' can_skip and far), in numpy."""
    far = (velocity + step) * (velocity + step) * (1.0 + 1e-9)
    return (
        (step >= 1e-300)
        & (velocity <= 1e12 * step)
        & (far <= 1e308)
        & (np.maximum(distance, 0.0) * (2.0 * rate) * step >= far)
    )


def _states(rng, hierarchy, p, count):
    """Random states, a third of them within reach of a position limit, with the limits scaled
    (some to zero, some negative: clamped to zero) in a fifth of them."""
    n = hierarchy.n
    offset = {x.name: (x.offset, x.size) for x in hierarchy.parameters.parameters}
    lower = p[offset["limits.position_lower"][0] :][:n]
    upper = p[offset["limits.position_upper"][0] :][:n]
    velocity = p[offset["limits.velocity"][0] :][:n]
    step = p[offset["limits.acceleration"][0] :][:n] * hierarchy.period
    reach = p[offset["limits.torque"][0] :][:n] / p[offset["controller.stiffness"][0] :][:n]
    threshold = (velocity + step) ** 2 / (2.0 * step) * hierarchy.period  # the skip's edge, as a distance
    for k in range(count):
        params = p.copy()
        if k % 5 == 4:
            for name in ("limits.velocity", "limits.acceleration", "limits.torque", "controller.stiffness"):
                start, size = offset[name]
                params[start : start + size] *= rng.choice([0.0, 1e-12, 0.1, 1.0, 10.0, -1.0], size)
        q = rng.uniform(lower - 0.2, upper + 0.2)
        if k % 3 == 0:  # q_v a few steps of braking from a limit
            edge = np.where(rng.random(n) < 0.5, lower, upper)
            q_v = edge - np.sign(edge) * rng.uniform(-1e-3, 2e-2, n)
        elif k % 3 == 1:  # around the skip's edge below the torque window's top
            q_v = np.minimum(q + reach, upper) - threshold * rng.uniform(0.2, 1.5, n)
        else:
            q_v = q + rng.uniform(-0.15, 0.15, n)
        yield q, q_v, rng.uniform(-1.0, 1.0, n), params


@pytest.mark.parametrize("source", ["table2", "odd_rate"])
def test_c_joint_bounds_are_the_problem_functions_bit_for_bit(source, tmp_path):
    spec = pipeline.load(SPECS / "table2_point_to_point.yaml") if source == "table2" else loads_spec(ODD_RATE, "<t>")
    pipeline.compile(spec, tmp_path / "out")
    controller = Controller(tmp_path / "out")
    robot, kinematics = pipeline.bind(spec)
    hierarchy = pipeline.lower(spec, robot, kinematics)
    rng = np.random.default_rng(11)
    rate = 1.0 / hierarchy.period
    offset = {x.name: x.offset for x in hierarchy.parameters.parameters}
    skipped = braked = 0
    for q, q_v, qdot_prev, params in _states(rng, hierarchy, controller.params.copy(), 3000):
        controller.params = params
        controller.qdot_prev = qdot_prev
        result = controller.step(q, q_v)
        want = evaluate_problem(hierarchy, q, q_v, qdot_prev, params)
        got = np.concatenate([result.joint_velocity_lower, result.joint_velocity_upper])
        expected = np.concatenate([want.qdot_lower, want.qdot_upper]).astype(float)
        assert np.array_equal(got.view(np.int64), expected.view(np.int64)), (q, q_v, qdot_prev, got, expected)
        # Which braking terms the C skipped (the upper side's distance; the lower side is alike).
        n = hierarchy.n
        velocity = np.maximum(params[offset["limits.velocity"] :][:n], 0.0)
        step = np.maximum(params[offset["limits.acceleration"] :][:n], 0.0) * hierarchy.period
        reach = np.maximum(params[offset["limits.torque"] :][:n], 0.0) / np.maximum(
            params[offset["controller.stiffness"] :][:n], 1e-9
        )
        distance = np.minimum(q + reach, params[offset["limits.position_upper"] :][:n]) - q_v
        skip = _braking_skipped(distance, step, velocity, rate)
        skipped += int(skip.sum())
        braked += int((~skip).sum())
    assert skipped > 1000 and braked > 1000  # both branches of the C, many times


def test_the_skipped_braking_term_is_above_the_velocity_limit_at_the_skips_edge():
    """Where the C skips the braking term (2 D s >= (v_max + s)^2 (1 + 1e-9)), the symbolic term
    is >= v_max: at the edge, over 10 decades of v_max and of s, and at the 1e15 cap of w."""
    distance, step = ca.SX.sym("d"), ca.SX.sym("s")
    rates = (500.0, 333.0, 1000.0 / 3.0, 8000.0)
    rng = np.random.default_rng(5)
    for rate in rates:
        period = 1.0 / rate
        braking = ca.Function("b", [distance, step], [_braking_velocity(distance, step, step * 0.5, rate)])
        v = 10.0 ** rng.uniform(-6, 4, 4000)
        s = np.minimum(10.0 ** rng.uniform(-8, 2, 4000), 1e3)
        s = np.maximum(s, v * 1e-12)  # v_max <= 1e12 s, or the C brakes
        edge = (v + s) ** 2 * (1.0 + 1e-9) / (2.0 * s) * period  # the smallest skipped distance
        d = edge * rng.choice([1.0, 1.0 + 1e-15, 1.0 + 1e-12, 1.0 + 1e-6, 1e10, 1e40], 4000)  # 1e40: w > 1e15
        skipped = _braking_skipped(d, s, v, rate)  # the edge itself, by rounding, either way
        assert skipped.mean() > 0.6
        got = np.array(braking(d, s)).ravel()
        assert (got[skipped] >= v[skipped]).all()
