"""Stage 4: priority levels and joint safety bounds, as one symbolic problem function."""

from taskdsl.levels.bounds import joint_velocity_bounds
from taskdsl.levels.hierarchy import (
    PROBLEM_INPUTS,
    PROBLEM_OUTPUTS,
    RHO_MIN,
    SHIFT_TOL,
    Hierarchy,
    LevelLayout,
    TaskLayout,
    lower_hierarchy,
)
from taskdsl.levels.strategy import STRATEGIES, Strategy, register

__all__ = [
    "STRATEGIES",
    "Strategy",
    "register",
    "PROBLEM_INPUTS",
    "PROBLEM_OUTPUTS",
    "RHO_MIN",
    "SHIFT_TOL",
    "Hierarchy",
    "LevelLayout",
    "TaskLayout",
    "joint_velocity_bounds",
    "lower_hierarchy",
]
