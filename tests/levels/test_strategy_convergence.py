"""Every strategy, with its default settings, converges in closed loop and keeps every hard limit.

The loop runs without MuJoCo: the compiled step is called with the measured q and the
virtual q_v, q_v is integrated with the command, and q follows q_v through a first-order
lag q += LAG (q_v - q) per step (a stiff joint impedance that trails its set point, so the
torque limit K (q_v - q) matters). Per robot (the built-in LWR, the planar 6R arm of the RP
experiments, the three-link test arm with a prismatic joint) and per limit set (the
acceleration limit of an industrial arm, 600 deg/s^2 at 500 Hz, where a T = 0.021 rad/s;
a tight velocity limit; a tight torque limit), a reach task (priority 1, target: the tool
position at a goal configuration) and a posture task below it must give:

* the reach error falls to REACH_TOLERANCE within the bounded run;
* no hard limit is exceeded beyond LIMIT_TOLERANCE (relative): position of q_v, velocity
  |qdot_v|, acceleration |qdot_v[k] - qdot_v[k-1]| <= a T (from rest), static torque
  K (q_v[k+1] - q[k]) (the torque the next physics step sees); and the command lies in the
  joint safety box [qdot_lower, qdot_upper] that the step reports;
* every step reports status 0.

Before issue 11.4, reverse_priority's default joint buffer (0.1 rad/s > a T) stalled the LWR
0.7 m from its target with the acceleration limit exceeded, and the smooth braking term of
the joint bounds exceeded the acceleration limit by up to 12.5 % in the step landing on a
position limit, whatever the strategy.

Also here: ghc leaves lower tasks free while a higher range task is inactive (its rows are
activated as Flacco & De Luca's), checked against the cascade and against the reference.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from taskdsl import pipeline
from taskdsl.errors import SpecError
from taskdsl.runtime.reference_ghc import GhcReference
from taskdsl.spec.load import loads_spec
from tests.conftest import ROOT, SPECS

STRATEGIES = ("cascade", "hqp", "reverse_priority", "ghc")
LAG = 0.5  # q moves this fraction of the way to q_v per step
STEPS = 3000  # 6 s at 500 Hz
REACH_TOLERANCE = 1e-3  # m
LIMIT_TOLERANCE = 1e-9  # relative to 1 + the limit


@dataclass(frozen=True)
class Arm:
    robot: str  # the spec's robot entry
    frame: str
    subspace: str  # YAML list of the reach rows
    start: tuple[float, ...]
    goal: tuple[float, ...]


ARMS = {
    "lwr4": Arm(
        "lwr4", "tool", "[x, y, z]", (0.3, 0.5, 0.1, -1.2, 0.2, 0.6, 0.0), (-0.1, 0.9, 0.4, -0.8, -0.2, 0.9, 0.3)
    ),
    "planar6r": Arm(
        f"{{urdf: {SPECS / 'robots' / 'planar6r.urdf'}}}",
        "tool",
        "[x, y]",
        (0.0, 0.2, 0.3, -0.4, 0.2, -0.5),
        (0.3, -0.2, 0.6, -0.1, 0.5, -0.2),
    ),
    "three_link": Arm(
        f"{{urdf: {ROOT / 'tests' / 'model' / 'fixtures' / 'three_link.urdf'}}}",
        "ee",
        "[x, y, z]",
        (0.1, 0.3, -0.2, 0.0),
        (0.6, 0.3, 0.0, 0.0),
    ),
}
LIMITS = {
    "accel_600": "{acceleration: 600 deg/s^2}",  # a T = 0.021 rad/s at 500 Hz
    "tight_velocity": "{velocity: 10 deg/s}",
    "tight_torque": "{torque: 0.4 Nm}",  # |q_v - q| <= 2 mrad at K = 200 Nm/rad
}


def reach_spec(strategy: str, arm_name: str, limits: str) -> object:
    arm = ARMS[arm_name]
    aim = "[0, 0, 0]" if arm.subspace.count(",") == 2 else "[0, 0]"
    text = f"""taskdsl: 1
name: converge_{strategy}_{arm_name}_{limits}
robot: {arm.robot}
controller: {{rate: 500 Hz, stiffness: 200 Nm/rad, regularization: 0.01, strategy: {strategy}}}
limits: {LIMITS[limits]}
tasks:
  - {{name: reach, priority: 1, type: position, frame: {arm.frame}, subspace: {arm.subspace}, target: {aim}, gain: 3}}
  - {{name: posture, priority: 2, type: joint_position, target: 0, gain: 0.3}}
