"""Resolution strategies: how a hierarchy's levels are solved in the generated C.

Every strategy shares the lowered data (task values, Jacobians, velocity bounds, joint
safety bounds: :mod:`taskdsl.levels.hierarchy`) and the C interface of the header
template; a strategy adds its own runtime parameters and renders its own solver template
``codegen/templates/<template>``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from taskdsl.spec.types import Spec
from taskdsl.tasks import ParameterTable


def _no_check(spec: Spec) -> None:
    return None


def _no_parameters(spec: Spec, parameters: ParameterTable) -> None:
    return None


@dataclass(frozen=True)
class Strategy:
    """A way to resolve the hierarchy.

    Attributes:
        name: the value of ``controller.strategy``.
        template: the C template (in ``codegen/templates``) that implements the header's API.
        check: raises a located SpecError for what the strategy cannot express.
        add_parameters: adds the strategy's runtime parameters (after the common ones).
    """

    name: str
    template: str
    check: Callable[[Spec], None] = _no_check
    add_parameters: Callable[[Spec, ParameterTable], None] = _no_parameters


STRATEGIES: dict[str, Strategy] = {}


def register(strategy: Strategy) -> Strategy:
    STRATEGIES[strategy.name] = strategy
    return strategy


register(Strategy("cascade", "cascade.c.j2"))

# The other strategies register themselves (one import line each, after the registry exists).
from taskdsl.levels import ghc as _ghc  # noqa: E402,F401
from taskdsl.levels import hqp as _hqp  # noqa: E402,F401
from taskdsl.levels import reverse_priority as _reverse_priority  # noqa: E402,F401
