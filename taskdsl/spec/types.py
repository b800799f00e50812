"""The spec as typed, frozen objects: what a YAML spec file or Python code describes.

Every object may carry the :class:`~taskdsl.errors.Location` it came from so that later
stages (binding to a robot, code generation, simulation) can report located errors.
Values are stored in SI units (rad, m, s, N, Nm). Vectors are tuples of floats; a vector
of length 1 means "the same value for every row/joint".
"""

from __future__ import annotations

import numbers
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

from taskdsl.errors import Location, SpecError
from taskdsl.spec.task_types import task_type

FORMAT_VERSION = 1

SOLVERS = ("daqp",)

Vector = tuple[float, ...]
Matrix = tuple[tuple[float, ...], ...]


def _is_real(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _as_list(value: Any) -> Any:
    # numpy arrays (and anything with tolist) become plain lists; other values pass through.
    return value.tolist() if hasattr(value, "tolist") and not _is_real(value) else value


def as_float(value: Any) -> Any:
    """A real number as ``float`` (``500`` and ``500.0`` then also dump alike); other values unchanged."""
    return float(value) if _is_real(value) else value


def _tuple(value: Any) -> Any:
    """A list (or other iterable) as a tuple; a string, mapping or single record is left for check_kinds."""
    return tuple(value) if isinstance(value, Iterable) and not isinstance(value, (str, bytes, Mapping)) else value


def _floats(record: Any, *keys: str) -> None:
    for key in keys:
        object.__setattr__(record, key, as_float(getattr(record, key)))


def as_vector(value: Any) -> Any:
    """Normalize a vector field: a number -> 1-tuple, a list/array -> tuple of floats.

    ``None`` and strings (``"initial"``) pass through; values that are not numbers are
    kept as they are so that :func:`taskdsl.spec.check.check_spec` can report them.
    """
    value = _as_list(value)
    if _is_real(value):
        return (float(value),)
    if isinstance(value, (list, tuple)):
        return tuple(float(item) if _is_real(item) else item for item in value)
    return value


def as_matrix_or_vector(value: Any) -> Any:
    """Normalize a field that takes a scalar, a vector or a matrix (nested sequences)."""
    value = _as_list(value)
    if isinstance(value, (list, tuple)) and value and all(isinstance(row, (list, tuple)) for row in value):
        return tuple(as_vector(row) for row in value)
    return as_vector(value)


# -- kinds of field values, for records built in Python --------------------------------------
# The constructors refuse a value of the wrong kind (a string priority, a dict as a vector):
# later stages would fail on it with a raw TypeError. Whether a value of the right kind is
# allowed (priority >= 1, finite, sizes) is taskdsl.spec.check's job, as for YAML.
Kind = tuple[Callable[[Any], bool], str]  # (test, what is allowed)


def _is_vector(value: Any) -> bool:
    return isinstance(value, tuple) and all(_is_real(item) for item in value)


def _optional(kind: Kind) -> Kind:
    return (lambda value: value is None or kind[0](value)), kind[1] + " or None"


def _instance(cls: type) -> Kind:
    return (lambda value: isinstance(value, cls)), f"a {cls.__name__}"


def _records(cls: type) -> Kind:
    return (
        lambda value: isinstance(value, tuple) and all(isinstance(item, cls) for item in value)
    ), f"a list of {cls.__name__}"


TEXT: Kind = (lambda value: isinstance(value, str), "a string")
NUMBER: Kind = (_is_real, "a number")
INTEGER: Kind = (_is_real, "an integer")  # 1.5 has the kind; check_spec refuses it, located
VECTOR: Kind = (_is_vector, "a number or a list of numbers")
MATRIX_OR_VECTOR: Kind = (
    lambda value: (
        _is_real(value) or _is_vector(value) or (isinstance(value, tuple) and all(_is_vector(row) for row in value))
    ),
    "a number, a list of numbers or a matrix (a list of rows)",
)
TEXTS: Kind = (
    lambda value: isinstance(value, tuple) and all(isinstance(item, str) for item in value),
    "a list of strings",
)
BOOLEAN: Kind = (lambda value: isinstance(value, bool), "true or false")
BOUND: Kind = _optional(VECTOR)
PAIR: Kind = (
    lambda value: isinstance(value, tuple) and all(_is_vector(side) for side in value),
    "a pair (lower, upper) of numbers or lists",
)


def check_kinds(record: Any, kinds: dict[str, Kind]) -> None:
    """Raise a :class:`SpecError` naming the first field whose value is not of its kind.

    Raises:
        SpecError: ``TaskSpec 'reach': priority must be an integer, got '2' (str)``, located
            where the record came from, if known.
    """
    for key, (test, allowed) in kinds.items():
        value = getattr(record, key)
        if not test(value):
            name = getattr(record, "name", None)
            label = type(record).__name__ + (f" {name!r}" if key != "name" and isinstance(name, str) and name else "")
            raise SpecError(
                f"{label}: {key} must be {allowed}, got {value!r} ({type(value).__name__})", record.where(key)
            )


class _Located:
    """Mixin of the spec records: where a key's value came from in the spec file."""

    loc: Location | None
    field_locs: dict[str, Location]

    def where(self, key: str) -> Location | None:
        """Location of one key's value (falls back to the record's own location)."""
        return self.field_locs.get(key, self.loc)


def _is_locked_joints(value: Any) -> bool:
    return isinstance(value, tuple) and all(
        isinstance(item, tuple) and len(item) == 2 and isinstance(item[0], str) and _is_real(item[1]) for item in value
    )


_ROBOT_SPEC_KINDS: dict[str, Kind] = {
    "builtin": _optional(TEXT),
    "urdf": _optional(TEXT),
    "mjcf": _optional(TEXT),
    "package_dirs": TEXTS,
    "locked_joints": (_is_locked_joints, "a mapping of joint names to numbers"),
}


@dataclass(frozen=True)
class RobotSpec(_Located):
    """A robot by name (``builtin='lwr4'``, ``'ur5'``, ...), a URDF or an MJCF file (absolute, or relative
    to the spec file).

    Attributes:
        package_dirs: folders searched first for ``package://NAME/...`` URIs of a URDF (a folder holding
            ``NAME/`` or itself named ``NAME``), relative to the spec file.
        locked_joints: ``(joint, value)`` pairs (rad or m) fixed at that value and removed from the
            controlled joints, in the kinematics and the simulation alike; a mapping is accepted.
    """

    builtin: str | None = "lwr4"
    urdf: str | None = None
    mjcf: str | None = None
    package_dirs: tuple[str, ...] = ()
    locked_joints: tuple[tuple[str, float], ...] = ()
    loc: Location | None = field(default=None, compare=False)
    field_locs: dict[str, Location] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        # A robot file replaces the built-in model: RobotSpec(urdf=...) means the same as in YAML.
        if self.urdf is not None or self.mjcf is not None:
            object.__setattr__(self, "builtin", None)
        object.__setattr__(self, "package_dirs", _tuple(self.package_dirs))
        locked = self.locked_joints
        if isinstance(locked, dict):
            locked = tuple(locked.items())
        if isinstance(locked, list):
            locked = tuple(locked)
        if isinstance(locked, tuple):
            locked = tuple(
                (item[0], float(item[1]))
                if isinstance(item, (tuple, list)) and len(item) == 2 and _is_real(item[1])
                else item
                for item in locked
            )
        object.__setattr__(self, "locked_joints", locked)
        check_kinds(self, _ROBOT_SPEC_KINDS)

    @property
    def robot_file(self) -> str | None:
        """The URDF or MJCF path, whichever is given."""
        return self.urdf if self.urdf is not None else self.mjcf


_REVERSE_PRIORITY_SPEC_KINDS: dict[str, Kind] = {
    **dict.fromkeys(("lambda_", "damping", "threshold", "activation_buffer", "deactivation_buffer"), NUMBER),
    "joint_buffer": _optional(NUMBER),  # None: derived from the acceleration limit
    "blend": BOOLEAN,
}


@dataclass(frozen=True)
class ReversePrioritySpec(_Located):
    """Settings of ``strategy: reverse_priority`` (Flacco & De Luca); only that strategy reads them.

    Attributes:
        lambda_: minimum-variation factor lambda in [0, 1] of eq. (15): the recursion starts
            from lambda * qdot_{k-1} (YAML key ``lambda``).
        damping: mu_max >= 0, the damping factor at a singularity, eq. (7) (the paper's
            mu^2 = 0.1 is ``damping: 0.316``); 0 disables damping.
        threshold: epsilon > 0 of eq. (7): singular values below it are damped.
        activation_buffer: beta_P > 0 of eq. (21), in the units of the range tasks' values.
        deactivation_buffer: beta_V > 0 of eq. (22), in the units of the task velocities.
        joint_buffer: beta_V of the joint safety constraints (rad/s), > 0; ``None``: derived
            per joint from the acceleration limit, min(0.1 rad/s, a_max T / 2) (see
            :func:`taskdsl.levels.reverse_priority.joint_buffers`).
        blend: True: a partly active constraint (0 < h < 1) enters the stages above it in
            proportion to h (continuous); False: fully once h > 0, as in the paper, where
            only lambda smooths the command.
    """

    lambda_: float = 0.9
    damping: float = 0.05
    threshold: float = 0.01
    activation_buffer: float = 0.1
    deactivation_buffer: float = 0.1
    joint_buffer: float | None = None
    blend: bool = True
    loc: Location | None = field(default=None, compare=False)
    field_locs: dict[str, Location] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        _floats(self, "lambda_", "damping", "threshold", "activation_buffer", "deactivation_buffer", "joint_buffer")
        check_kinds(self, _REVERSE_PRIORITY_SPEC_KINDS)


_PRIORITY_RELATION_KINDS: dict[str, Kind] = {
    "tasks": TEXTS,
    "kind": (lambda kind: kind in ("strict", "soft", "equal"), "'strict', 'soft' or 'equal'"),
    "alpha": NUMBER,
}


@dataclass(frozen=True)
class PriorityRelation(_Located):
    """One statement about the priority matrix of ``strategy: ghc`` (Liu, Tan & Padois, eq. 7).

    alpha_ij in [0, 1] says how much task i is projected into the null space of task j (1:
    j strictly above i; 0: j does not constrain i). A relation sets alpha for pairs of tasks:

    * ``kind="strict"``, YAML ``"a > b > c"``: every task strictly above those after it
      (alpha_{lower, higher} = 1, alpha_{higher, lower} = 0);
    * ``kind="soft"``, YAML ``{"a > b": 0.7}``: alpha_ba = 0.7 and alpha_ab = 0.3, the
      complementary pair that eq. (20) moves between the strict orders;
    * ``kind="equal"``, YAML ``"a = b"``: alpha = 0 both ways (weighted against each other,
      like tasks of one priority level).

    Attributes:
        tasks: task names, highest first.
        kind: ``"strict"``, ``"soft"`` or ``"equal"``.
        alpha: alpha_ba of a soft pair (ignored otherwise).
    """

    tasks: tuple[str, ...]
    kind: Literal["strict", "soft", "equal"] = "strict"
    alpha: float = 1.0
    loc: Location | None = field(default=None, compare=False)
    field_locs: dict[str, Location] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "tasks", _tuple(self.tasks))
        _floats(self, "alpha")
        check_kinds(self, _PRIORITY_RELATION_KINDS)


