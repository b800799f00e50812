"""The task types of the spec format: one description per type, the one table of them.

Everything that depends on a task type reads it from :data:`TASK_TYPES`: the YAML loader
(which types exist, the unit of each target/min/max value), the consistency checks (named
rows, whether a frame is needed), the JSON Schema and the key documentation
(:mod:`taskdsl.spec.keys`), the task classes (:mod:`taskdsl.tasks` registers one class per
name here, and a test holds the two in step) and the units of the comparison's scores
(:func:`task_unit`). Adding a task type starts with one entry here (CONTRIBUTING.md).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from taskdsl.spec.units import Dimension, si_unit


@dataclass(frozen=True)
class TaskType:
    """What the spec layer knows of one task type (the robot-bound maths is in :mod:`taskdsl.tasks`).

    Attributes:
        name: the ``type:`` of a task in a spec (an identifier).
        rows: names of the rows of the full task value, in order (what ``subspace:`` may
            name), or ``None`` when they depend on the robot or the task: joint tasks have
            one row per joint (named after the joints), expression tasks one row.
        dimensions: the kind of quantity of each row (one per name in ``rows``); for a type
            without named rows, one dimension that every row takes. It decides the units a
            target/min/max value may be written in.
        needs_frame: the task acts on a robot frame (``frame:`` is required), else ``frame:``
            is refused.
        doc: one sentence for the documentation: what the task value is, in which units.
        whole_target: a ``target:`` must give every row of the full value, whatever the
            subspace (a rotation is defined only as a whole).
    """

    name: str
    rows: tuple[str, ...] | None
    dimensions: tuple[Dimension, ...]
    needs_frame: bool
    doc: str
    whole_target: bool = False

    def __post_init__(self) -> None:
        # The table is code, not user input: an inconsistent entry is a programming error.
        if self.rows is not None and len(self.rows) != len(self.dimensions):
            raise ValueError(f"task type '{self.name}': {len(self.rows)} rows but {len(self.dimensions)} dimensions")
        if self.rows is None and len(self.dimensions) != 1:
            raise ValueError(f"task type '{self.name}' without named rows takes one dimension for every row")

    def dimension_of(self, row: str) -> Dimension | None:
        """The dimension of a named row (``None`` for a name that is not one of :attr:`rows`)."""
        if self.rows is None or row not in self.rows:
            return None
        return self.dimensions[self.rows.index(row)]

    @property
    def distinct_dimensions(self) -> tuple[Dimension, ...]:
        """The dimensions of its rows, each once, in order."""
        return tuple(dict.fromkeys(self.dimensions))


_CARTESIAN_POSITION = ("x", "y", "z")
_CARTESIAN_ROTATION = ("rx", "ry", "rz")

TASK_TYPES: dict[str, TaskType] = {
    task_type.name: task_type
    for task_type in (
        TaskType(
            "joint_position",
            None,
            (Dimension.ANGLE,),
            False,
            "Joint positions q_v (rad), one row per joint (subspace: joint names).",
        ),
        TaskType(
            "position",
            _CARTESIAN_POSITION,
            (Dimension.LENGTH,) * 3,
            True,
            "Position of a frame's origin in the world frame (m), rows x y z.",
        ),
        TaskType(
            "orientation",
            _CARTESIAN_ROTATION,
            (Dimension.ANGLE,) * 3,
            True,
            "Orientation of a frame as a rotation vector relative to its target (rad), rows rx ry rz.",
            whole_target=True,
        ),
        TaskType(
            "pose",
            _CARTESIAN_POSITION + _CARTESIAN_ROTATION,
            (Dimension.LENGTH,) * 3 + (Dimension.ANGLE,) * 3,
            True,
            "Position (m) and orientation (rad) of a frame together, rows x y z rx ry rz.",
            whole_target=True,
        ),
        TaskType(
            "wrench",
            ("fx", "fy", "fz", "tx", "ty", "tz"),
            (Dimension.FORCE,) * 3 + (Dimension.TORQUE,) * 3,
            True,
            "Static wrench the joint impedance exerts at a frame (N, Nm), rows fx fy fz tx ty tz.",
        ),
        TaskType(
            "joint_torque",
            None,
            (Dimension.TORQUE,),
            False,
            "Joint impedance torques K (q_v - q) (Nm), one row per joint (subspace: joint names).",
        ),
        TaskType(
            "expression",
            None,
            (Dimension.ANY,),
            False,
            "A formula over robot quantities (expr:), one row, in the formula's own units.",
        ),
    )
}


def task_type(name: str) -> TaskType | None:
    """The description of a task type, or ``None`` for a name that is not one."""
    return TASK_TYPES.get(name) if isinstance(name, str) else None


def frame_types() -> tuple[str, ...]:
    """Names of the task types that act on a robot frame, in table order."""
    return tuple(name for name, described in TASK_TYPES.items() if described.needs_frame)


def every_row_dimension() -> tuple[Dimension, ...]:
    """Every dimension a task row can take, each once (for schemas of values of unknown type)."""
    return tuple(dict.fromkeys(dim for described in TASK_TYPES.values() for dim in described.dimensions))


def task_unit(type_name: str, rows: Iterable[str]) -> str:
    """The SI unit of a task's rows, for labels and score tables.

    Args:
        type_name: the task's type.
        rows: the names of its rows after the subspace (the manifest's ``rows``).

    Returns:
        The unit shared by every row (``"m"``, ``"rad"``, ``"N"``, ``"Nm"``), or ``""`` when
        the rows mix units, a row is not named after the type's rows (an explicit subspace
        matrix), the type is unknown, or the rows have no fixed unit (expression tasks).
    """
    described = task_type(type_name)
    if described is None:
        return ""
    if described.rows is None:
        dimensions = set(described.dimensions)
    else:
        found = [described.dimension_of(row) for row in rows]
        dimensions = {dim for dim in found if dim is not None}
        if not found or len(dimensions) < len(set(found)):  # no rows, or one not named after the type's
            return ""
    if len(dimensions) != 1:
        return ""
    return si_unit(dimensions.pop()) or ""
