"""Stage 4: priority levels and joint safety bounds, as one symbolic problem function.

The strategies (how the levels are solved in C) are registered here, one block each, in
the order of the "available: ..." lists. A new strategy is its own module (a
:class:`Strategy` with its check, parameters and template context), its template, its
block below, its tests and its docs: see CONTRIBUTING.md, "Adding a strategy".
"""

from taskdsl.levels.bounds import joint_velocity_bounds
from taskdsl.levels.hierarchy import (
    PROBLEM_INPUTS,
    PROBLEM_OUTPUT_INDEX,
    PROBLEM_OUTPUTS,
    RHO_MIN,
    SHIFT_TOL,
    Hierarchy,
    LevelLayout,
    ProblemData,
    TaskLayout,
    evaluate_problem,
    lower_hierarchy,
    strategy_of,
)
from taskdsl.levels.strategy import STRATEGIES, Strategy, register

# -- the built-in strategies, one block each ------------------------------------------------
# isort: split
from taskdsl.levels.cascade import CASCADE  # noqa: E402

register(CASCADE)

from taskdsl.levels.ghc import GHC  # noqa: E402

register(GHC)

from taskdsl.levels.hqp import HQP  # noqa: E402

register(HQP)

from taskdsl.levels.reverse_priority import REVERSE_PRIORITY  # noqa: E402

register(REVERSE_PRIORITY)

__all__ = [
    "STRATEGIES",
    "Strategy",
    "register",
    "strategy_of",
    "PROBLEM_INPUTS",
    "PROBLEM_OUTPUTS",
    "PROBLEM_OUTPUT_INDEX",
    "ProblemData",
    "evaluate_problem",
    "RHO_MIN",
    "SHIFT_TOL",
    "Hierarchy",
    "LevelLayout",
    "TaskLayout",
    "joint_velocity_bounds",
    "lower_hierarchy",
]
