"""Write a :class:`~taskdsl.spec.types.Spec` back to YAML (SI numbers, no units).

``loads_spec(dump_spec(spec)) == spec`` holds for every valid spec: values are written
with ``repr`` precision, and the distinctions the types make (a scalar gain versus a
one-element gain list, named subspace rows versus a matrix) survive the trip.
"""

from __future__ import annotations

from typing import Any

import yaml

from taskdsl.errors import TaskdslError
from taskdsl.spec.keys import KEYS
from taskdsl.spec.types import (
    ControllerSpec,
    DisturbanceSpec,
    GhcSpec,
    LimitsSpec,
    ObstacleSpec,
    PriorityRelation,
    ReversePrioritySpec,
    RobotSpec,
    SceneSpec,
    Spec,
    TaskSpec,
    ToolSpec,
)

HEADER = "# taskdsl spec (values in SI units: rad, m, s, N, Nm, Hz)\n"


def dump_spec(spec: Spec) -> str:
    """The spec as a YAML document that :func:`~taskdsl.spec.load.loads_spec` reads back equal.

    Raises:
        TaskdslError: an expression task's ``expr`` is a Python callable, which YAML cannot hold.
    """
    document: dict[str, Any] = {
        "taskdsl": spec.version,
        "name": spec.name,
        "robot": _robot(spec.robot),
        "controller": _controller(spec.controller),
    }
    limits = _limits(spec.limits)
    if limits:
        document["limits"] = limits
    document["tasks"] = [_task(task) for task in spec.tasks]
    if spec.scene is not None:
        document["scene"] = _scene(spec.scene)
    body = yaml.safe_dump(document, sort_keys=False, default_flow_style=None, allow_unicode=True, width=100)
    return HEADER + body


def _vector(values: tuple) -> Any:
    """A 1-tuple as a scalar (the loader turns it back into a 1-tuple), else a list."""
    return values[0] if len(values) == 1 else list(values)


def _ordered(section: str, values: dict[str, Any]) -> dict[str, Any]:
    return {key: values[key] for key in KEYS[section] if key in values}


def _robot(robot: RobotSpec) -> Any:
    if robot.robot_file is None:
        return robot.builtin
    values: dict[str, Any] = {"urdf": robot.urdf} if robot.urdf is not None else {"mjcf": robot.mjcf}
    if robot.package_dirs:
        values["package_dirs"] = list(robot.package_dirs)
    if robot.locked_joints:
        values["locked_joints"] = dict(robot.locked_joints)
    return values


def _controller(controller: ControllerSpec) -> dict[str, Any]:
    return _ordered(
        "controller",
        {
            "rate": controller.rate,
            "stiffness": _vector(controller.stiffness),
            "regularization": controller.regularization,
            "strategy": controller.strategy,
            "solver": controller.solver,
            **(
                {"reverse_priority": _reverse_priority(controller.reverse_priority)}
                if controller.reverse_priority is not None
                else {}
            ),
            **({"ghc": _ghc(controller.ghc)} if controller.ghc is not None else {}),
        },
    )


def _relation(relation: PriorityRelation) -> Any:
    if relation.kind == "soft":
        return {f"{relation.tasks[0]} > {relation.tasks[1]}": relation.alpha}
    return (" = " if relation.kind == "equal" else " > ").join(relation.tasks)


def _ghc(settings: GhcSpec) -> dict[str, Any]:
    values: dict[str, Any] = {"tolerance": settings.tolerance}
    if settings.priorities:
        values["priorities"] = [_relation(r) for r in settings.priorities]
    if settings.absent:
        values["absent"] = list(settings.absent)
    if settings.schedule:
        values["schedule"] = [
            _ordered(
                "ghc_stage",
                {
                    "at": stage.at,
                    "duration": stage.duration,
                    **({"priorities": [_relation(r) for r in stage.priorities]} if stage.priorities else {}),
                    **({"insert": list(stage.insert)} if stage.insert else {}),
                    **({"remove": list(stage.remove)} if stage.remove else {}),
                },
            )
            for stage in settings.schedule
        ]
    return _ordered("ghc", values)


