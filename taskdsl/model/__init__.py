"""Stage 2 of the pipeline: robot models and their symbolic kinematics.

:func:`load_robot` turns a spec's ``robot:`` into a :class:`Robot` (Pinocchio model, names,
limits, armature); :func:`symbolic_kinematics` gives CasADi expressions of q for its frames,
gravity and mass matrix, built with Pinocchio's casadi interface.
"""

from taskdsl.model.robot import (
    LWR4_ARMATURE,
    Robot,
    UnknownFrameError,
    builtin_robot,
    builtin_robot_names,
    load_robot,
    robot_diagnostics,
)
from taskdsl.model.symbolic import SymbolicKinematics, symbolic_kinematics

__all__ = [
    "LWR4_ARMATURE",
    "Robot",
    "SymbolicKinematics",
    "UnknownFrameError",
    "builtin_robot",
    "builtin_robot_names",
    "load_robot",
    "robot_diagnostics",
    "symbolic_kinematics",
]