_PRIORITY_STAGE_KINDS: dict[str, Kind] = {
    "at": NUMBER,
    "duration": NUMBER,
    "priorities": _records(PriorityRelation),
    "insert": TEXTS,
    "remove": TEXTS,
}


@dataclass(frozen=True)
class PriorityStage(_Located):
    """One scheduled change of the ghc priority matrix: from ``at`` to ``at + duration`` (s)
    every alpha_ij moves from its value before to its value after along eq. (20),
    alpha(t) = alpha_before + (alpha_after - alpha_before) (1 - cos(pi (t - at) / duration)) / 2.

    Attributes:
        at: start t1 of the transition, s.
        duration: t2 - t1 >= 0, s (0: a step).
        priorities: relations that hold after the transition (others keep their values).
        insert: tasks brought in (alpha_ii 1 -> 0).
        remove: tasks taken out (alpha_ii 0 -> 1, and alpha_ji -> 0: nothing stays below them).
    """

    at: float
    duration: float = 1.0
    priorities: tuple[PriorityRelation, ...] = ()
    insert: tuple[str, ...] = ()
    remove: tuple[str, ...] = ()
    loc: Location | None = field(default=None, compare=False)
    field_locs: dict[str, Location] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        for key in ("priorities", "insert", "remove"):
            object.__setattr__(self, key, _tuple(getattr(self, key)))
        _floats(self, "at", "duration")
        check_kinds(self, _PRIORITY_STAGE_KINDS)


