"""Stage 3: tasks bound to a robot, as symbolic values, Jacobians and velocity bounds."""

from __future__ import annotations

import casadi as ca

from taskdsl.errors import Diagnostic, SpecError
from taskdsl.model import Robot, SymbolicKinematics
from taskdsl.spec.types import Spec, TaskSpec
from taskdsl.tasks.base import ParameterTable, Task, TaskContext, TaskRows
from taskdsl.tasks.cartesian import OrientationTask, PoseTask, PositionTask
from taskdsl.tasks.expression import ExpressionTask, Quantities
from taskdsl.tasks.joint import JointPositionTask, JointTorqueTask
from taskdsl.tasks.wrench import WrenchTask

TASK_CLASSES: dict[str, type[Task]] = {
    "joint_position": JointPositionTask,
    "joint_torque": JointTorqueTask,
    "position": PositionTask,
    "orientation": OrientationTask,
    "pose": PoseTask,
    "wrench": WrenchTask,
    "expression": ExpressionTask,
}

FRAME_TASKS = ("position", "orientation", "pose", "wrench")

__all__ = ["TASK_CLASSES", "ParameterTable", "Quantities", "Task", "TaskContext", "TaskRows", "bind_tasks"]


def _check_frame(task: TaskSpec, robot: Robot) -> None:
    if task.type in FRAME_TASKS and task.frame not in robot.frame_names:
        raise SpecError(
            f"unknown frame '{task.frame}' in task '{task.name}'; available: {', '.join(robot.frame_names)}",
            task.where("frame"),
        )


def bind_tasks(spec: Spec, robot: Robot, kinematics: SymbolicKinematics, context: TaskContext) -> list[TaskRows]:
    """Binds every task of the spec to the robot; collects every error into one SpecError."""
    rows: list[TaskRows] = []
    diagnostics: list[Diagnostic] = []
    for task in spec.tasks:
        try:
            _check_frame(task, robot)
            rows.append(TASK_CLASSES[task.type](task, context).rows())
        except SpecError as exc:
            diagnostics.extend(exc.diagnostics)
    if diagnostics:
        raise SpecError(diagnostics)
    return rows


def make_context(
    robot: Robot, kinematics: SymbolicKinematics, parameters: ParameterTable, stiffness: ca.SX, source: str
) -> TaskContext:
    n = robot.nq
    return TaskContext(robot, kinematics, ca.SX.sym("q", n), ca.SX.sym("q_v", n), stiffness, parameters, source)
