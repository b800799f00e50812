"""Continuous joints in Pinocchio's form (nq = 2, nv = 1): the Kinova j2s6s200 of example-robot-data (three
continuous joints, 28 Collada meshes), unmodified.

The controller's q and q_v hold (cos, sin) of a continuous joint's angle; qdot_v, the bounds and the
Jacobians live in the tangent space; a continuous joint has no position limit unless the spec sets one
(then it bounds the angle measured within half a turn of the range's centre). The simulation reads
MuJoCo's hinge angle and hands it to ``<prefix>_step_angles``.
"""

from __future__ import annotations

import dataclasses
import subprocess
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from taskdsl import pipeline
from taskdsl.levels import evaluate_problem
from taskdsl.model import load_robot
from taskdsl.model.robot import UNLIMITED_RANGE
from taskdsl.runtime.reference import ReferenceSolver
from taskdsl.runtime.reference_hqp import HqpReference
from taskdsl.runtime.reference_rp import ReversePriorityReference
from taskdsl.sim.metrics import limit_violations, status_counts
from taskdsl.sim.run import simulate
from taskdsl.sim.scene import build_scene
from taskdsl.spec.types import SceneSpec, Spec, ToolSpec

CONTINUOUS = [0, 3, 5]  # the Kinova's continuous joints, in joint order
START = [3.0, 2.9, 1.3, -2.9, 1.4, 3.0]
# Across +-pi on the continuous joints: joint 0 from 3.0 to -2.9 is +0.38 rad the short way (-5.9 the long
# way), joint 3 from -2.9 to 2.9 is -0.48 rad (+5.8), joint 5 from 3.0 to 4.0 is +1.0 (no wrap needed).
TARGET = [-2.9, 2.9, 1.3, 2.9, 1.4, 4.0]


def _spec(tmp_path: Path, robots_dir: Path, *, strategy: str = "cascade", extra: str = "", limits: str = "") -> Path:
    path = tmp_path / f"kinova_{strategy}.yaml"
    path.write_text(
        f"taskdsl: 1\nname: kinova_turn_{strategy}\n"
        f"robot: {{urdf: {robots_dir / 'kinova_description/robots/kinova.urdf'}}}\n"
        f"controller: {{rate: 500 Hz, stiffness: 100 Nm/rad, strategy: {strategy}}}\n"
        f"limits: {{acceleration: 500 deg/s^2{limits}}}\n"
        "tasks:\n"
        f"  - {{name: turn, priority: 1, type: joint_position, target: {TARGET}, gain: 2}}\n"
        f"{extra}"
        f"scene: {{initial: {START}, duration: 4 s, timestep: 1 ms}}\n"
    )
    return path


@pytest.fixture(scope="module")
def kinova(robots_dir: Path, tmp_path_factory):
    folder = tmp_path_factory.mktemp("kinova")
    spec = pipeline.load(
        _spec(
            folder,
            robots_dir,
            extra="  - {name: reach, priority: 2, type: position, frame: j2s6s200_end_effector, "
            "target: [0.3, 0.1, 0.4], gain: 1}\n",
        )
    )
    robot, kinematics = pipeline.bind(spec)
    return spec, robot, pipeline.lower(spec, robot, kinematics), folder


def test_continuous_joints_are_unit_circle_joints_without_position_limit(kinova) -> None:
    spec, robot, hierarchy, _ = kinova
    assert (robot.nq, robot.nv, hierarchy.nq, hierarchy.n) == (9, 6, 9, 6)
    assert [i for i, c in enumerate(robot.continuous) if c] == CONTINUOUS
    config = robot.configuration_model
    assert config.nq == 9 and config.nv == 6
    assert [config.joints[config.getJointId(robot.joint_names[i])].shortname() for i in CONTINUOUS] == [
        "JointModelRUBZ"
    ] * 3
    unlimited = robot.position_upper >= UNLIMITED_RANGE
    assert unlimited.tolist() == [i in CONTINUOUS for i in range(6)]
    assert hierarchy.problem.size1_in(0) == hierarchy.problem.size1_in(1) == 9
    assert hierarchy.problem.size_out(0) == (hierarchy.rows, 6)  # A = d sigma / d v: tangent columns

    # One arm in three readings: MuJoCo's hinges and Pinocchio's angle chart take the angle, Pinocchio's
    # own model its (cos, sin); the tool is in the same place.
    scene = build_scene(
        Spec(
            name="t",
            tasks=(),
            robot=spec.robot,
            scene=SceneSpec(tool=ToolSpec("j2s6s200_end_effector", "sphere", (0.01,))),
        ),
        robot,
    )
    data = mujoco.MjData(scene.model)
    angles = np.array([4.0, 2.9, 1.3, -3.6, 1.4, 7.0])  # past pi on the continuous joints
    data.qpos[scene.qpos_adr] = angles
    mujoco.mj_forward(scene.model, data)
    frame = robot.frame_id("j2s6s200_end_effector")
    chart, own = robot.model.createData(), config.createData()
    pin.framesForwardKinematics(robot.model, chart, angles)
    pin.framesForwardKinematics(config, own, robot.configuration(angles))
    np.testing.assert_allclose(data.site_xpos[scene.tool_site], chart.oMf[frame].translation, atol=1e-9)
    np.testing.assert_allclose(own.oMf[frame].translation, chart.oMf[frame].translation, atol=1e-12)