_GHC_SPEC_KINDS: dict[str, Kind] = {
    "tolerance": NUMBER,
    "priorities": _records(PriorityRelation),
    "absent": TEXTS,
    "schedule": _records(PriorityStage),
}


@dataclass(frozen=True)
class GhcSpec(_Located):
    """Settings of ``strategy: ghc`` (Liu, Tan & Padois); only that strategy reads them.

    The priority matrix starts from the tasks' ``priority`` numbers (a smaller number is
    strictly higher; equal numbers are weighted, alpha = 0), then ``priorities`` and
    ``absent`` change it; ``schedule`` changes it over time.

    Attributes:
        tolerance: epsilon > 0 of the Gram-Schmidt basis (Algorithm 2, line 11).
        priorities: relations of the initial priority matrix.
        absent: tasks that start removed (alpha_ii = 1), to be inserted by the schedule.
        schedule: the priority changes, in time order, not overlapping.
    """

    tolerance: float = 1e-6
    priorities: tuple[PriorityRelation, ...] = ()
    absent: tuple[str, ...] = ()
    schedule: tuple[PriorityStage, ...] = ()
    loc: Location | None = field(default=None, compare=False)
    field_locs: dict[str, Location] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        for key in ("priorities", "absent", "schedule"):
            object.__setattr__(self, key, _tuple(getattr(self, key)))
        _floats(self, "tolerance")
        check_kinds(self, _GHC_SPEC_KINDS)


