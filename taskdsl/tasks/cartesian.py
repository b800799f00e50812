"""Cartesian tasks of a robot frame: position, orientation and pose of the virtual robot.

Orientation error form: the rotation vector (axis * angle, world frame) of
R_e = R(q_v) R_ref^T, computed as theta / sin(theta) * vee(R_e - R_e^T) / 2 with
theta = atan2(|vee(R_e - R_e^T)| / 2, (tr R_e - 1) / 2). It is exact for angles below pi
(where it flips, like every minimal parametrization). Its Jacobian is taken to first order as
the angular part J_w of the world-aligned frame Jacobian, the usual choice for velocity
control (exact at the reference, where the task converges).

The reference rotation R_ref is a runtime parameter ``<task>.reference`` (3x3, column-major):
the start orientation for ``target: initial``, exp(target) for a rotation-vector target,
identity otherwise (then min/max bound the world rotation vector of the frame).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from taskdsl.tasks.base import FrameTask, register


def rotation_error(rotation: ca.SX, reference: ca.SX) -> ca.SX:
    """Rotation vector of rotation * reference^T (see the module docstring)."""
    error = ca.mtimes(rotation, reference.T)
    v = 0.5 * ca.vertcat(error[2, 1] - error[1, 2], error[0, 2] - error[2, 0], error[1, 0] - error[0, 1])
    sine = ca.sqrt(ca.sumsqr(v))
    cosine = 0.5 * (ca.trace(error) - 1.0)
    angle = ca.atan2(sine, cosine)
    # Below 1e-9 rad theta / sin(theta) is 1 to double precision; the guard avoids 0 / 0.
    return ca.if_else(sine > 1e-9, angle / sine, 1.0) * v


def exp_rotation(vector) -> np.ndarray:
    """Rodrigues' formula: the rotation matrix of a rotation vector."""
    w = np.asarray(vector, dtype=float).reshape(3)
    angle = float(np.linalg.norm(w))
    if angle < 1e-12:
        return np.eye(3)
    k = w / angle
    skew = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * skew + (1 - np.cos(angle)) * skew @ skew


@register("position")
class PositionTask(FrameTask):
    """sigma = p(q_v) (world), A = J_v."""

    def compute_value(self) -> ca.SX:
        return self.context.kinematics.position(self.frame, self.context.q_v)

    def compute_jacobian(self, value: ca.SX) -> ca.SX:
        return self.context.kinematics.jacobian(self.frame, self.context.q_v)[:3, :]


class _OrientationPart(FrameTask):
    """The reference-rotation parameter shared by orientation and pose tasks."""

    def _reference(self, target_rotation) -> ca.SX:
        spec = self.spec
        default = np.eye(3) if target_rotation is None else exp_rotation(target_rotation)
        self.reference = self.context.parameters.add(
            f"{spec.name}.reference", default, shape=(3, 3), initial=spec.target == "initial"
        )
        rotation = self.context.kinematics.rotation(self.frame, self.context.q_v)
        self._rotation = rotation
        return rotation_error(rotation, self.reference)

    def extra_initial(self):
        return [(f"{self.spec.name}.reference", ca.vec(self._rotation))]


@register("orientation")
class OrientationTask(_OrientationPart):
    """sigma = rotation vector of R(q_v) R_ref^T, A = J_w."""

    def compute_value(self) -> ca.SX:
        target = self.spec.target if self.spec.target not in (None, "initial") else None
        if target is not None and len(target) != 3:
            raise self.error(
                f"'target' of orientation task '{self.spec.name}' is a rotation vector: 3 values (rx ry rz), got "
                f"{len(target)}",
                "target",
            )
        return self._reference(target)

    def compute_jacobian(self, value: ca.SX) -> ca.SX:
        return self.context.kinematics.jacobian(self.frame, self.context.q_v)[3:, :]

    def target_values(self, selection: np.ndarray) -> np.ndarray:
        self._vector(self.spec.target, "target", selection)  # checks the size
        return np.zeros(selection.shape[0])  # the target went into the reference

    def initial_value(self, value: ca.SX) -> ca.SX:
        return ca.SX.zeros(3)


@register("pose")
class PoseTask(_OrientationPart):
    """sigma = [p(q_v); rotation vector of R(q_v) R_ref^T], A = J (world aligned)."""

    def compute_value(self) -> ca.SX:
        target = self.spec.target
        rotation_target = None
        if target not in (None, "initial"):
            if len(target) != 6:
                raise self.error(
                    f"'target' of pose task '{self.spec.name}' needs 6 values (x y z rx ry rz), got {len(target)}",
                    "target",
                )
            rotation_target = target[3:]
        position = self.context.kinematics.position(self.frame, self.context.q_v)
        return ca.vertcat(position, self._reference(rotation_target))

    def compute_jacobian(self, value: ca.SX) -> ca.SX:
        return self.context.kinematics.jacobian(self.frame, self.context.q_v)

    def target_values(self, selection: np.ndarray) -> np.ndarray:
        target = self.spec.target
        if not isinstance(target, tuple):  # no fixed target: the base class says what is wrong
            return super().target_values(selection)
        full = np.concatenate([np.asarray(target[:3], dtype=float), np.zeros(3)])
        return selection @ full

    def initial_value(self, value: ca.SX) -> ca.SX:
        return ca.vertcat(value[:3], ca.SX.zeros(3))