def test_jacobians_are_tangent_derivatives_on_the_manifold(kinova) -> None:
    _, robot, hierarchy, _ = kinova
    config = robot.configuration_model
    p = np.array(hierarchy.initial(robot.configuration(START), hierarchy.parameters.defaults())).ravel()
    rng = np.random.default_rng(7)
    for _ in range(5):
        angles = rng.uniform(-4.0, 4.0, 6)
        q = robot.configuration(angles)
        q_v = pin.integrate(config, q, rng.uniform(-0.05, 0.05, 6))
        data = evaluate_problem(hierarchy, q, q_v, np.zeros(6), p)
        step = 1e-6
        numeric = np.column_stack(
            [
                (
                    evaluate_problem(hierarchy, q, pin.integrate(config, q_v, step * e), np.zeros(6), p).sigma
                    - evaluate_problem(hierarchy, q, pin.integrate(config, q_v, -step * e), np.zeros(6), p).sigma
                )
                / (2 * step)
                for e in np.eye(6)
            ]
        )
        np.testing.assert_allclose(data.A, numeric, atol=1e-7)
        # A whole turn of a continuous joint is the same configuration: nothing changes.
        turned = angles + 2 * np.pi * np.isin(np.arange(6), CONTINUOUS)
        again = evaluate_problem(hierarchy, robot.configuration(turned), q_v, np.zeros(6), p)
        np.testing.assert_allclose(again.A, data.A, atol=1e-12)
        np.testing.assert_allclose(again.qdot_upper, data.qdot_upper, atol=1e-9)


@pytest.mark.parametrize("strategy", ["cascade", "hqp", "ghc", "reverse_priority"])
def test_every_strategy_turns_across_pi_the_short_way(strategy: str, robots_dir: Path, tmp_path: Path) -> None:
    spec = pipeline.load(_spec(tmp_path, robots_dir, strategy=strategy))
    controller = pipeline.compile(spec, tmp_path / "controller")
    assert controller.nq == 9 and controller.n == 6
    header = (tmp_path / "controller" / f"{controller.manifest['prefix']}.h").read_text()
    prefix = controller.manifest["prefix"].upper()
    assert f"#define {prefix}_NQ 9" in header and f"#define {prefix}_NV 6" in header
    robot = load_robot(spec.robot, spec.base_dir)
    log = simulate(spec, controller, robot, progress=False).log
    assert status_counts(log) == {0: len(log.t)}
    assert all(v == 0 for v in limit_violations(log).values())
    q = np.asarray(log["q"])  # MuJoCo's hinge angles (unwrapped)
    turned = q[-1] - np.asarray(START)
    expected = np.array(TARGET) - START
    expected[CONTINUOUS] = np.angle(np.exp(1j * expected[CONTINUOUS]))  # the short way round
    np.testing.assert_allclose(turned, expected, atol=0.02)
    assert np.all(np.abs(q - START).max(axis=0) < np.pi)  # never more than half a turn


