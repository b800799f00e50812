"""Resolution strategies: how a hierarchy's levels are solved in the generated C.

Every strategy shares the lowered data (task values, Jacobians, velocity bounds, joint
safety bounds: :mod:`taskdsl.levels.hierarchy`), the C interface of the header template and
the template core (``codegen/templates/_core.c.j2``: task data, parameters, fallback;
``_daqp_ldp.c.j2``: DAQP's least-distance problems). A strategy adds its own runtime
parameters, hands its template ready-made data (:attr:`Strategy.context`) and renders its
own solver template ``codegen/templates/<template>``.

This module only defines the record and the registry; the built-in strategies are
registered in one place, :mod:`taskdsl.levels` (one block each).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from taskdsl.spec.types import Spec
from taskdsl.tasks import ParameterTable

if TYPE_CHECKING:
    from taskdsl.levels.hierarchy import Hierarchy


def _no_check(spec: Spec) -> None:
    return None


def _no_parameters(spec: Spec, parameters: ParameterTable) -> None:
    return None


def _no_context(hierarchy: Hierarchy) -> dict[str, Any]:
    return {}


@dataclass(frozen=True)
class Strategy:
    """A way to resolve the hierarchy.

    Attributes:
        name: the value of ``controller.strategy``.
        template: the C template (in ``codegen/templates``) that implements the header's API.
        check: raises a located SpecError for what the strategy cannot express.
        add_parameters: adds the strategy's runtime parameters (after the common ones).
        context: the strategy's own data for its template (tables, offsets, sizes), computed
            in Python from the lowered hierarchy, so that the template only prints it. Its
            keys are added to the common template context and must not replace one of them.
    """

    name: str
    template: str
    check: Callable[[Spec], None] = _no_check
    add_parameters: Callable[[Spec, ParameterTable], None] = _no_parameters
    context: Callable[[Hierarchy], dict[str, Any]] = _no_context


#: name -> strategy, in registration order (the order of "available: ..." and of compare).
STRATEGIES: dict[str, Strategy] = {}


def register(strategy: Strategy) -> Strategy:
    """Adds ``strategy`` to :data:`STRATEGIES` (a second one of the same name is refused)."""
    if strategy.name in STRATEGIES and STRATEGIES[strategy.name] is not strategy:
        raise ValueError(f"a strategy named '{strategy.name}' is registered already")
    STRATEGIES[strategy.name] = strategy
    return strategy
