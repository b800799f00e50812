"""The spec as typed, frozen objects: what a YAML spec file or Python code describes.

Every object may carry the :class:`~taskdsl.errors.Location` it came from so that later
stages (binding to a robot, code generation, simulation) can report located errors.
Values are stored in SI units (rad, m, s, N, Nm). Vectors are tuples of floats; a vector
of length 1 means "the same value for every row/joint".
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

from taskdsl.errors import Location

FORMAT_VERSION = 1

TASK_TYPES = ("joint_position", "position", "orientation", "pose", "wrench", "joint_torque", "expression")
STRATEGIES = ("cascade", "hqp", "reverse_priority", "ghc")
SOLVERS = ("daqp",)

# Named rows of each Cartesian task type (joint tasks use the robot's joint names).
ROW_NAMES: dict[str, tuple[str, ...]] = {
    "position": ("x", "y", "z"),
    "orientation": ("rx", "ry", "rz"),
    "pose": ("x", "y", "z", "rx", "ry", "rz"),
    "wrench": ("fx", "fy", "fz", "tx", "ty", "tz"),
}

Vector = tuple[float, ...]
Matrix = tuple[tuple[float, ...], ...]


@dataclass(frozen=True)
class RobotSpec:
    """A built-in model (``builtin='lwr4'``) or a URDF file (absolute, or relative to the spec file)."""

    builtin: str | None = "lwr4"
    urdf: str | None = None
    loc: Location | None = field(default=None, compare=False)


@dataclass(frozen=True)
class ControllerSpec:
    rate: float = 500.0  # Hz; control period T = 1 / rate
    stiffness: Vector = (200.0,)  # K, Nm/rad (diagonal)
    regularization: float = 0.01  # rho
    strategy: str = "cascade"
    solver: str = "daqp"
    loc: Location | None = field(default=None, compare=False)


@dataclass(frozen=True)
class LimitsSpec:
    """Joint safety limits. ``None`` means: take the robot model's value."""

    position: tuple[Vector, Vector] | None = None  # (lower, upper), rad
    velocity: Vector | None = None  # rad/s (symmetric)
    acceleration: Vector | None = None  # rad/s^2 (symmetric)
    torque: Vector | None = None  # Nm (symmetric)
    loc: Location | None = field(default=None, compare=False)


@dataclass(frozen=True)
class TaskSpec:
    """One task: sigma(q_v) kept within [min, max] with convergence gain Lambda at a priority.

    Attributes:
        name: unique task name.
        type: one of :data:`TASK_TYPES`.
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

    def where(self, key: str) -> Location | None:
        """Location of one key of this task (falls back to the task's own location)."""
        return self.field_locs.get(key, self.loc)


@dataclass(frozen=True)
class ObstacleSpec:
    """A static obstacle of the simulation scene."""

    name: str
    type: Literal["box", "plane"]
    position: Vector = (0.0, 0.0, 0.0)  # m, world
    size: Vector = (0.1, 0.1, 0.1)  # box half extents (m); plane: ignored
    normal: Vector = (0.0, 0.0, 1.0)  # plane normal (world)
    friction: float = 0.5
    loc: Location | None = field(default=None, compare=False)


@dataclass(frozen=True)
class ToolSpec:
    """Tool geometry fixed to a robot frame (the contact point of force tasks)."""

    frame: str = "tool"
    type: Literal["sphere", "box", "cylinder"] = "sphere"
    size: Vector = (0.02,)  # sphere: radius; box: half extents; cylinder: radius, half length
    offset: Vector = (0.0, 0.0, 0.0)  # m, in the frame
    loc: Location | None = field(default=None, compare=False)


@dataclass(frozen=True)
class DisturbanceSpec:
    """An external force (N, world) and torque (Nm) on a robot body during [start, end] s."""

    body: str
    force: Vector = (0.0, 0.0, 0.0)
    torque: Vector = (0.0, 0.0, 0.0)
    start: float = 0.0
    end: float = 1.0
    loc: Location | None = field(default=None, compare=False)


@dataclass(frozen=True)
class SceneSpec:
    """The simulation scene; only ``taskdsl sim`` reads it."""

    initial: Vector | None = None  # q at t = 0 (rad); None: all zeros
    duration: float = 10.0  # s
    timestep: float = 0.001  # s, physics step (<= 1 ms)
    tool: ToolSpec | None = None
    obstacles: tuple[ObstacleSpec, ...] = ()
    disturbances: tuple[DisturbanceSpec, ...] = ()
    loc: Location | None = field(default=None, compare=False)


@dataclass(frozen=True)
class Spec:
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

    @property
    def base_dir(self) -> str:
        """Folder that relative paths in the spec are resolved against."""
        import os

        return os.path.dirname(os.path.abspath(self.source)) if self.source else os.getcwd()