_CONTROLLER_SPEC_KINDS: dict[str, Kind] = {
    "rate": NUMBER,
    "stiffness": VECTOR,
    "regularization": NUMBER,
    "strategy": TEXT,
    "solver": TEXT,
    "reverse_priority": _optional(_instance(ReversePrioritySpec)),
    "ghc": _optional(_instance(GhcSpec)),
}


@dataclass(frozen=True)
class ControllerSpec(_Located):
    rate: float = 500.0  # Hz; control period T = 1 / rate
    stiffness: Vector = (200.0,)  # K, Nm/rad (diagonal)
    regularization: float = 0.01  # rho
    strategy: str = "cascade"
    solver: str = "daqp"
    reverse_priority: ReversePrioritySpec | None = None  # None: the defaults of ReversePrioritySpec
    ghc: GhcSpec | None = None  # None: the defaults of GhcSpec (the tasks' priority numbers, no schedule)
    loc: Location | None = field(default=None, compare=False)
    field_locs: dict[str, Location] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "stiffness", as_vector(self.stiffness))
        _floats(self, "rate", "regularization")
        check_kinds(self, _CONTROLLER_SPEC_KINDS)


def _is_joint_limits(value: Any) -> bool:
    return isinstance(value, tuple) and all(
        isinstance(item, tuple)
        and len(item) == 4
        and item[0] in ("velocity", "acceleration", "torque")
        and isinstance(item[1], str)
        and _is_real(item[2])
        and item[3] in JOINT_UNIT_KINDS
        for item in value
    )


