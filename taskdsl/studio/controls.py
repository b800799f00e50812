"""The page's controls for a controller's runtime parameters: unit, range and labels.

The manifest names each parameter by its spec path (``reach.min``, ``limits.velocity``,
``controller.stiffness``) and gives its shape and default, but not its unit or a sensible
range; both are derived here from the name, the task's type and the current value.
An equality task (``min == max``, a ``target``) gets one extra control, ``<task>.target``,
that moves both bounds together.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from taskdsl.spec.task_types import task_type
from taskdsl.spec.units import si_unit
from taskdsl.tasks.base import UNBOUNDED

#: Parameters with a fixed unit, by name.
_NAMED_UNITS = {
    "controller.regularization": "",
    "controller.stiffness": "Nm/rad",
    "limits.position_lower": "rad",
    "limits.position_upper": "rad",
    "limits.velocity": "rad/s",
    "limits.acceleration": "rad/s^2",
    "limits.torque": "Nm",
}
#: Half width of a bound's slider around its value, per unit (the scale of a task's motion).
_SPAN = {"m": 0.5, "rad": 1.0, "N": 20.0, "Nm": 10.0}
TARGET = ".target"


def _row_units(task: dict[str, Any]) -> list[str]:
    """The SI unit of each of the task's rows (``""`` where the type gives none)."""
    rows = list(task["rows"])
    described = task_type(task["type"])
    if described is None:
        return [""] * len(rows)
    dims = set(described.dimensions)
    if len(dims) == 1:  # joint tasks, expressions, position, orientation: every row alike
        return [si_unit(dims.pop()) or ""] * len(rows)
    # pose, wrench: the rows are the task's subspace, named after the type's rows.
    return [si_unit(dim) or "" if (dim := described.dimension_of(row)) is not None else "" for row in rows]


def _range(unit: str, kind: str, value: float) -> tuple[float, float]:
    """A slider range around ``value`` for a parameter of this unit and kind."""
    if kind == "bound":
        span = _SPAN.get(unit, max(1.0, abs(value)))
        return value - span, value + span
    if kind == "position_limit":
        return -math.pi, math.pi
    if kind == "stiffness":
        return 0.1 * value, 3.0 * value
    # Gains, rates, limits, regularization, strategy settings: from 0 up to a few times the value.
    if value >= 0:
        return 0.0, max(5.0 * value, 1.0)
    return 5.0 * value, -5.0 * value


def parameter_controls(manifest: dict[str, Any], params: np.ndarray) -> list[dict[str, Any]]:
    """One control per runtime parameter (plus ``.target`` for equality tasks).

    Args:
        manifest: the compiled controller's manifest.
        params: the parameter vector now (values of ``target: initial`` entries included).

    Returns:
        Dicts with ``name``, ``unit``, ``shape``, ``kind`` (``vector``, ``diagonal`` for a
        gain matrix, ``matrix`` for one shown but not tuned here) and ``elements``: each with
        ``index`` (into the block, column-major; for a diagonal: the row), ``label``,
        ``value``, ``min``, ``max`` and ``tunable`` (false for an unbounded side).
    """
    n = int(manifest["n"])
    joints = list(manifest["joint_names"])
    tasks = {t["name"]: t for t in manifest["tasks"]}
    by_name = {p["name"]: p for p in manifest["parameters"]}
    controls: list[dict[str, Any]] = []

    def block(p: dict[str, Any]) -> np.ndarray:
        rows, cols = p["shape"]
        return params[p["offset"] : p["offset"] + rows * cols].reshape((rows, cols), order="F")

    def elements(values, labels, units, kind) -> list[dict[str, Any]]:
        out = []
        for i, (value, label, unit) in enumerate(zip(values, labels, units, strict=True)):
            value = float(value)
            bounded = math.isfinite(value) and abs(value) < UNBOUNDED
            lo, hi = _range(unit, kind, value) if bounded else (0.0, 0.0)
            out.append(
                {
                    "index": i,
                    "label": label,
                    "unit": unit,
                    "value": value if bounded else None,
                    "min": lo,
                    "max": hi,
                    "tunable": bounded,
                }
            )
        return out

    for p in manifest["parameters"]:
        name, (rows, cols) = p["name"], p["shape"]
        values = block(p)
        task_name, _, key = name.rpartition(".")
        task = tasks.get(task_name)
        if name in _NAMED_UNITS:
            unit = _NAMED_UNITS[name]
            labels = joints if rows == n else [str(i) for i in range(rows)]
            kind = (
                "position_limit" if name.startswith("limits.position") else "stiffness" if unit == "Nm/rad" else "limit"
            )
            units = [unit] * rows
        elif task is not None and key in ("min", "max"):
            units = _row_units(task)
            labels = list(task["rows"])
            kind = "bound"
        elif task is not None and key == "gain":
            units, labels, kind = ["1/s"] * rows, list(task["rows"]), "gain"
        else:
            units, labels, kind = [""] * rows, [str(i) for i in range(rows)], "setting"
        control: dict[str, Any] = {"name": name, "shape": [rows, cols], "initial": bool(p["initial"])}
        if cols == 1:
            control.update(kind="vector", elements=elements(values[:, 0], labels, units, kind))
        elif rows == cols and not np.count_nonzero(values - np.diag(np.diag(values))):
            control.update(kind="diagonal", elements=elements(np.diag(values), labels, units, kind))
        else:
            control.update(kind="matrix", elements=[])
        control["unit"] = units[0] if units and len(set(units)) == 1 else ""
        controls.append(control)
        if task is not None and key == "max" and f"{task_name}.min" in by_name:
            lower = block(by_name[f"{task_name}.min"])[:, 0]
            if np.array_equal(lower, values[:, 0]) and np.all(np.abs(lower) < UNBOUNDED):
                controls.append(
                    {
                        "name": task_name + TARGET,
                        "shape": [rows, 1],
                        "initial": bool(p["initial"]),
                        "kind": "target",
                        "unit": control["unit"],
                        "elements": elements(lower, labels, units, "bound"),
                    }
                )
    return controls
