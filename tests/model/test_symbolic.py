"""Symbolic kinematics against Pinocchio's numeric algorithms and finite differences."""

from __future__ import annotations

import casadi
import numpy as np
import pinocchio as pin
import pytest

from taskdsl.model import Robot, SymbolicKinematics, UnknownFrameError, symbolic_kinematics

N_CONFIGS = 100


def random_configurations(robot: Robot, n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(robot.position_lower, robot.position_upper, size=(n, robot.nq))


def all_outputs(robot: Robot, kin: SymbolicKinematics) -> casadi.Function:
    """One numeric function of everything, built from the symbolic expressions (SX in, SX out)."""
    q = casadi.SX.sym("q", robot.nq)
    outs = []
    for frame in robot.frame_names:
        for expr in (kin.position(frame, q), kin.rotation(frame, q), kin.jacobian(frame, q)):
            assert isinstance(expr, casadi.SX)
            outs.append(expr)
    outs += [kin.gravity(q), kin.mass_matrix(q)]
    # Function() refuses free symbols: the expressions depend on q only.
    return casadi.Function("all", [q], outs)


def test_matches_pinocchio_numerics(robot: Robot, kin: SymbolicKinematics) -> None:
    fn = all_outputs(robot, kin)
    model, data = robot.model, robot.model.createData()
    for q in random_configurations(robot, N_CONFIGS):
        outs = [np.array(o) for o in fn(q)]
        pin.framesForwardKinematics(model, data, q)
        for k, frame in enumerate(robot.frame_names):
            fid = robot.frame_id(frame)
            p, rot, jac = outs[3 * k : 3 * k + 3]
            np.testing.assert_allclose(p.ravel(), data.oMf[fid].translation, atol=1e-10, err_msg=frame)
            np.testing.assert_allclose(rot, data.oMf[fid].rotation, atol=1e-10, err_msg=frame)
            expected = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
            np.testing.assert_allclose(jac, expected, atol=1e-10, err_msg=frame)
        gravity, mass = outs[-2:]
        np.testing.assert_allclose(gravity.ravel(), pin.computeGeneralizedGravity(model, data, q), atol=1e-10)
        expected_m = pin.crba(model, data, q)
        expected_m = np.triu(expected_m) + np.triu(expected_m, 1).T
        np.testing.assert_allclose(mass, expected_m, atol=1e-10)
        np.testing.assert_array_equal(mass, mass.T)


def test_jacobians_match_finite_differences(robot: Robot, kin: SymbolicKinematics) -> None:
    """Linear rows: d position / dq; angular rows: log(R(q + h e_i) R(q - h e_i)^T) / 2h."""
    h = 1e-6
    fn = all_outputs(robot, kin)
    nf = len(robot.frame_names)
    for q in random_configurations(robot, 20, seed=1):
        base = fn(q)
        plus_minus = [(fn(q + h * e), fn(q - h * e)) for e in np.eye(robot.nq)]
        for k, frame in enumerate(robot.frame_names):
            jac = np.array(base[3 * k + 2])
            for i, (plus, minus) in enumerate(plus_minus):
                dp = (np.array(plus[3 * k]) - np.array(minus[3 * k])).ravel() / (2 * h)
                dw = pin.log3(np.array(plus[3 * k + 1]) @ np.array(minus[3 * k + 1]).T) / (2 * h)
                np.testing.assert_allclose(jac[:3, i], dp, atol=1e-6, err_msg=f"{frame} linear, joint {i}")
                np.testing.assert_allclose(jac[3:, i], dw, atol=1e-6, err_msg=f"{frame} angular, joint {i}")
        assert len(base) == 3 * nf + 2


def test_numeric_q_gives_numbers(lwr4: Robot) -> None:
    kin = symbolic_kinematics(lwr4)
    p = kin.position("tool", np.zeros(7))
    assert isinstance(p, casadi.DM)
    np.testing.assert_allclose(np.array(p).ravel(), [0, 0, 1.1785], atol=1e-12)
    # Rows and flat lists are accepted and treated as the column q.
    row = casadi.SX.sym("q", 1, 7)
    assert kin.gravity(row).shape == (7, 1)


def test_unknown_frame_lists_available(lwr4: Robot) -> None:
    kin = symbolic_kinematics(lwr4)
    with pytest.raises(KeyError) as info:
        kin.jacobian("tool0", casadi.SX.sym("q", 7))
    assert isinstance(info.value, UnknownFrameError)
    assert "unknown frame 'tool0'; available: base_link, link1" in str(info.value)


def test_wrong_q_size(lwr4: Robot) -> None:
    with pytest.raises(ValueError, match="q must have 7 elements"):
        symbolic_kinematics(lwr4).mass_matrix(casadi.SX.sym("q", 6))


def test_memoized_per_digest(lwr4: Robot) -> None:
    assert symbolic_kinematics(lwr4) is symbolic_kinematics(lwr4)