def test_a_position_limit_in_the_spec_bounds_the_angle_from_its_centre(robots_dir: Path, tmp_path: Path) -> None:
    spec = pipeline.load(_spec(tmp_path, robots_dir))
    robot = load_robot(spec.robot, spec.base_dir)
    # +-170 deg on the continuous joints (the file's range on the others): the short way from 2.5 to -2.9
    # on joint 0 would cross pi, outside [-170, 170] deg measured from 0, so it turns the long way.
    lower, upper = robot.position_lower.copy(), robot.position_upper.copy()
    lower[CONTINUOUS], upper[CONTINUOUS] = -np.radians(170), np.radians(170)
    start = [2.5, 2.9, 1.3, -2.5, 1.4, 2.5]
    text = (
        _spec(tmp_path, robots_dir, limits=f", position: [{lower.tolist()}, {upper.tolist()}]")
        .read_text()
        .replace(str(START), str(start))
        .replace("duration: 4 s", "duration: 14 s")  # 5.4 rad at 0.63 rad/s
    )
    path = tmp_path / "limited.yaml"
    path.write_text(text)
    spec = pipeline.load(path)
    controller = pipeline.compile(spec, tmp_path / "limited")
    log = simulate(spec, controller, robot, progress=False).log
    assert status_counts(log) == {0: len(log.t)}
    assert all(v == 0 for v in limit_violations(log).values())
    q_v = np.asarray(log["q_v"])
    assert np.all(np.abs(q_v[:, CONTINUOUS]) <= np.radians(170) + 1e-9)
    np.testing.assert_allclose(np.asarray(log["q"])[-1][[0, 3]], [-2.9, 2.9], atol=0.02)  # the long way
    # The log holds MuJoCo's unwrapped angles; a turn more is the same q_v, and no violation of the limit.
    turned = dataclasses.replace(log, arrays={**log.arrays, "q_v": q_v + 2 * np.pi * np.isin(np.arange(6), CONTINUOUS)})
    assert log.meta["continuous"] == [i in CONTINUOUS for i in range(6)]
    assert all(v == 0 for v in limit_violations(turned).values())
    unaware = dataclasses.replace(turned, meta={k: v for k, v in log.meta.items() if k != "continuous"})
    assert limit_violations(unaware)["position"] > 3.0  # read as plain angles, it would be a violation


def test_integrate_keeps_the_unit_circle_and_agrees_with_pinocchio(kinova) -> None:
    spec, robot, _, folder = kinova
    controller = pipeline.compile(spec, folder / "controller")
    rng = np.random.default_rng(3)
    q_v = controller.configuration(START)
    for _ in range(2000):
        qdot_v = rng.uniform(-3.0, 3.0, 6)
        expected = pin.integrate(robot.configuration_model, q_v, 0.002 * qdot_v)
        q_v = controller.integrate(q_v, qdot_v, 0.002)
        np.testing.assert_allclose(q_v, expected, atol=1e-12)
    pairs = q_v.reshape(-1)[[0, 1, 4, 5, 7, 8]].reshape(3, 2)  # (cos, sin) of joints 0, 3, 5
    np.testing.assert_allclose(np.hypot(pairs[:, 0], pairs[:, 1]), 1.0, atol=1e-15)
    # Off the circle it goes back onto it; a NaN is not hidden: the next step reports it (status -1).
    scaled = q_v.copy()
    scaled[[0, 1, 4, 5, 7, 8]] *= 3.0
    np.testing.assert_allclose(controller.integrate(scaled, np.zeros(6), 0.002), q_v, atol=1e-15)
    broken = q_v.copy()
    broken[0] = np.nan
    after = controller.integrate(broken, np.zeros(6), 0.002)
    assert np.isnan(after[[0, 1]]).all() and controller.step(after, q_v).status == -1


def test_the_c_joint_bounds_take_the_angles_off_the_configurations(kinova) -> None:
    """The C computes the joint bounds from the kernel's joint angles: the problem function's
    bounds bit for bit, also across +-pi and a turn away (tests/codegen/test_joint_bounds_c.py)."""
    spec, robot, hierarchy, folder = kinova
    controller = pipeline.compile(spec, folder / "controller")
    rng = np.random.default_rng(8)
    wraps = np.isin(np.arange(6), CONTINUOUS)
    for _ in range(500):
        angles = rng.uniform(-4.0, 4.0, 6)
        q = robot.configuration(angles + 2 * np.pi * rng.integers(-1, 2, 6) * wraps)
        q_v = pin.integrate(robot.configuration_model, q, rng.uniform(-0.2, 0.2, 6))
        qdot_prev = rng.uniform(-1.0, 1.0, 6)
        controller.qdot_prev = qdot_prev
        result = controller.step(q, q_v)
        want = evaluate_problem(hierarchy, q, q_v, qdot_prev, controller.params)
        got = np.concatenate([result.joint_velocity_lower, result.joint_velocity_upper])
        expected = np.concatenate([want.qdot_lower, want.qdot_upper]).astype(float)
        assert np.array_equal(got.view(np.int64), expected.view(np.int64))


