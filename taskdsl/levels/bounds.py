"""Joint safety bounds on qdot_v: the hard, highest-priority level (Lutscher & Cheng, Sec. III-D).

Static torque limits become dynamic position limits of q_v around the measured q:

    q_hat_min = max(q - K^-1 tau_max, q_min),   q_hat_max = min(q + K^-1 tau_max, q_max)

and position, velocity, acceleration and torque limits are shaped into velocity bounds:

    qdot_M = min((q_hat_max - q_v) / T, v_max, sqrt(2 a_max (q_hat_max - q_v)))
    qdot_m = max((q_hat_min - q_v) / T, -v_max, -sqrt(2 a_max (q_v - q_hat_min)))

(the paper writes q for the virtual position in these bounds; the integrated quantity is
q_v, so q_v is used). The braking term sqrt(2 a d) is the continuous-time one; at a step T
it lets q_v arrive at a limit with up to a T / 2 too much speed, which then must be dropped
in one step (measured: 35 rad/s^2 against a 17.45 limit). The discrete-time version is the
largest speed from which braking by s = a T per step stops within d: with D = d / T and
m = floor(sqrt(1/4 + 2 D / s) - 1/2) full braking steps, v = D / (m + 1) + s m / 2 (the
staircase v, v - s, ..., v - m s, 0 covers exactly d). It is exact, so a command inside
it can always brake in time (the smooth a T (sqrt(1/4 + 2 D / s) - 1/2) through the
integer points overestimated between them: up to 12.5 % harder braking in the step that
landed on the limit). Two additions make the bounds well
defined every step:

* the acceleration of q_v itself is bounded by intersecting with
  [qdot_prev - a_max T, qdot_prev + a_max T];
* when the windows do not intersect (the measured q was pushed so far that the torque
  window lies out of reach, or q_v is outside its range), position and torque safety wins:
  the bound collapses to the point of the velocity window nearest to the acceleration window,
  never to an empty interval.

The generated C computes these bounds joint by joint with the same operations in the same
order (``joint_velocity_bounds`` in codegen/templates/_core.c.j2; bit for bit,
tests/codegen/test_joint_bounds_c.py), so the constants below are written as the products
the C uses. It skips the braking term where that cannot bind: the staircase's speed is
above s (w - 1/2) with w = sqrt(1/4 + 2 D / s) - 1/2 (for a floor m of w, D / (m + 1) >=
s w / 2 and s m / 2 > s (w - 1) / 2), so it is at least v_max where 2 D s >= (v_max + s)^2,
and then the velocity limit clips the bound anyway. That is most joints at most steps (on
Table II: more than 4 mrad from the window's edge), and the braking term's square root, floor
and two divisions are most of the bounds' cost.
"""

from __future__ import annotations

import casadi as ca


def joint_velocity_bounds(
    q: ca.SX,
    q_v: ca.SX,
    qdot_prev: ca.SX,
    period: float,
    stiffness: ca.SX,
    position_lower: ca.SX,
    position_upper: ca.SX,
    velocity: ca.SX,
    acceleration: ca.SX,
    torque: ca.SX,
) -> tuple[ca.SX, ca.SX]:
    """Lower and upper bounds on qdot_v (n x 1 each), lower <= upper always."""
    # Limits are runtime parameters: a negative one (a caller's mistake) counts as zero, and
    # a stiffness below 1e-9 Nm/rad as 1e-9, so the bounds stay ordered and finite.
    velocity, acceleration, torque = ca.fmax(velocity, 0), ca.fmax(acceleration, 0), ca.fmax(torque, 0)
    stiffness = ca.fmax(stiffness, 1e-9)
    reach = torque / stiffness
    q_hat_min = ca.fmax(q - reach, position_lower)
    q_hat_max = ca.fmin(q + reach, position_upper)

    # Times the rate rather than over the period: a division costs several multiplications in
    # the control step (the period is a compile-time constant).
    rate = 1.0 / period
    step, half_step = acceleration * period, acceleration * (0.5 * period)
    upper = ca.fmin((q_hat_max - q_v) * rate, _braking_velocity(q_hat_max - q_v, step, half_step, rate))
    lower = ca.fmax((q_hat_min - q_v) * rate, -_braking_velocity(q_v - q_hat_min, step, half_step, rate))
    upper = ca.fmin(ca.fmax(upper, -velocity), velocity)
    lower = ca.fmin(ca.fmax(lower, -velocity), velocity)
    # An empty window (q_hat_min > q_hat_max): stop at its middle rather than fail.
    middle = 0.5 * (lower + upper)
    empty = lower > upper
    lower = ca.if_else(empty, middle, lower)
    upper = ca.if_else(empty, middle, upper)

    accel_lower, accel_upper = qdot_prev - step, qdot_prev + step
    return ca.fmin(ca.fmax(lower, accel_lower), upper), ca.fmax(ca.fmin(upper, accel_upper), lower)


def _braking_velocity(distance: ca.SX, step: ca.SX, half_step: ca.SX, rate: float) -> ca.SX:
    """Largest speed that stops within ``distance`` when slowing by ``step`` = a T per step of
    T = 1 / ``rate`` (exact)."""
    ahead = ca.fmax(distance, 0)
    travel = ahead * rate  # D: the distance in steps of T, as a speed
    # A zero acceleration limit: no braking steps are possible, the speed is ~0 (never NaN).
    full_steps = ca.floor(ca.fmin(ca.sqrt(0.25 + ahead * (2.0 * rate) / ca.fmax(step, 1e-300)) - 0.5, 1e15))
    return travel / (full_steps + 1) + half_step * full_steps
