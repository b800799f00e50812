"""Issue 4's "Done when", checked on the simulation logs of the shipped specs.

Each spec is compiled and simulated once per test session (``runs`` fixture); the tests
then only read its log. The measures and tolerances are stated where they are used.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from taskdsl import pipeline
from taskdsl.model import load_robot
from taskdsl.sim.log import SimLog
from taskdsl.sim.run import simulate
from taskdsl.sim.summary import joint_acceleration

SPECS = Path(__file__).resolve().parents[2] / "specs"
TABLE2 = ("table2_point_to_point", "table2_point_to_point_5nm")
WALL_X = 0.65  # the wall face of the Table II and Fig. 5 scenes, m
TOOL_RADIUS = 0.02

#: Joint speed below which the arm counts as at rest, rad/s (3 % of the 20 deg/s limit).
REST_SPEED = 0.01
#: Tolerance on the measured contact force at rest, N. The force task bounds the static
#: estimate h = (J^T)^+ K (q_v - q); at rest the measured contact force equals it up to the
#: contact model (MuJoCo's soft contact, 1 ms steps): 0.01 N here; 0.1 N (1 % of the upper
#: bound) leaves room for other machines' floating point without hiding a wrong force.
FORCE_TOL = 0.1


@pytest.fixture(scope="session")
def runs(tmp_path_factory):
    """runs(name) -> (SimLog, Spec, Robot) of ``specs/<name>.yaml``, simulated once per session."""
    root = tmp_path_factory.mktemp("experiments")
    cache: dict[str, tuple] = {}

    def get(name: str):
        if name not in cache:
            spec = pipeline.load(SPECS / f"{name}.yaml")
            controller = pipeline.compile(spec, root / name / "controller")
            robot = load_robot(spec.robot, spec.base_dir)
            result = simulate(spec, controller, robot, out_dir=root / name, progress=False)
            assert result.completed, result.log.meta["error"]
            cache[name] = (SimLog.load(root / name), spec, robot)
        return cache[name]

    return get


def _rest_time(log: SimLog) -> float:
    """When the arm comes to rest: after the last step with a joint faster than REST_SPEED."""
    moving = np.flatnonzero(np.abs(log["qdot_v"]).max(axis=1) > REST_SPEED)
    return float(log.t[moving[-1] + 1]) if moving.size else 0.0


def _settle_time(t: np.ndarray, error: np.ndarray, tol: float) -> float:
    """First time after which every column of ``error`` stays below ``tol`` (inf if never)."""
    outside = np.flatnonzero(np.any(np.abs(error) > tol, axis=1))
    if outside.size == 0:
        return float(t[0])
    return float(t[outside[-1] + 1]) if outside[-1] + 1 < len(t) else np.inf


# --- hard joint bounds ----------------------------------------------------------------------


@pytest.mark.parametrize("name", [*TABLE2, "table3_cup_holding", "fig5_rho0_decoupled"])
def test_hard_joint_bounds_hold(runs, name):
    """Position, velocity, acceleration of q_v and the static torque stay within the limits.

    The acceleration limit yields only where the controller's hard bounds pin qdot_v to a
    single value (lower == upper): the torque band q +- tau_max / K moves with the measured
    q, and when it has to drag q_v along faster than a_max allows, the torque limit wins. That
    is allowed on at most 0.1 % of the steps.
    """
    log = runs(name)[0]
    lim = log.meta["limits"]
    q_v, qdot_v = log["q_v"], log["qdot_v"]
    assert np.all(q_v >= np.asarray(lim["position_lower"]) - 1e-9)
    assert np.all(q_v <= np.asarray(lim["position_upper"]) + 1e-9)
    assert np.all(np.abs(qdot_v) <= np.asarray(lim["velocity"]) + 1e-9)
    assert np.all(qdot_v >= log["qdot_v_lower"] - 1e-9) and np.all(qdot_v <= log["qdot_v_upper"] + 1e-9)
    # tau_impedance[k] = K (q_v[k+1] - q[k]): the static torque commanded over each period.
    assert np.all(np.abs(log["tau_impedance"]) <= np.asarray(lim["torque"]) + 1e-6)
    acc = np.abs(joint_acceleration(log))
    over = acc > np.asarray(lim["acceleration"]) * (1 + 1e-9)
    pinned = np.isclose(log["qdot_v_lower"], log["qdot_v_upper"], rtol=0, atol=1e-12)
    assert not np.any(over & ~pinned), "acceleration limit violated although the bounds left room"
    assert over.any(axis=1).mean() <= 1e-3


# --- Table II -------------------------------------------------------------------------------


@pytest.mark.parametrize("name", TABLE2)
def test_table2_contact_force_within_bounds_at_rest(runs, name):
    """After the transient (the arm at rest), the measured force along x is in [5, 10] N.

    During the transient the force leaves its bounds, as in the paper's Fig. 4: the joint
    velocities saturate and the dynamic lag of q behind q_v adds to the static estimate.
    """
    log = runs(name)[0]
    t = log.t
    rest = _rest_time(log)
    assert rest < t[-1] - 1.5, f"the arm only comes to rest at {rest:.2f} s"
    settled = t >= rest + 0.2
    fx = log["wrench_measured"][settled, 0]
    assert fx.min() >= 5.0 - FORCE_TOL and fx.max() <= 10.0 + FORCE_TOL, (fx.min(), fx.max())
    # Pressing straight into a frictionless wall: no tangential force.
    assert np.abs(log["wrench_measured"][settled, 1:3]).max() < 0.05
    # The controller's own estimate agrees with the measurement at rest, up to the damping
    # force of the last creep of q toward q_v (q_v is at rest, q not quite: 0.13 N at 5 Nm).
    assert np.abs(log["wrench_estimate"][settled, 0] - fx).max() < 0.25


@pytest.mark.parametrize("name", TABLE2)
def test_table2_position_converges_in_y_z_while_x_stays_at_the_wall(runs, name):
    log = runs(name)[0]
    t = log.t
    value, target, _ = log.task("reach")
    tool = log["tool_position"]
    # y and z: the virtual and the physical tool end within 1 cm of the target.
    assert np.abs(value[-1, 1:] - target[-1, 1:]).max() < 0.01
    assert np.abs(tool[-1, 1:] - target[-1, 1:]).max() < 0.01
    # x: the goal (0.8 m) lies inside the wall; the tool never passes its face and rests on
    # it (the sphere's centre one radius in front), and the virtual tool stops short.
    assert tool[:, 0].max() < WALL_X - TOOL_RADIUS + 0.002
    at_rest = t >= _rest_time(log) + 0.2
    assert np.abs(tool[at_rest, 0] - (WALL_X - TOOL_RADIUS)).max() < 0.002
    assert value[:, 0].max() < 0.7


@pytest.mark.parametrize("name", TABLE2)
def test_table2_orientation_held(runs, name):
    value, lower, upper = runs(name)[0].task("keep_orientation")
    assert np.all(lower == 0) and np.all(upper == 0)
    assert np.abs(value).max() < 0.01  # rad, throughout
    assert np.abs(value[-1]).max() < 1e-3


@pytest.mark.parametrize("name", TABLE2)
def test_table2_controller_solves(runs, name):
    log = runs(name)[0]
    assert np.mean(log["status"] == 0) >= 0.99


def test_table2_torque_limit_becomes_the_bottleneck(runs):
    """5 Nm instead of 15 Nm: the torque bound is active for long and y/z converge later.

    Measure: the time after which the virtual y and z errors stay below 2 cm, and the time
    the largest static joint torque sits at the 5 Nm limit (>= 98 %).
    """
    fast, slow = runs(TABLE2[0])[0], runs(TABLE2[1])[0]

    def settle(log):
        value, target, _ = log.task("reach")
        return _settle_time(log.t, value[:, 1:] - target[:, 1:], 0.02)

    assert np.abs(fast["tau_impedance"]).max() > 6.0  # the 15 Nm run needs more than 5 Nm
    torque = np.abs(slow["tau_impedance"]).max(axis=1)
    assert torque.max() <= 5.0 + 1e-6
    assert np.count_nonzero(torque >= 0.98 * 5.0) / float(slow.meta["rate"]) > 1.0  # s at the limit
    assert settle(slow) > settle(fast) + 1.0, (settle(fast), settle(slow))


# --- Table III ------------------------------------------------------------------------------


def test_table3_box_holds_under_the_push(runs):
    """The virtual tool p(q_v) never leaves the box; the physical tool leaves it only by the
    impedance's deflection under the push (about F / k, a few mm), and springs back.

    Tolerances: 1 mm for the virtual tool (the range task is a hard inequality up to the
    discrete 2 ms step); 1 cm for the physical tool (21 N against a Cartesian stiffness of
    several kN/m at the box face).
    """
    log, spec, _ = runs("table3_cup_holding")
    t = log.t
    value, lower, upper = log.task("stay_in_box")
    tool = log["tool_position"]
    push = spec.scene.disturbances[0]
    pushing = (t >= push.start) & (t < push.end)
    assert np.all(value >= lower - 1e-3) and np.all(value <= upper + 1e-3)
    assert np.all(tool >= lower - 0.01) and np.all(tool <= upper + 0.01)
    # The push is real: the virtual tool reaches the +x and +y faces, the physical one is
    # pushed past them, and after the release both rest on the faces.
    assert value[pushing, 0].max() > upper[0, 0] - 2e-3 and value[pushing, 1].max() > upper[0, 1] - 2e-3
    assert (tool[pushing, :2] - upper[pushing, :2]).max() > 1e-3
    released = t >= push.end + 1.0
    assert np.abs(tool[released, :2] - value[released, :2]).max() < 1e-3


def test_table3_orientation_held(runs):
    value = runs("table3_cup_holding")[0].task("keep_orientation")[0]
    assert np.abs(value).max() < 1e-3


def test_table3_joint_torque_task_lets_the_arm_yield(runs):
    """The torque task (priority 3) pulls q_v toward q: the arm yields to the push instead
    of resisting it, until the box stops the virtual tool.

    Measure: while the virtual tool is at least 2 cm inside the box during the push, the
    largest static joint torque stays below a quarter of what holding the arm stiffly
    against the push would take (max |J^T F| at the initial configuration); after the
    release it returns to zero.
    """
    log, spec, robot = runs("table3_cup_holding")
    t = log.t
    value, lower, upper = log.task("stay_in_box")
    push = spec.scene.disturbances[0]
    q0 = log["q"][0]
    data = robot.model.createData()
    pin.computeJointJacobians(robot.model, data, q0)
    jac = pin.getFrameJacobian(
        robot.model, data, robot.model.getFrameId(push.body), pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    )
    stiff_hold = np.abs(jac[:3].T @ np.asarray(push.force)).max()
    inside = np.all((value - lower > 0.02) & (upper - value > 0.02), axis=1)
    yielding = (t >= push.start + 0.2) & (t < push.end) & inside
    assert yielding.sum() > 100  # a real stretch of the push
    assert np.abs(log["tau_impedance"][yielding]).max() < 0.25 * stiff_hold
    assert np.abs(log["tau_impedance"][-1]).max() < 0.05


# --- Fig. 5 ---------------------------------------------------------------------------------


def _chatter(log: SimLog, start: float) -> float:
    """Mean change of qdot_v per control step, sum over joints (rad/s), from ``start`` on."""
    qdot_v = log["qdot_v"][log.t >= start]
    return float(np.abs(np.diff(qdot_v, axis=0)).sum(axis=1).mean())


def test_fig5_rho0_is_unstable_and_decoupling_fixes_it(runs):
    """Fig. 5: with rho = 0 the conflicting force and x-position tasks make qdot_v chatter;
    without the x row of the position task the same run settles.

    Measure: the mean per-step change of qdot_v (summed over joints) from t = 6 s on, when
    the tool is in contact and the decoupled run has converged. A settled run changes qdot_v
    by well under 1e-3 rad/s per step; a chattering one by more than 1e-2 (at 0.35 rad/s
    velocity limits). Both runs keep the hard joint bounds.
    """
    unstable, stable = runs("fig5_rho0")[0], runs("fig5_rho0_decoupled")[0]
    c_unstable, c_stable = _chatter(unstable, 6.0), _chatter(stable, 6.0)
    assert c_unstable > 1e-2, c_unstable
    assert c_stable < 1e-3, c_stable
    assert c_unstable > 20 * c_stable
    # The rho = 0 run's qdot_v keeps flipping direction; the decoupled one comes to rest.
    assert np.abs(stable["qdot_v"][-1]).max() < 0.1
    lim = np.asarray(unstable.meta["limits"]["velocity"])
    assert np.all(np.abs(unstable["qdot_v"]) <= lim + 1e-9)