#: How a limit given per joint by name was written: in rotational units (rad/s, deg/s^2, Nm), in
#: linear ones (m/s, m/s^2, N), or as a plain number (SI of whichever kind the joint is).
JOINT_UNIT_KINDS = ("rotational", "linear", "number")

_LIMITS_SPEC_KINDS: dict[str, Kind] = {
    "position": _optional(PAIR),
    **dict.fromkeys(("velocity", "acceleration", "torque"), _optional(VECTOR)),
    "by_joint": (_is_joint_limits, "(limit, joint, value, unit kind) entries"),
}


@dataclass(frozen=True)
class LimitsSpec(_Located):
    """Joint safety limits. ``None`` means: take the robot model's value."""

    position: tuple[Vector, Vector] | None = None  # (lower, upper), rad
    velocity: Vector | None = None  # rad/s (symmetric)
    acceleration: Vector | None = None  # rad/s^2 (symmetric)
    torque: Vector | None = None  # Nm (symmetric)
    #: Limits of single joints by name, over the vectors above (YAML: ``velocity: {joint1: 90 deg/s}``):
    #: (limit, joint, SI value, unit kind: one of :data:`JOINT_UNIT_KINDS`). A prismatic joint's are in
    #: m/s, m/s^2 and N.
    by_joint: tuple[tuple[str, str, float, str], ...] = ()
    loc: Location | None = field(default=None, compare=False)
    field_locs: dict[str, Location] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "by_joint", _tuple(self.by_joint))
        position = _as_list(self.position)
        if isinstance(position, (list, tuple)) and len(position) == 2:
            position = (as_vector(position[0]), as_vector(position[1]))
        object.__setattr__(self, "position", position)
        for key in ("velocity", "acceleration", "torque"):
            object.__setattr__(self, key, as_vector(getattr(self, key)))
        check_kinds(self, _LIMITS_SPEC_KINDS)


_TASK_SPEC_KINDS: dict[str, Kind] = {
    "name": TEXT,
    "type": TEXT,
    "priority": INTEGER,
    "frame": _optional(TEXT),
    "subspace": _optional((lambda v: TEXTS[0](v) or MATRIX_OR_VECTOR[0](v), "row names or a matrix (a list of rows)")),
    "target": (lambda v: v == "initial" or BOUND[0](v), "'initial', " + BOUND[1]),
    "min": BOUND,
    "max": BOUND,
    "gain": MATRIX_OR_VECTOR,
    "weight": NUMBER,
}


