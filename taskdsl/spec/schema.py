"""JSON Schema (draft 2020-12) of the spec format, for editors' YAML language servers.

The schema is generated from the same tables the loader uses (the keys of
:data:`taskdsl.spec.keys.KEYS`, the task types of :data:`taskdsl.spec.task_types.TASK_TYPES`),
so every key carries its description. It checks shapes and unit strings; the loader
remains the authority for everything else (sizes that depend on the task type, min <= max,
orthonormal subspaces, ...). The names of built-in robots belong to the model layer: the
complete schema (``taskdsl schema``) is :func:`taskdsl.pipeline.json_schema`, which passes
them in.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from taskdsl.spec.check import OBSTACLE_TYPES, TOOL_TYPES
from taskdsl.spec.keys import KEYS, REQUIRED
from taskdsl.spec.task_types import TASK_TYPES, every_row_dimension
from taskdsl.spec.types import FORMAT_VERSION, SOLVERS
from taskdsl.spec.units import Dimension, describe_allowed, quantity_pattern

SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"
SCHEMA_ID = f"urn:taskdsl:spec:{FORMAT_VERSION}"
_NAME = {"type": "string", "pattern": "^[A-Za-z_][A-Za-z0-9_]*$"}


def json_schema(robots: Iterable[str] = ()) -> dict[str, Any]:
    """The JSON Schema of a taskdsl spec file, as a JSON-serializable dict.

    Args:
        robots: the names of the built-in robot models (the model layer's list); empty:
            any name is let through (the schema of the spec layer alone).
    """
    robot_names = list(robots)
    angle = (Dimension.ANGLE,)
    return {
        "$schema": SCHEMA_DIALECT,
        "$id": SCHEMA_ID,
        "title": "taskdsl spec",
        "description": (
            "A robot task specification compiled by taskdsl into a C controller (hierarchical QP). "
            "Quantities are SI numbers or strings with units, e.g. '120 deg', '20 deg/s', '5 mm', '15 Nm'."
        ),
        **_object(
            "spec",
            {
                "taskdsl": {"const": FORMAT_VERSION},
                "name": _NAME,
                "robot": {
                    "anyOf": [
                        {"type": "string", "enum": robot_names} if robot_names else _NAME,
                        _object(
                            "robot",
                            {
                                "urdf": {"type": "string", "minLength": 1},
                                "mjcf": {"type": "string", "minLength": 1},
                                "package_dirs": {"type": "array", "items": {"type": "string", "minLength": 1}},
                                "locked_joints": {
                                    "type": "object",
                                    "additionalProperties": _quantity((Dimension.ANGLE, Dimension.LENGTH)),
                                },
                            },
                        ),
                    ]
                },
                "controller": _object(
                    "controller",
                    {
                        "rate": _quantity((Dimension.FREQUENCY,)),
                        "stiffness": _vector((Dimension.STIFFNESS,)),
                        "regularization": {"type": "number", "minimum": 0},
                        "strategy": _NAME,  # the levels registry has the list (pipeline.check)
                        "solver": {"enum": list(SOLVERS)},
                        "reverse_priority": _nullable(
                            _object(
                                "reverse_priority",
                                {
                                    "lambda": {"type": "number", "minimum": 0, "maximum": 1},
                                    "damping": {"type": "number", "minimum": 0},
                                    "threshold": {"type": "number", "exclusiveMinimum": 0},
                                    "activation_buffer": {
                                        "anyOf": [{"type": "number", "exclusiveMinimum": 0}, {"type": "string"}]
                                    },
                                    "deactivation_buffer": {
                                        "anyOf": [{"type": "number", "exclusiveMinimum": 0}, {"type": "string"}]
                                    },
                                    "joint_buffer": _quantity((Dimension.ANGULAR_VELOCITY,)),
                                    "blend": {"type": "boolean"},
                                },
                            )
                        ),
                        "ghc": _nullable(_ghc()),
                    },
                ),
                "limits": _object(
                    "limits",
                    {
                        "position": {
                            "anyOf": [
                                _quantity(angle),
                                {"type": "array", "minItems": 2, "maxItems": 2, "items": _vector(angle)},
                                {"type": "null"},
                            ]
                        },
                        "velocity": _per_joint_limit(Dimension.ANGULAR_VELOCITY, Dimension.LINEAR_VELOCITY),
                        "acceleration": _per_joint_limit(Dimension.ANGULAR_ACCELERATION, Dimension.LINEAR_ACCELERATION),
                        "torque": _per_joint_limit(Dimension.TORQUE, Dimension.FORCE),
                    },
                ),
                "tasks": {"type": "array", "minItems": 1, "items": _task()},
                "scene": _nullable(_scene()),
            },
        ),
    }


def _ghc() -> dict[str, Any]:
    name = {"type": "string", "pattern": "^[A-Za-z_][A-Za-z0-9_]*$"}
    names = {"anyOf": [name, {"type": "array", "items": name}, {"type": "null"}]}
    relation = {
        "anyOf": [
            {"type": "string", "pattern": r"^\s*[A-Za-z_][A-Za-z0-9_]*(\s*>\s*[A-Za-z_][A-Za-z0-9_]*)+\s*$"},
            {"type": "string", "pattern": r"^\s*[A-Za-z_][A-Za-z0-9_]*(\s*=\s*[A-Za-z_][A-Za-z0-9_]*)+\s*$"},
            {
                "type": "object",
                "minProperties": 1,
                "maxProperties": 1,
                "patternProperties": {
                    r"^\s*[A-Za-z_][A-Za-z0-9_]*\s*>\s*[A-Za-z_][A-Za-z0-9_]*\s*$": {
                        "type": "number",
                        "minimum": 0,
                        "maximum": 1,
                    }
                },
                "additionalProperties": False,
            },
        ]
    }
    relations = {"anyOf": [relation, {"type": "array", "items": relation}, {"type": "null"}]}
    time = _quantity((Dimension.TIME,))
    return _object(
        "ghc",
        {
            "tolerance": {"type": "number", "exclusiveMinimum": 0},
            "priorities": relations,
            "absent": names,
            "schedule": _nullable(
                {
                    "type": "array",
                    "items": _object(
                        "ghc_stage",
                        {
                            "at": time,
                            "duration": time,
                            "priorities": relations,
                            "insert": names,
                            "remove": names,
                        },
                    ),
                }
            ),
        },
    )


def _object(section: str, properties: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """A closed object of one spec section, each property described from the key table."""
    described = {key: {"description": KEYS[section][key], **schema} for key, schema in properties.items()}
    missing = set(KEYS[section]) - set(described)
    if missing:  # a key added to the table without a schema: a bug in this module
        raise RuntimeError(f"schema of section '{section}' lacks keys {sorted(missing)}")
    result: dict[str, Any] = {"type": "object", "properties": described, "additionalProperties": False}
    if REQUIRED.get(section):
        result["required"] = list(REQUIRED[section])
    return result


def _per_joint_limit(rotational: Dimension, linear: Dimension) -> dict[str, Any]:
    """One value, one per joint, or {joint: value} with the joint's own (rotational or linear) unit."""
    by_name = {"type": "object", "additionalProperties": _quantity((rotational, linear))}
    return {"anyOf": [_vector((rotational,)), by_name, {"type": "null"}]}


def _quantity(dimensions: tuple[Dimension, ...]) -> dict[str, Any]:
    if dimensions == (Dimension.DIMENSIONLESS,):
        return {"type": "number"}
    return {
        "anyOf": [{"type": "number"}, {"type": "string", "pattern": quantity_pattern(dimensions)}],
        "$comment": describe_allowed(dimensions),
    }


def _vector(dimensions: tuple[Dimension, ...]) -> dict[str, Any]:
    item = _quantity(dimensions)
    return {"anyOf": [item, {"type": "array", "minItems": 1, "items": item}]}


def _nullable(schema: dict[str, Any]) -> dict[str, Any]:
    return {"anyOf": [schema, {"type": "null"}]}


def _task() -> dict[str, Any]:
    every_unit = every_row_dimension()
    bound = _nullable(_vector(every_unit))
    number_rows = {
        "type": "array",
        "minItems": 1,
        "items": {"type": "array", "minItems": 1, "items": {"type": "number"}},
    }
    task = _object(
        "task",
        {
            "name": _NAME,
            "type": {"enum": list(TASK_TYPES)},
            "priority": {"type": "integer", "minimum": 1},
            "frame": {"type": ["string", "null"]},
            "subspace": {
                "anyOf": [
                    {"type": "string"},
                    {"type": "array", "minItems": 1, "items": {"type": "string"}},
                    number_rows,
                ]
            },
            "target": {"anyOf": [{"const": "initial"}, bound]},
            "min": bound,
            "max": bound,
            "gain": {"anyOf": [_vector((Dimension.RATE,)), number_rows]},
            "weight": {"type": "number", "exclusiveMinimum": 0},
            "expr": {"type": ["string", "null"]},
        },
    )
    # Per task type: the units its values take, and whether it needs a frame.
    rules = []
    for task_type, described in TASK_TYPES.items():
        if task_type == "expression":
            rules.append({"if": _type_is(task_type), "then": {"required": ["expr"]}})
            continue
        values = _nullable(_vector(described.distinct_dimensions))
        then: dict[str, Any] = {
            "properties": {"target": {"anyOf": [{"const": "initial"}, values]}, "min": values, "max": values}
        }
        if described.needs_frame:
            then["required"] = ["frame"]
        rules.append({"if": _type_is(task_type), "then": then})
    task["allOf"] = rules
    return task


def _type_is(task_type: str) -> dict[str, Any]:
    return {"properties": {"type": {"const": task_type}}, "required": ["type"]}


def _scene() -> dict[str, Any]:
    length, point = (Dimension.LENGTH,), {"type": "array", "minItems": 3, "maxItems": 3}
    return _object(
        "scene",
        {
            "initial": _nullable(_vector((Dimension.ANGLE,))),
            "duration": _quantity((Dimension.TIME,)),
            "timestep": _quantity((Dimension.TIME,)),
            "tool": _nullable(
                _object(
                    "tool",
                    {
                        "frame": {"type": "string"},
                        "type": {"enum": list(TOOL_TYPES)},
                        "size": _vector(length),
                        "offset": {**point, "items": _quantity(length)},
                    },
                )
            ),
            "obstacles": _nullable(
                {
                    "type": "array",
                    "items": _object(
                        "obstacle",
                        {
                            "name": {"type": "string"},
                            "type": {"enum": list(OBSTACLE_TYPES)},
                            "position": {**point, "items": _quantity(length)},
                            "size": {**point, "items": _quantity(length)},
                            "normal": {**point, "items": {"type": "number"}},
                            "friction": {"type": "number", "minimum": 0},
                        },
                    ),
                }
            ),
            "disturbances": _nullable(
                {
                    "type": "array",
                    "items": _object(
                        "disturbance",
                        {
                            "body": {"type": "string"},
                            "force": {**point, "items": _quantity((Dimension.FORCE,))},
                            "torque": {**point, "items": _quantity((Dimension.TORQUE,))},
                            "start": _quantity((Dimension.TIME,)),
                            "end": _quantity((Dimension.TIME,)),
                        },
                    ),
                }
            ),
            **{key: _nullable(_vector((Dimension.DIMENSIONLESS,))) for key in ("armature", "damping", "friction")},
        },
    )
