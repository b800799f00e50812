"""The joint impedance plant and the runner, without a compiled controller.

These pin down the physics the experiments rest on: the impedance holds a pose, pressing
with q_v = q + K^-1 J^T f gives the force f at the tool (measured from MuJoCo's contacts
and estimated by (J^T)^+ K (q_v - q)), disturbances act in their windows only, and an
unstable run stops with a clear message and keeps its log.
"""

from __future__ import annotations

import textwrap

import numpy as np
import pinocchio as pin
import pytest

from taskdsl.errors import SimulationError
from taskdsl.sim.arm import ImpedanceArm
from taskdsl.sim.log import SimLog
from taskdsl.sim.loop import ImpedanceLoop
from taskdsl.sim.measurements import static_wrench_estimate
from taskdsl.sim.run import simulate
from taskdsl.sim.scene import build_scene, scene_of
from tests.sim.conftest import Q_FRONT, HoldController, scene_spec

K = 200.0
PERIOD = 0.002


def _arm(spec, robot) -> ImpedanceArm:
    scene = build_scene(spec, robot, control_rate=1 / PERIOD)
    return ImpedanceArm(scene, np.full(7, K), PERIOD, scene_of(spec).disturbances)


def _hold(arm: ImpedanceArm, q_v: np.ndarray, seconds: float) -> ImpedanceLoop:
    """The arm held at the fixed set point ``q_v`` for ``seconds`` (the loop has the log)."""
    steps = int(round(seconds / PERIOD))
    loop = ImpedanceLoop(arm, HoldController(), steps, q_v)
    loop.run(0, steps)
    return loop


@pytest.mark.parametrize("q0", [Q_FRONT, np.radians([-60, 45, 30, -70, -20, 90, 10])], ids=["front", "side"])
def test_impedance_holds_a_pose(robot, q0):
    """q_v fixed at q0: gravity is compensated, the arm drifts less than 1e-6 rad in 2 s."""
    arm = _arm(scene_spec("tool: {frame: tool, type: sphere, size: 0.02}\n"), robot)
    arm.reset(q0)
    loop = _hold(arm, q0, 2.0)
    assert loop.rows == 1000
    drift = max(np.abs(loop.q - q0).max(), np.abs(arm.q - q0).max())
    assert drift < 1e-6


