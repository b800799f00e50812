"""Small inline hierarchies for the strategy tests: linear tasks on the LWR's joints.

A task ``expr: "c0*q[0] + c1*q[1] + ..."`` has the constant Jacobian row c, and at
q = q_v = 0 its value is 0, so with gain 1 its velocity bounds are its min / max (or target)
themselves: the QP of every level is exactly the linear system written in the spec. The
joint safety bounds are made wide (|qdot| <= 1000 rad/s at rest) unless a test narrows them
through the runtime parameter ``limits.velocity``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from taskdsl.spec import Spec
from taskdsl.spec.load import loads_spec

N = 7
WIDE_LIMITS = "limits: {position: 3, velocity: 1000, acceleration: 1e7, torque: 1e6}"


@dataclass(frozen=True)
class Row:
    """One linear task row c . qdot within [lower, upper] (equal: an equality task)."""

    priority: int
    coefficients: Sequence[float]
    lower: float | None = None
    upper: float | None = None

    def expression(self) -> str:
        return " + ".join(f"{float(c)!r}*q[{j}]" for j, c in enumerate(self.coefficients) if c != 0.0) or "0*q[0]"


def linear_spec(name: str, rows: Sequence[Row], strategy: str, regularization: float = 1e-6, extra: str = "") -> Spec:
    """A spec whose task k is row k (named t0, t1, ...); ``extra`` is appended YAML."""
    lines = [
        "taskdsl: 1",
        f"name: {name}",
        "robot: lwr4",
        f"controller: {{rate: 500 Hz, regularization: {regularization!r}, strategy: {strategy}}}",
        WIDE_LIMITS,
        "tasks:",
    ]
    for k, row in enumerate(rows):
        if row.lower is not None and row.lower == row.upper:
            bounds = f"target: {float(row.lower)!r}"
        else:
            bounds = ", ".join(
                b
                for b in (
                    f"min: {float(row.lower)!r}" if row.lower is not None else "",
                    f"max: {float(row.upper)!r}" if row.upper is not None else "",
                )
                if b
            )
        lines.append(
            f'  - {{name: t{k}, type: expression, expr: "{row.expression()}", '
            f"priority: {row.priority}, {bounds}, gain: 1}}"
        )
    return loads_spec("\n".join(lines) + "\n" + extra, f"<{name}>")


def at_rest() -> tuple[np.ndarray, np.ndarray]:
    """q = q_v = 0: where the linear tasks' velocity bounds equal their min / max."""
    return np.zeros(N), np.zeros(N)
