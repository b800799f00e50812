"""Robot models: the built-in KUKA LWR IV or a user URDF, loaded into Pinocchio.

A :class:`Robot` is the numeric side of stage 2 of the pipeline: the Pinocchio model (with
armature), the names tasks may refer to (joints, frames, links), the joint limits and a
digest that later stages use to reuse cached output. The symbolic side is in
:mod:`taskdsl.model.symbolic`.
"""

from __future__ import annotations

import functools
import hashlib
import os
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from taskdsl.errors import Diagnostic, Location, SpecError
from taskdsl.files import problem_with, read_user_file
from taskdsl.resources import robots_dir
from taskdsl.spec.check import one_of
from taskdsl.spec.types import RobotSpec

#: Reflected rotor inertia of each LWR IV joint, kg m^2. URDF cannot carry armature, so it
#: lives here and is applied to Pinocchio (``model.armature``) and, by the simulation, to
#: MuJoCo. Without it the light wrist (M77 ~ 1e-4 kg m^2) goes unstable under 500 Hz joint
#: impedance; >= 0.002 holds a pose (FACTS.md), 0.01 is of the order of the real drives.
LWR4_ARMATURE = 0.01

#: Built-in models: name -> (URDF file in :func:`taskdsl.resources.robots_dir`, armature).
#: The one list of them: the spec names one, :func:`builtin_robot` looks it up, the JSON
#: Schema (``taskdsl.pipeline.json_schema``) lists :func:`builtin_robot_names`.
BUILTIN_ROBOTS: dict[str, tuple[str, float]] = {
    "lwr4": ("lwr4.urdf", LWR4_ARMATURE),
}


def builtin_robot_names() -> tuple[str, ...]:
    """Names a spec's ``robot:`` may give instead of a URDF file, in the order shown in messages."""
    return tuple(BUILTIN_ROBOTS)


def builtin_robot(name: str) -> tuple[Path, float] | None:
    """The URDF file and default armature (kg m^2) of a built-in model, ``None`` for an unknown name."""
    entry = BUILTIN_ROBOTS.get(name)
    return None if entry is None else (robots_dir() / entry[0], entry[1])


def robot_diagnostics(robot: RobotSpec, base_dir: str) -> list[Diagnostic]:
    """What is wrong with a spec's ``robot:`` before it is loaded: an unknown built-in name, a URDF path
    that is not a regular file (relative paths: from ``base_dir``, the spec file's folder)."""
    problems: list[Diagnostic] = []
    names = builtin_robot_names()
    if robot.urdf is not None:
        if not isinstance(robot.urdf, str) or not robot.urdf:
            problems.append(Diagnostic(robot.where("urdf"), "robot 'urdf' must be a file path"))
        else:
            path = os.path.join(base_dir, os.path.expanduser(robot.urdf))
            problem = problem_with(path)  # "not found", "is a directory, not a regular file", ...
            if problem is not None:
                problems.append(
                    Diagnostic(
                        robot.where("urdf"),
                        f"robot file '{robot.urdf}' {problem} (looked for {os.path.normpath(path)}); "
                        f"paths are relative to the spec file's folder, or use a built-in robot: {', '.join(names)}",
                    )
                )
    elif robot.builtin is None or builtin_robot(robot.builtin) is None:
        problems.append(
            Diagnostic(
                robot.where("builtin"),
                f"unknown robot {robot.builtin!r}; {one_of(str(robot.builtin), names)} (built-in), or {{urdf: path}}",
            )
        )
    return problems


# Pinocchio joint models with one position and one velocity coordinate, i.e. what URDF
# "revolute" and "prismatic" joints become (axis-aligned or not). "continuous" joints become
# JointModelRUB* with nq = 2 != nv, which the controllers do not support.
_SUPPORTED_JOINTS = frozenset(
    {
        "JointModelRX",
        "JointModelRY",
        "JointModelRZ",
        "JointModelRevoluteUnaligned",
        "JointModelPX",
        "JointModelPY",
        "JointModelPZ",
        "JointModelPrismaticUnaligned",
    }
)

#: Largest URDF accepted, bytes (read by bytes: a device's st_size says nothing). Real arms
#: have URDFs of 5-100 kB (lwr4.urdf: 8 kB); meshes are separate files.
MAX_URDF_BYTES = 10_000_000
#: Most movable (revolute or prismatic) joints accepted. The C++ bridge's memory and time grow
#: with joints cubed: 64 joints take about 1 s and 120 MB, 128 take 5 s and 665 MB, 200 take
#: 76 s and 2.3 GB, 500 exhaust 24 GB. Arms have 6-7 joints, humanoids with hands about 60.
MAX_JOINTS = 64
#: Most links accepted (fixed ones included). Every frame becomes a saved function: 64 joints
#: with 256 links make 135 MB of cached functions, built in about 3 s and loaded in 1.5 s.
MAX_LINKS = 256

# Frames a task may name: links (BODY) and operational frames added to the model.
_TASK_FRAME_TYPES = (pin.FrameType.BODY, pin.FrameType.OP_FRAME)