"""
    return loads_spec(text, f"<{arm_name}-{limits}>")


@dataclass
class Run:
    errors: np.ndarray  # reach error per step (m)
    excess: dict[str, float]  # largest relative excess per hard limit
    torque_used: float  # max |K (q_v - q)| / tau_max
    statuses: set[int]


def closed_loop(controller, q0: np.ndarray, steps: int = STEPS) -> Run:
    """The lagged closed loop described in the module docstring."""
    limit = lambda name: controller.parameter(name).ravel()  # noqa: E731
    lower, upper = limit("limits.position_lower"), limit("limits.position_upper")
    velocity, acceleration, torque, stiffness = (
        limit("limits.velocity"),
        limit("limits.acceleration"),
        limit("limits.torque"),
        limit("controller.stiffness"),
    )
    period = controller.period
    controller.reset(q0)
    q, q_v, previous = q0.copy(), q0.copy(), np.zeros_like(q0)
    excess = dict.fromkeys(("position", "velocity", "acceleration", "torque", "box"), 0.0)
    errors, statuses, torque_used = [], set(), 0.0

    def note(kind: str, amount: np.ndarray, bound: np.ndarray) -> None:
        excess[kind] = max(excess[kind], float(np.max(amount / (1.0 + np.abs(bound)))))

    for _ in range(steps):
        result = controller.step(q, q_v)
        statuses.add(result.status)
        reach = result.tasks["reach"]
        errors.append(float(np.linalg.norm(reach.value - reach.lower)))
        command = result.qdot_v.copy()
        box_lower, box_upper = result.joint_velocity_lower, result.joint_velocity_upper
        note(
            "box",
            np.maximum(box_lower - command, command - box_upper),
            np.maximum(np.abs(box_lower), np.abs(box_upper)),
        )
        note("velocity", np.abs(command) - velocity, velocity)
        note("acceleration", np.abs(command - previous) - acceleration * period, acceleration * period)
        q_v = q_v + period * command
        note("position", np.maximum(lower - q_v, q_v - upper), np.maximum(np.abs(lower), np.abs(upper)))
        tau = np.abs(stiffness * (q_v - q))
        note("torque", tau - torque, torque)
        torque_used = max(torque_used, float(np.max(tau / torque)))
        q = q + LAG * (q_v - q)
        previous = command
    return Run(np.array(errors), excess, torque_used, statuses)


def with_goal_target(controller, goal: np.ndarray) -> None:
    """Sets the reach target to the tool position at the goal configuration."""
    controller.reset(goal)
    controller.set_parameter("reach.min", controller.step(goal, goal).tasks["reach"].value)
    controller.set_parameter("reach.max", controller.parameter("reach.min"))


@pytest.mark.parametrize("limits", list(LIMITS))
@pytest.mark.parametrize("arm_name", list(ARMS))
@pytest.mark.parametrize("strategy", STRATEGIES)
def test_default_settings_converge_within_the_hard_limits(strategy, arm_name, limits, compiled):
    controller, _ = compiled(reach_spec(strategy, arm_name, limits))
    arm = ARMS[arm_name]
    with_goal_target(controller, np.array(arm.goal))
    run = closed_loop(controller, np.array(arm.start))
    assert run.statuses == {0}
    assert run.errors[0] > 0.05  # a real motion...
    assert run.errors[-1] < REACH_TOLERANCE, (run.errors[0], run.errors[-1], run.errors.min())  # ...that arrives
    for kind, amount in run.excess.items():
        assert amount <= LIMIT_TOLERANCE, (kind, amount)
    if limits == "tight_torque":
        # The torque limit shaped the motion: the joint bounds hold |K (q_v - q)| at 80 % of
        # it while the arm moves (measured on all three arms).
        assert run.torque_used > 0.75


def test_explicit_joint_buffer_wider_than_the_acceleration_step_is_refused():
    """reverse_priority joint_buffer 0.1 rad/s against a T = 0.021 rad/s: a located error at validate."""
    text = """taskdsl: 1
name: wide_buffer
robot: lwr4
controller:
  rate: 500 Hz
  strategy: reverse_priority
  reverse_priority: {joint_buffer: 0.1 rad/s}
limits: {acceleration: 600 deg/s^2}
tasks:
  - {name: reach, priority: 1, type: position, frame: tool, target: [0.4, 0.3, 0.6], gain: 3}
"""
    with pytest.raises(
        SpecError,
        match=r"wide_buffer\.yaml:7:\d+: reverse_priority joint_buffer 0\.1 rad/s is not below the acceleration step "
        r"a_max T = 0\.02094 rad/s of joint 0",
    ):
        pipeline.validate(loads_spec(text, "wide_buffer.yaml"))
    accepted = loads_spec(text.replace("0.1 rad/s", "0.01 rad/s"), "narrow_buffer.yaml")
    pipeline.validate(accepted)


def test_default_joint_buffer_follows_the_acceleration_step():
    from taskdsl.levels.reverse_priority import joint_buffers
    from taskdsl.spec.types import ReversePrioritySpec

    step = np.radians([600.0, 1e5]) / 500.0
    np.testing.assert_allclose(joint_buffers(ReversePrioritySpec(), step * 500.0, 1 / 500.0), [0.5 * step[0], 0.1])
    np.testing.assert_allclose(
        joint_buffers(ReversePrioritySpec(joint_buffer=0.01), step * 500.0, 1 / 500.0), [0.01, 0.01]
    )


RANGE_SPEC = """taskdsl: 1
name: inactive_range_{strategy}
robot: lwr4
controller: {{rate: 500 Hz, regularization: 0.01, strategy: {strategy}}}
tasks:
  - {{name: workspace, priority: 1, type: position, frame: tool, min: [-0.8, -0.8, 0.1], max: [0.8, 0.8, 1.1], gain: 3}}
  - {{name: reach, priority: 2, type: position, frame: tool, target: [0.45, 0.2, 0.5], gain: 3}}
  - {{name: posture, priority: 3, type: joint_position, target: 0, gain: 0.3}}