@dataclass(frozen=True)
class TaskSpec(_Located):
    """One task: sigma(q_v) kept within [min, max] with convergence gain Lambda at a priority.

    Attributes:
        name: unique task name.
        type: a name of :data:`taskdsl.spec.task_types.TASK_TYPES`.
        priority: 1 is the highest task priority (joint safety bounds are above all tasks).
        frame: robot frame for Cartesian and wrench tasks.
        subspace: ``None`` (all rows), named rows (``("x", "z")`` or joint names), or an
            explicit matrix whose rows are orthonormal directions (the columns of S).
        target: ``"initial"`` (value at the start) or a vector; sets ``min = max = target``.
        min / max: bounds of the task value; ``None`` means unbounded on that side.
        gain: Lambda, a scalar, per-row vector, or a matrix (rows x rows), in 1/s.
        weight: relative weight of this task's slacks among tasks sharing its priority.
        expr: formula of an ``expression`` task (a string in YAML; in Python also a
            callable ``f(quantities) -> casadi.SX``).
    """

    name: str
    type: str
    priority: int = 1
    frame: str | None = None
    subspace: tuple[str, ...] | Matrix | None = None
    target: Vector | Literal["initial"] | None = None
    min: Vector | None = None
    max: Vector | None = None
    gain: float | Vector | Matrix = 1.0
    weight: float = 1.0
    expr: Any = None
    loc: Location | None = field(default=None, compare=False)
    field_locs: dict[str, Location] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        # Python users may pass plain numbers, lists or numpy arrays; store the same
        # tuples the YAML loader produces so that a Python spec equals its YAML twin.
        for key in ("target", "min", "max"):
            object.__setattr__(self, key, as_vector(getattr(self, key)))
        gain: Any = self.gain
        object.__setattr__(self, "gain", float(gain) if _is_real(gain) else as_matrix_or_vector(gain))
        subspace = _as_list(self.subspace)
        if isinstance(subspace, str):
            subspace = (subspace,)
        if isinstance(subspace, (list, tuple)):
            if all(isinstance(row, str) for row in subspace):
                subspace = tuple(subspace)
            else:
                subspace = as_matrix_or_vector(subspace)
        object.__setattr__(self, "subspace", subspace)
        _floats(self, "weight")
        check_kinds(self, _TASK_SPEC_KINDS)

    @property
    def full_rows(self) -> tuple[str, ...] | None:
        """Row names of the full task space (``None`` for joint and expression tasks: robot-dependent)."""
        described = task_type(self.type)
        return described.rows if described is not None else None

    @property
    def subspace_is_matrix(self) -> bool:
        """True if ``subspace`` is an explicit matrix (rows of numbers), not row names."""
        subspace = self.subspace
        return subspace is not None and len(subspace) > 0 and not isinstance(subspace[0], str)

    @property
    def dimension(self) -> int | None:
        """Number of task rows after the subspace, if known without the robot model."""
        if self.subspace is not None:
            return len(self.subspace)
        rows = self.full_rows
        return len(rows) if rows is not None else None

    def bounds(self) -> tuple[Vector | str | None, Vector | str | None]:
        """``(min, max)`` of the task: ``(target, target)`` for an equality task.

        Either side may be ``None`` (unbounded) or ``"initial"`` (the value at the start).
        """
        if self.target is not None:
            return self.target, self.target
        return self.min, self.max


_OBSTACLE_SPEC_KINDS: dict[str, Kind] = {
    "name": TEXT,
    "type": TEXT,
    "position": VECTOR,
    "size": VECTOR,
    "normal": VECTOR,
    "friction": NUMBER,
}


@dataclass(frozen=True)
class ObstacleSpec(_Located):
    """A static obstacle of the simulation scene."""

    name: str
    type: Literal["box", "plane"]
    position: Vector = (0.0, 0.0, 0.0)  # m, world
    size: Vector = (0.1, 0.1, 0.1)  # box half extents (m); plane: ignored
    normal: Vector = (0.0, 0.0, 1.0)  # plane normal (world)
    friction: float = 0.5
    loc: Location | None = field(default=None, compare=False)
    field_locs: dict[str, Location] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        for key in ("position", "size", "normal"):
            object.__setattr__(self, key, as_vector(getattr(self, key)))
        _floats(self, "friction")
        check_kinds(self, _OBSTACLE_SPEC_KINDS)


_TOOL_SPEC_KINDS: dict[str, Kind] = {"frame": TEXT, "type": TEXT, "size": VECTOR, "offset": VECTOR}


@dataclass(frozen=True)
class ToolSpec(_Located):
    """Tool geometry fixed to a robot frame (the contact point of force tasks)."""

    frame: str = "tool"
    type: Literal["sphere", "box", "cylinder"] = "sphere"
    size: Vector = (0.02,)  # sphere: radius; box: half extents; cylinder: radius, half length
    offset: Vector = (0.0, 0.0, 0.0)  # m, in the frame
    loc: Location | None = field(default=None, compare=False)
    field_locs: dict[str, Location] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        for key in ("size", "offset"):
            object.__setattr__(self, key, as_vector(getattr(self, key)))
        check_kinds(self, _TOOL_SPEC_KINDS)


_DISTURBANCE_SPEC_KINDS: dict[str, Kind] = {
    "body": TEXT,
    "force": VECTOR,
    "torque": VECTOR,
    "start": NUMBER,
    "end": NUMBER,
}