def _reference(strategy: str, hierarchy):
    """The Python reference of a strategy (the cascade's through qpOASES)."""
    if strategy == "cascade":
        return ReferenceSolver(hierarchy, "qpoases")
    if strategy == "hqp":
        return HqpReference(hierarchy)
    return ReversePriorityReference(hierarchy)


@pytest.mark.parametrize("strategy", ["cascade", "hqp", "reverse_priority"])
def test_the_compiled_controller_matches_the_reference_across_pi(strategy: str, kinova) -> None:
    spec, robot, _, folder = kinova
    spec = dataclasses.replace(spec, controller=dataclasses.replace(spec.controller, strategy=strategy))
    controller = pipeline.compile(spec, folder / f"controller-{strategy}")
    reference = _reference(strategy, pipeline.lower(spec, *pipeline.bind(spec)))
    rng = np.random.default_rng(11)
    compared = 0
    for _ in range(60):
        angles = rng.uniform(-np.pi, np.pi, 6)
        angles[CONTINUOUS] = np.pi + rng.uniform(-0.3, 0.3, 3)  # around the wrap
        q = robot.configuration(angles)
        q_v = pin.integrate(robot.configuration_model, q, rng.uniform(-0.05, 0.05, 6))
        qdot_prev = rng.uniform(-0.3, 0.3, 6)
        params = controller.initial_parameters(q)
        controller.qdot_prev = qdot_prev.copy()
        result = controller.step(q, q_v, params)
        controller.qdot_prev = qdot_prev.copy()
        # The same state as joint angles, a turn further on the continuous joints: the same command.
        turn = 2 * np.pi * np.isin(np.arange(6), CONTINUOUS)
        angles_v = angles + pin.difference(robot.configuration_model, q, q_v)
        from_angles = controller.step(angles + turn, angles_v - turn, params)
        np.testing.assert_allclose(from_angles.qdot_v, result.qdot_v, atol=1e-9)
        expected = reference.solve(q, q_v, qdot_prev, params)
        if expected.status != 0 or result.status not in (0, -7):
            continue
        compared += 1
        np.testing.assert_allclose(
            result.qdot_v, expected.qdot_v, atol=1e-6 + 2e-8 * np.abs(expected.slack).max(initial=0)
        )
    assert compared >= 50


def test_without_continuous_joints_the_controller_has_no_configuration_sizes(tmp_path: Path) -> None:
    spec = pipeline.load(Path(__file__).parents[2] / "specs" / "table2_point_to_point.yaml")
    robot, kinematics = pipeline.bind(spec)
    hierarchy = pipeline.lower(dataclasses.replace(spec), robot, kinematics)
    assert robot.nq == robot.nv == hierarchy.nq == hierarchy.n and hierarchy.continuous == ()
    controller = pipeline.compile(spec, tmp_path / "t2")
    header = (tmp_path / "t2" / f"{controller.manifest['prefix']}.h").read_text()
    assert "_NQ" not in header and "_integrate" not in header and "nq" not in controller.manifest


def test_the_continuous_outputs_compile_warning_free_and_the_example_runs(kinova) -> None:
    spec, _, _, folder = kinova
    controller = pipeline.compile(spec, folder / "controller")
    out = folder / "controller"
    prefix = controller.manifest["prefix"]
    strict = ["-Wall", "-Wextra", "-Wpedantic", "-Werror"]
    for source in (f"{prefix}.c", "example_main.c", "rt_client.c"):
        subprocess.run(
            [
                "cc",
                "-std=c99",
                "-D_POSIX_C_SOURCE=200112L",
                *strict,
                "-Idaqp/include",
                "-c",
                source,
                "-o",
                str(folder / "x.o"),
            ],
            cwd=out,
            check=True,
            capture_output=True,
        )
    (folder / "use.cpp").write_text(f'#include "{prefix}.hpp"\nint main() {{ return 0; }}\n')
    subprocess.run(["c++", "-std=c++17", *strict, f"-I{out}", "-fsyntax-only", str(folder / "use.cpp")], check=True)
    example = folder / "example"
    subprocess.run(
        ["cc", "-O2", "-o", str(example), "example_main.c", f"{prefix}.c", f"{prefix}_problem.c"]
        + sorted(str(p) for p in (out / "daqp" / "src").glob("*.c"))
        + ["-Idaqp/include", "-lm"],
        cwd=out,
        check=True,
        capture_output=True,
    )
    printed = subprocess.run([str(example)], check=True, capture_output=True, text=True).stdout
    assert printed.startswith("status 0 after 1000 steps")