"""
RANGE_START = np.array([0.3, 0.5, 0.1, -1.2, 0.2, 0.6, 0.0])


@pytest.mark.parametrize("strategy", ["cascade", "ghc"])
def test_inactive_range_task_leaves_lower_tasks_free(strategy, compiled):
    """A higher range task whose bounds are not reached must not block the reach task below it
    (before: ghc stopped 1.13 m short, its projector removed the range's three directions)."""
    controller, _ = compiled(loads_spec(RANGE_SPEC.format(strategy=strategy), f"<range-{strategy}>"))
    controller.reset(RANGE_START)
    q = RANGE_START.copy()
    for _ in range(STEPS):
        result = controller.step(q, q)
        assert result.ok
        workspace = result.tasks["workspace"]
        assert np.all(workspace.value >= workspace.lower) and np.all(workspace.value <= workspace.upper)
        q = q + controller.period * result.qdot_v
    reach = result.tasks["reach"]
    assert np.linalg.norm(reach.value - reach.lower) < REACH_TOLERANCE


def test_ghc_range_activation_matches_the_reference(compiled):
    """The C activation and projectors equal the Python reference, with the range inactive,
    partly active (inside its buffer) and active (beyond a bound)."""
    spec = loads_spec(RANGE_SPEC.format(strategy="ghc"), "<range-ghc>")
    controller, hierarchy = compiled(spec)
    reference = GhcReference(hierarchy)
    rng = np.random.default_rng(3)
    seen = set()
    for k in range(60):
        q = RANGE_START + rng.uniform(-0.6, 0.6, 7)
        controller.params = controller.initial_parameters(q)
        z = controller.step(q, q).tasks["workspace"].value[2]
        # Move the z bound around the current height: inactive, inside the buffer, beyond it.
        offset = (-0.5, 0.05, -0.03)[k % 3]
        controller.set_parameter("workspace.min", [-0.8, -0.8, z + offset])
        controller.qdot_prev = np.zeros(7)
        params = controller.params.copy()
        result = controller.step(q, q, params)
        expected = reference.solve(q, q, np.zeros(7), params, 0.0)
        activation = reference.activation(params, result.sigma, result.sigma_lower, result.sigma_upper)[2]
        seen.add("inactive" if activation == 0.0 else "active" if activation == 1.0 else "partial")
        assert result.ok and expected.status == 0
        np.testing.assert_allclose(result.qdot_v, expected.qdot_v, atol=1e-6)
    assert seen == {"inactive", "partial", "active"}


@pytest.mark.parametrize("strategy", ["reverse_priority", "ghc"])
def test_table2_commands_stay_in_the_joint_safety_box(strategy, tmp_path):
    """Table II simulated with RP and GHC (MuJoCo): every command lies in the joint safety box,
    and the acceleration limit yields only where that box is pinned to one value (the torque
    band q +- tau_max / K drags q_v along faster than a_max: the torque limit wins), on at
    most 0.1 % of the steps, as for the cascade (tests/sim/test_experiments.py). Before
    issue 11.4: reverse_priority on 41 of 6000 steps (0.7 %), up to 25 rad/s^2 over."""
    import dataclasses

    from taskdsl.model import load_robot
    from taskdsl.sim.log import SimLog
    from taskdsl.sim.run import simulate
    from taskdsl.sim.summary import joint_acceleration

    base = pipeline.load(SPECS / "table2_point_to_point.yaml")
    spec = dataclasses.replace(
        base, name=f"table2_{strategy}", controller=dataclasses.replace(base.controller, strategy=strategy)
    )
    controller = pipeline.compile(spec, tmp_path / "controller")
    result = simulate(spec, controller, load_robot(spec.robot, spec.base_dir), out_dir=tmp_path, progress=False)
    assert result.completed, result.log.meta["error"]
    log = SimLog.load(tmp_path)
    qdot_v, lower, upper = log["qdot_v"], log["qdot_v_lower"], log["qdot_v_upper"]
    assert np.all(qdot_v >= lower - 1e-12) and np.all(qdot_v <= upper + 1e-12)
    over = np.abs(joint_acceleration(log)) > np.asarray(log.meta["limits"]["acceleration"]) * (1 + 1e-9)
    pinned = np.isclose(lower, upper, rtol=0, atol=1e-12)
    assert not np.any(over & ~pinned), "acceleration limit exceeded although the bounds left room"
    assert over.any(axis=1).mean() <= 1e-3