def _wall_in_front(robot, q0, friction=0.0, extra=""):
    """A box whose -x face touches the tool sphere (radius 0.02) at q0 (``extra``: more scene keys)."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q0)
    p = data.oMf[robot.model.getFrameId("tool")].translation
    return scene_spec(
        textwrap.dedent(
            f"""\
        tool: {{frame: tool, type: sphere, size: 0.02}}
        obstacles:
          - {{name: wall, type: box, position: [{p[0] + 0.12}, {p[1]}, {p[2]}], size: [0.1, 0.3, 0.3],
             friction: {friction}}}
        """
        )
        + extra
    )


@pytest.mark.parametrize("force", [5.0, 8.0, 10.0])
def test_pressing_gives_the_commanded_force(robot, force):
    """q_v = q + K^-1 J^T f against a wall: the measured contact force is f within 2 %."""
    q0 = Q_FRONT
    jac = pin.computeFrameJacobian(
        robot.model,
        robot.model.createData(),
        q0,
        robot.model.getFrameId("tool"),
        pin.ReferenceFrame.LOCAL_WORLD_ALIGNED,
    )
    f = np.array([force, 0, 0, 0, 0, 0])
    q_v = q0 + jac.T @ f / K
    # With friction (a table-like 0.5) the wall holds the tool tangentially as well; on a
    # frictionless wall the soft contact's sub-millimetre give lets the arm relax by about
    # 2 % of f (the estimate below still matches the measurement then).
    arm = _arm(_wall_in_front(robot, q0, friction=0.5), robot)
    arm.reset(q0)
    _hold(arm, q_v, 1.0)
    measured = arm.contact_wrench()
    # The tool's force/torque sensors and the sum over its contacts agree.
    assert measured == pytest.approx(arm.contact_wrench_from_contacts(), abs=1e-9)
    assert measured[0] == pytest.approx(force, rel=0.02)
    assert np.abs(measured[1:3]).max() < 0.02 * force
    # The static estimate of the controller's wrench task agrees at the measured q.
    estimate = static_wrench_estimate(robot, "tool", arm.q[None], (K * (q_v - arm.q))[None])[0]
    assert estimate[:3] == pytest.approx(measured[:3], abs=0.005 * force)


def test_disturbance_acts_in_its_window(robot):
    spec = scene_spec(
        """\
        disturbances:
          - {body: link7, force: [0, 20 N, 0], start: 0.2 s, end: 0.4 s}
        """
    )
    arm = _arm(spec, robot)
    arm.reset(Q_FRONT)
    steps = int(0.8 / PERIOD)
    loop = ImpedanceLoop(arm, HoldController(), steps, Q_FRONT)
    pushed = []
    for k in range(steps):
        arm.apply_disturbances(k * PERIOD)
        pushed.append(arm.data.xfrc_applied[arm.scene.disturbance_bodies[0], 1])
        loop.run(k, k + 1)
    pushed = np.array(pushed)
    t = np.arange(len(pushed)) * PERIOD
    inside = (t >= 0.2 - 1e-9) & (t < 0.4 - 1e-9)
    assert np.all(pushed[inside] == 20.0) and np.all(pushed[~inside] == 0.0)


def test_simulate_logs_every_step(robot, tmp_path):
    """A run with a stand-in controller: shapes, times, files, the wrench of a pressing arm."""
    initial = ", ".join(repr(float(v)) for v in Q_FRONT)
    spec = _wall_in_front(robot, Q_FRONT, friction=0.1, extra=f"initial: [{initial}]\nduration: 1 s\n")
    jac = pin.computeFrameJacobian(
        robot.model,
        robot.model.createData(),
        Q_FRONT,
        robot.model.getFrameId("tool"),
        pin.ReferenceFrame.LOCAL_WORLD_ALIGNED,
    )
    push = jac.T @ np.array([8.0, 0, 0, 0, 0, 0]) / K / 0.1  # reach the offset in 0.1 s

    controller = HoldController(qdot_v=lambda k, q, q_v: push if k < 50 else np.zeros(7))
    result = simulate(spec, controller, robot, out_dir=tmp_path, progress=False)
    log = result.log
    assert len(log) == 500 and result.completed
    assert np.allclose(np.diff(log.t), PERIOD)
    assert np.allclose(log["q_v"][1:], log["q_v"][:-1] + PERIOD * log["qdot_v"][:-1])
    assert log["wrench_measured"][-1, 0] == pytest.approx(8.0, rel=0.03)
    assert log["wrench_estimate"][-1, 0] == pytest.approx(8.0, rel=0.03)
    assert np.allclose(log["tau_impedance"][-1], K * (log["q_v"][-1] - log["q"][-1]), atol=1e-9)
    saved = SimLog.load(tmp_path)
    assert set(saved.arrays) == set(log.arrays) and saved.meta["completed"] is True
    assert (tmp_path / "log.csv").read_text().splitlines()[0].startswith("t,q[joint1],")
    assert result.realtime_factor > 1.0


def _unstable_spec():
    # A joint stiffness far beyond what a 2 ms torque hold can stabilize on the light wrist.
    from taskdsl.spec import loads_spec

    return loads_spec(
        """\
taskdsl: 1
name: unstable
robot: lwr4
controller: {rate: 500 Hz, stiffness: 100000 Nm/rad}
tasks:
  - {name: hold, type: joint_position, target: initial, gain: 1}
scene:
  initial: [29 deg, -8 deg, 27 deg, 83 deg, 86 deg, 56 deg, -89 deg]
  duration: 2 s
  disturbances:
    - {body: link7, force: [5 N, 0, 0], start: 0.1 s, end: 0.2 s}
""",
        "unstable.yaml",
    )


def test_unstable_run_stops_and_keeps_its_log(robot, tmp_path):
    with pytest.raises(SimulationError, match=r"went unstable at t = 0\.\d+ s: .*the log up to then is in") as info:
        simulate(_unstable_spec(), HoldController(), robot, out_dir=tmp_path, progress=False)
    log = info.value.log
    assert 50 < len(log) < 1000 and log.meta["completed"] is False
    assert "went unstable" in log.meta["error"]
    saved = SimLog.load(tmp_path)
    assert len(saved) == len(log) and np.array_equal(saved["q"], log["q"])


def test_non_finite_controller_output_stops_the_run(robot, tmp_path):
    bad = HoldController(qdot_v=lambda k, q, q_v: np.full(7, np.nan) if k == 10 else np.zeros(7))
    spec = scene_spec("duration: 1 s\n")
    with pytest.raises(SimulationError, match=r"non-finite qdot_v at t = 0\.020 s"):
        simulate(spec, bad, robot, out_dir=tmp_path, progress=False)
    assert len(SimLog.load(tmp_path)) == 11