def _reverse_priority(settings: ReversePrioritySpec) -> dict[str, Any]:
    return _ordered(
        "reverse_priority",
        {
            "lambda": settings.lambda_,
            "damping": settings.damping,
            "threshold": settings.threshold,
            "activation_buffer": settings.activation_buffer,
            "deactivation_buffer": settings.deactivation_buffer,
            **({"joint_buffer": settings.joint_buffer} if settings.joint_buffer is not None else {}),
            "blend": settings.blend,
        },
    )


def _limits(limits: LimitsSpec) -> dict[str, Any]:
    values: dict[str, Any] = {}
    if limits.position is not None:
        lower, upper = limits.position
        values["position"] = [_vector(lower), _vector(upper)]
    units = {
        "velocity": ("rad/s", "m/s"),
        "acceleration": ("rad/s^2", "m/s^2"),
        "torque": ("Nm", "N"),
    }
    for key in ("velocity", "acceleration", "torque"):
        value = getattr(limits, key)
        named = [(joint, v, kind) for limit, joint, v, kind in limits.by_joint if limit == key]
        if named and value is not None:
            raise TaskdslError(
                f"limits.{key} has both values for every joint and values by joint name, which YAML cannot hold "
                "together; give one of them"
            )
        if named:
            rotational, linear = units[key]
            values[key] = {
                joint: v if kind == "number" else f"{v!r} {rotational if kind == 'rotational' else linear}"
                for joint, v, kind in named
            }
        elif value is not None:
            values[key] = _vector(value)
    return _ordered("limits", values)


def _task(task: TaskSpec) -> dict[str, Any]:
    values: dict[str, Any] = {"name": task.name, "type": task.type, "priority": task.priority}
    if task.frame is not None:
        values["frame"] = task.frame
    if task.subspace is not None:
        values["subspace"] = [list(row) if isinstance(row, tuple) else row for row in task.subspace]
    if task.target is not None:
        values["target"] = task.target if task.target == "initial" else _vector(task.target)
    for key in ("min", "max"):
        if getattr(task, key) is not None:
            values[key] = _vector(getattr(task, key))
    gain = task.gain
    if isinstance(gain, tuple):
        # Keep a one-element list a list: a scalar gain and a per-row gain differ in the types.
        values["gain"] = [list(row) if isinstance(row, tuple) else row for row in gain]
    else:
        values["gain"] = gain
    values["weight"] = task.weight
    if task.expr is not None:
        if not isinstance(task.expr, str):
            raise TaskdslError(
                f"task '{task.name}': its 'expr' is a Python callable, which cannot be written to YAML; "
                "give the expression as a formula string to save the spec"
            )
        values["expr"] = task.expr
    return _ordered("task", values)


def _scene(scene: SceneSpec) -> dict[str, Any]:
    values: dict[str, Any] = {}
    if scene.initial is not None:
        values["initial"] = _vector(scene.initial)
    values["duration"] = scene.duration
    values["timestep"] = scene.timestep
    if scene.tool is not None:
        values["tool"] = _tool(scene.tool)
    values["obstacles"] = [_obstacle(obstacle) for obstacle in scene.obstacles]
    for key in ("armature", "damping", "friction"):
        if getattr(scene, key) is not None:
            values[key] = _vector(getattr(scene, key))
    values["disturbances"] = [_disturbance(disturbance) for disturbance in scene.disturbances]
    return _ordered("scene", values)


def _tool(tool: ToolSpec) -> dict[str, Any]:
    return {"frame": tool.frame, "type": tool.type, "size": _vector(tool.size), "offset": list(tool.offset)}


def _obstacle(obstacle: ObstacleSpec) -> dict[str, Any]:
    return {
        "name": obstacle.name,
        "type": obstacle.type,
        "position": list(obstacle.position),
        "size": list(obstacle.size),
        "normal": list(obstacle.normal),
        "friction": obstacle.friction,
    }


def _disturbance(disturbance: DisturbanceSpec) -> dict[str, Any]:
    return {
        "body": disturbance.body,
        "force": list(disturbance.force),
        "torque": list(disturbance.torque),
        "start": disturbance.start,
        "end": disturbance.end,
    }