@dataclass(frozen=True)
class DisturbanceSpec(_Located):
    """An external force (N, world) and torque (Nm) on a robot body during [start, end] s."""

    body: str
    force: Vector = (0.0, 0.0, 0.0)
    torque: Vector = (0.0, 0.0, 0.0)
    start: float = 0.0
    end: float = 1.0
    loc: Location | None = field(default=None, compare=False)
    field_locs: dict[str, Location] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        for key in ("force", "torque"):
            object.__setattr__(self, key, as_vector(getattr(self, key)))
        _floats(self, "start", "end")
        check_kinds(self, _DISTURBANCE_SPEC_KINDS)


_SCENE_SPEC_KINDS: dict[str, Kind] = {
    "initial": _optional(VECTOR),
    "duration": NUMBER,
    "timestep": NUMBER,
    "tool": _optional(_instance(ToolSpec)),
    "obstacles": _records(ObstacleSpec),
    "disturbances": _records(DisturbanceSpec),
    "armature": _optional(VECTOR),
    "damping": _optional(VECTOR),
    "friction": _optional(VECTOR),
}


@dataclass(frozen=True)
class SceneSpec(_Located):
    """The simulation scene; only ``taskdsl sim`` reads it."""

    initial: Vector | None = None  # q at t = 0 (rad); None: all zeros
    duration: float = 10.0  # s
    timestep: float = 0.001  # s, physics step (<= 1 ms)
    tool: ToolSpec | None = None
    obstacles: tuple[ObstacleSpec, ...] = ()
    disturbances: tuple[DisturbanceSpec, ...] = ()
    # Joint dynamics of the simulated arm (one value or one per joint; None: the robot's).
    armature: Vector | None = None  # kg m^2 (kg for a prismatic joint)
    damping: Vector | None = None  # Nm s/rad (N s/m)
    friction: Vector | None = None  # dry friction, Nm (N)
    loc: Location | None = field(default=None, compare=False)
    field_locs: dict[str, Location] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "initial", as_vector(self.initial))
        for key in ("armature", "damping", "friction"):
            object.__setattr__(self, key, as_vector(getattr(self, key)))
        _floats(self, "duration", "timestep")
        object.__setattr__(self, "obstacles", _tuple(self.obstacles))
        object.__setattr__(self, "disturbances", _tuple(self.disturbances))
        check_kinds(self, _SCENE_SPEC_KINDS)


_SPEC_KINDS: dict[str, Kind] = {
    "name": TEXT,
    "tasks": _records(TaskSpec),
    "robot": _instance(RobotSpec),
    "controller": _instance(ControllerSpec),
    "limits": _instance(LimitsSpec),
    "scene": _optional(_instance(SceneSpec)),
    "version": (lambda v: isinstance(v, numbers.Integral) and not isinstance(v, bool), "an integer"),
}


@dataclass(frozen=True)
class Spec(_Located):
    """A complete task specification."""

    name: str
    tasks: tuple[TaskSpec, ...]
    robot: RobotSpec = RobotSpec()
    controller: ControllerSpec = ControllerSpec()
    limits: LimitsSpec = LimitsSpec()
    scene: SceneSpec | None = None
    version: int = FORMAT_VERSION
    source: str | None = field(default=None, compare=False)  # path of the spec file, if any
    loc: Location | None = field(default=None, compare=False)
    field_locs: dict[str, Location] = field(default_factory=dict, compare=False, repr=False)
    # Where the loader found a value it could not read (and reported): the check pass
    # (taskdsl.spec.check) says nothing there, since the record holds a default instead.
    unloaded: frozenset[Location] = field(default=frozenset(), compare=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "tasks", _tuple(self.tasks))
        check_kinds(self, _SPEC_KINDS)

    @property
    def base_dir(self) -> str:
        """Folder that relative paths in the spec are resolved against."""
        import os

        return os.path.dirname(os.path.abspath(self.source)) if self.source else os.getcwd()
