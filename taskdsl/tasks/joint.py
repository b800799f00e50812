"""Joint-space tasks: virtual joint positions and static joint torques (Lutscher & Cheng, Table I)."""

from __future__ import annotations

import casadi as ca

from taskdsl.tasks.base import Task, register


@register("joint_position")
class JointPositionTask(Task):
    """sigma = q_v, A = I (rows named by the robot's joints)."""

    def __init__(self, spec, context):
        super().__init__(spec, context)
        self.row_names = context.robot.joint_names

    def compute_value(self) -> ca.SX:
        return self.context.q_v

    def compute_jacobian(self, value: ca.SX) -> ca.SX:
        return ca.SX.eye(self.context.robot.nq)


@register("joint_torque")
class JointTorqueTask(Task):
    """Static joint torque of the impedance, sigma = tau = K (q_v - q), A = K."""

    def __init__(self, spec, context):
        super().__init__(spec, context)
        self.row_names = context.robot.joint_names

    def compute_value(self) -> ca.SX:
        return self.context.stiffness * (self.context.q_v - self.context.q)

    def compute_jacobian(self, value: ca.SX) -> ca.SX:
        return ca.diag(self.context.stiffness)