@dataclass(frozen=True, eq=False)
class Robot:
    """A loaded robot model.

    Attributes:
        name: built-in name (``"lwr4"``) or the URDF's ``<robot name>``.
        urdf_path: absolute path of the URDF file.
        model: numeric Pinocchio model, with ``model.armature`` set to :attr:`armature`.
        joint_names: actuated joints in the order of q (nq == nv).
        frame_names: frames usable in tasks: every link (Pinocchio BODY frame, including
            fixed links such as ``tool``) and operational frame; not ``universe``, and not
            Pinocchio's joint frames (a URDF joint frame coincides with its child link's).
        body_names: link names (for disturbances and tool attachment in the simulation).
        position_lower / position_upper: joint position limits, rad (or m), shape (nq,).
        velocity_limit: symmetric joint velocity limits, rad/s (or m/s), shape (nq,).
        torque_limit: symmetric joint torque (force) limits, Nm (or N), shape (nq,).
        armature: reflected rotor inertia per joint, kg m^2, shape (nq,); set it in the
            simulation too.
        digest: sha256 (hex) of the URDF bytes and the armature; changes whenever the
            dynamics may change, so caches of generated code can key on it.
    """

    name: str
    urdf_path: Path
    model: pin.Model
    joint_names: tuple[str, ...]
    frame_names: tuple[str, ...]
    body_names: tuple[str, ...]
    position_lower: np.ndarray
    position_upper: np.ndarray
    velocity_limit: np.ndarray
    torque_limit: np.ndarray
    armature: np.ndarray
    digest: str

    @property
    def nq(self) -> int:
        """Number of joints (= length of q = nv)."""
        return int(self.model.nq)

    def frame_id(self, frame: str) -> int:
        """Pinocchio frame index of a task frame.

        Raises:
            KeyError: ``frame`` is not in :attr:`frame_names` (the message lists them).
        """
        i = self._frame_ids.get(frame)
        if i is None:
            raise UnknownFrameError(frame, self.frame_names)
        return i

    @functools.cached_property
    def _frame_ids(self) -> dict[str, int]:
        # One pass over the frames (a search per call made binding quadratic in the links).
        ids: dict[str, int] = {}
        for i, f in enumerate(self.model.frames):
            if f.type in _TASK_FRAME_TYPES:
                ids.setdefault(f.name, i)
        return ids


class UnknownFrameError(KeyError):
    """A frame name that the robot does not have; lists the available ones.

    A ``KeyError`` so that callers can treat it like a failed lookup; the binding stage turns
    it into a located :class:`~taskdsl.errors.SpecError`.
    """

    def __init__(self, frame: str, available: Sequence[str]):
        self.frame = frame
        self.available = tuple(available)
        super().__init__(frame)

    def __str__(self) -> str:
        # KeyError's own __str__ would print the repr of the argument only.
        return f"unknown frame '{self.frame}'; available: {', '.join(self.available)}"


def load_robot(
    spec: RobotSpec, base_dir: str | os.PathLike[str], *, armature: float | Sequence[float] | None = None
) -> Robot:
    """Load the robot a spec names.

    Args:
        spec: ``builtin`` names a built-in model (see :data:`BUILTIN_ROBOTS`); otherwise
            ``urdf`` is a URDF path, absolute or relative to ``base_dir``.
        base_dir: folder of the spec file (user URDF paths are relative to it).
        armature: rotor inertia per joint (scalar or one value per joint), kg m^2. Default:
            the built-in model's value (:data:`LWR4_ARMATURE` for ``lwr4``), 0.0 for a user
            URDF (URDF has no armature; pass it here if the drives have a noticeable one).

    Returns:
        The loaded :class:`Robot`.

    Raises:
        SpecError: located at ``spec.loc``: unknown built-in name, a URDF that is missing,
            unreadable, not a regular file (a directory, device, FIFO), empty, malformed,
            larger than :data:`MAX_URDF_BYTES` or with more than :data:`MAX_JOINTS` joints or
            :data:`MAX_LINKS` links, unsupported joint types, or a wrong armature size.
    """
    if spec.urdf is not None:
        path = Path(spec.urdf).expanduser()
        if not path.is_absolute():
            path = Path(base_dir) / path
        path = path.resolve()
        default_armature = 0.0
        name = None
    elif spec.builtin is not None:
        builtin = builtin_robot(spec.builtin)
        if builtin is None:
            raise SpecError(
                f"unknown built-in robot '{spec.builtin}'; built-in models: "
                f"{', '.join(sorted(builtin_robot_names()))}, or give a URDF file as {{urdf: path/to/robot.urdf}}",
                spec.loc,
            )
        path, default_armature = builtin
        name = spec.builtin
    else:
        raise SpecError(_alternatives("no robot given"), spec.loc)
    return _load_urdf(path, name, default_armature if armature is None else armature, spec.loc)


def _alternatives(problem: str) -> str:
    return (
        f"{problem}; use a built-in model ({', '.join(sorted(builtin_robot_names()))}) "
        "or a URDF file given as {urdf: path/to/robot.urdf} (relative to the spec file)"
    )


def _load_urdf(path: Path, name: str | None, armature: float | Sequence[float], loc: Location | None) -> Robot:
    try:
        data = read_user_file(path, what="robot file", limit=MAX_URDF_BYTES, loc=loc)
    except SpecError as exc:
        raise SpecError(_alternatives(exc.diagnostics[0].message), loc) from None
    if not data.strip():
        raise SpecError(_alternatives(f"robot file '{path}' is empty"), loc)

    # Parse the XML here first: urdfdom's own message is generic ("does not contain a valid
    # URDF model") and goes to stderr; ElementTree names the line of a syntax error.
    try:
        root = ET.fromstring(data)
    except ET.ParseError as exc:
        raise SpecError(_alternatives(f"robot file '{path}' is not valid XML ({exc})"), loc) from None
    if root.tag != "robot":
        raise SpecError(
            _alternatives(f"robot file '{path}' is not a URDF (top element <{root.tag}>, expected <robot>)"), loc
        )
    _check_size(root, path, loc)
    try:
        # From the bytes checked above, not the path again (which could now name a FIFO).
        model = pin.buildModelFromXML(data.decode("utf-8", errors="replace"))
    except (ValueError, RuntimeError) as exc:
        first_line = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise SpecError(_alternatives(f"robot file '{path}' could not be loaded: {first_line}"), loc) from None

    joint_names = tuple(model.names[1:])
    unsupported = [
        f"{model.names[j]} ({model.joints[j].shortname()})"
        for j in range(1, model.njoints)
        if model.joints[j].shortname() not in _SUPPORTED_JOINTS
    ]
    if unsupported or model.nq != model.nv:
        raise SpecError(
            f"robot file '{path}': only revolute and prismatic joints (with limits) are supported; "
            f"unsupported: {', '.join(unsupported) or f'nq={model.nq} != nv={model.nv}'}",
            loc,
        )
    if model.nq == 0:
        raise SpecError(f"robot file '{path}' has no movable joint", loc)
    unprintable = unprintable_names(model)
    if unprintable:
        raise SpecError(
            f"robot file '{path}' has names that are not printable ASCII: {', '.join(unprintable)}; "
            "joint, link and frame names may use the characters from space to '~' only",
            loc,
        )

    arm = np.asarray(armature, dtype=float)
    if arm.ndim == 0:
        arm = np.full(model.nq, float(arm))
    if arm.shape != (model.nq,) or np.any(arm < 0) or not np.all(np.isfinite(arm)):
        raise SpecError(
            f"armature must be a non-negative scalar or {model.nq} values (one per joint); got "
            f"{np.asarray(armature).tolist()}",
            loc,
        )
    model.armature = arm

    body_names = tuple(f.name for f in model.frames if f.type == pin.FrameType.BODY)
    frame_names = tuple(f.name for f in model.frames if f.type in _TASK_FRAME_TYPES)
    digest = hashlib.sha256(data + b"\0armature\0" + arm.astype("<f8").tobytes()).hexdigest()

    return Robot(
        name=name or model.name or path.stem,
        urdf_path=path,
        model=model,
        joint_names=joint_names,
        frame_names=frame_names,
        body_names=body_names,
        position_lower=_read_only(model.lowerPositionLimit),
        position_upper=_read_only(model.upperPositionLimit),
        velocity_limit=_read_only(model.velocityLimit),
        torque_limit=_read_only(model.effortLimit),
        armature=_read_only(arm),
        digest=digest,
    )


def _check_size(root: ET.Element, path: Path, loc: Location | None) -> None:
    """Refuse models past :data:`MAX_LINKS` / :data:`MAX_JOINTS` before Pinocchio sees them."""
    links = len(root.findall("link"))
    joints = sum(1 for joint in root.findall("joint") if joint.get("type") != "fixed")
    if links > MAX_LINKS or joints > MAX_JOINTS:
        raise SpecError(
            f"robot file '{path}' has {links} links and {joints} movable joints; taskdsl accepts at most "
            f"{MAX_LINKS} links and {MAX_JOINTS} movable joints (the symbolic model grows with joints "
            "cubed; a 7-joint arm has about 10 links)",
            loc,
        )


def unprintable_names(model: pin.Model) -> list[str]:
    """``joint 'a\\n'``, ``frame '\\xe9'``, ... for each joint or frame name with a character
    outside printable ASCII (shown escaped, so the message is one plain line)."""
    kinds: dict[str, str] = {}
    for kind, name in [("joint", name) for name in model.names[1:]] + [("frame", frame.name) for frame in model.frames]:
        kinds.setdefault(name, kind)  # a joint's frame has the joint's name: report it once
    return [f"{kind} {ascii(name)}" for name, kind in kinds.items() if not (name.isascii() and name.isprintable())]


def _read_only(v: np.ndarray) -> np.ndarray:
    # Robot is frozen; its arrays are too, so that no stage changes the limits another sees.
    a = np.array(v, dtype=float)
    a.setflags(write=False)
    return a
