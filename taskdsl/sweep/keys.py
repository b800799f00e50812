"""What a sweep may vary (its keys) and how a value of each reaches a run.

A key is one of:

* a **runtime parameter** of the compiled controller, by its ``manifest.json`` name
  (``controller.regularization``, ``controller.stiffness``, ``limits.torque``,
  ``reach.gain``, ``reach.min``, ...), plus ``<task>.target`` for an equality task (its
  ``min`` and ``max`` together). Values are numbers in the manifest's SI units (m, rad, N,
  Nm, 1/s): a scalar is broadcast over the block (over the diagonal of a gain matrix), or
  the block's values in full. One compiled controller serves every value.
* a **scene** value: ``scene.initial`` (one angle per joint, rad) and
  ``scene.disturbances.I.force|torque`` (3 values, N / Nm) or ``.start|.end`` (s) of the
  scene's disturbance number I (from 0). No compile either.
* a **code** key, which changes the generated C: ``<task>.priority`` (an integer) and
  ``controller.strategy`` (a strategy name). Each distinct combination is compiled once.

Values are checked here, on the driver, before anything is written: an unknown key or a
value of the wrong kind, size or sign is a located :class:`~taskdsl.errors.SpecError`
(``--set scene.initial: ...; allowed: ...``), exit status 2.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from taskdsl.errors import Location, SpecError
from taskdsl.levels import STRATEGIES
from taskdsl.spec import Spec

PARAMETER, TARGET, SCENE, CODE = "parameter", "target", "scene", "code"
#: Parameters that also set what the simulated arm does or how its log measures limits.
_SIM_PARAMETERS = (
    "controller.stiffness",
    "limits.position_lower",
    "limits.position_upper",
    "limits.velocity",
    "limits.acceleration",
    "limits.torque",
)
#: Parameters that must not be negative (a negative one is refused, not simulated).
_NON_NEGATIVE = (
    "controller.stiffness",
    "controller.regularization",
    "limits.velocity",
    "limits.acceleration",
    "limits.torque",
)
_DISTURBANCE_FIELDS = {"force": 3, "torque": 3, "start": 1, "end": 1}

#: A key's value as stored in a plan: a number, a tuple of numbers, or a strategy name.
Value = float | int | str | tuple[float, ...]


@dataclass(frozen=True)
class Key:
    """A key a sweep varies.

    Attributes:
        name: as the user wrote it (``reach.gain``).
        kind: :data:`PARAMETER`, :data:`TARGET`, :data:`SCENE` or :data:`CODE`.
        shape: the parameter block's shape (rows, columns), or (values, 1) of a scene value.
        default: the spec's value (a number or tuple), for the figure and the tuned spec.
    """

    name: str
    kind: str
    shape: tuple[int, int]
    default: Any = None

    @property
    def size(self) -> int:
        return self.shape[0] * self.shape[1]


class KeyCatalog:
    """Every key of one spec, from its lowered hierarchy (no compile needed).

    Args:
        spec: the loaded spec.
        parameters: the hierarchy's parameter table (``pipeline.validate(spec).hierarchy.parameters``).
        n: number of joints.
    """

    def __init__(self, spec: Spec, parameters, n: int) -> None:
        self.spec = spec
        self.n = n
        self.keys: dict[str, Key] = {}
        #: Parameters filled from the initial configuration at reset (not sweepable).
        self.initial: set[str] = set()
        defaults = parameters.defaults()
        for p in parameters.parameters:
            block = defaults[p.offset : p.offset + p.size]
            self.keys[p.name] = Key(p.name, PARAMETER, tuple(p.shape), _plain(block))
            if p.initial:
                self.initial.add(p.name)
        for task in spec.tasks:
            low, high = f"{task.name}.min", f"{task.name}.max"
            equality = low in self.keys and high in self.keys and self.keys[low].default == self.keys[high].default
            if equality and low not in self.initial:
                self.keys[f"{task.name}.target"] = Key(
                    f"{task.name}.target", TARGET, self.keys[low].shape, self.keys[low].default
                )
            self.keys[f"{task.name}.priority"] = Key(f"{task.name}.priority", CODE, (1, 1), task.priority)
        self.keys["controller.strategy"] = Key("controller.strategy", CODE, (1, 1), spec.controller.strategy)
        scene = spec.scene
        if scene is not None:
            initial = scene.initial if scene.initial is not None else (0.0,) * n
            self.keys["scene.initial"] = Key("scene.initial", SCENE, (n, 1), _plain(initial))
            for i, disturbance in enumerate(scene.disturbances):
                for field_name, size in _DISTURBANCE_FIELDS.items():
                    name = f"scene.disturbances.{i}.{field_name}"
                    self.keys[name] = Key(name, SCENE, (size, 1), _plain(getattr(disturbance, field_name)))

    def available(self) -> str:
        return ", ".join(name for name in self.keys if name not in self.initial)

    def resolve(self, name: str, where: Location) -> Key:
        """The key named ``name`` (``scene.disturbances[0].force`` is read as ``...0.force``)."""
        name = name.strip().replace("[", ".").replace("]", "")
        if name in self.initial:
            raise SpecError(
                f"'{name}' is filled from the initial configuration at every reset (target: initial), so a "
                "sweep cannot set it; give the task a target in the spec, or sweep scene.initial",
                where,
            )
        if name not in self.keys:
            raise SpecError(f"unknown sweep key '{name}'; available: {self.available()}", where)
        return self.keys[name]

    def check(self, key: Key, raw: Any, where: Location) -> Value:
        """``raw`` (a YAML scalar or list) as a value of ``key``: normalized, or a SpecError."""
        if key.name == "controller.strategy":
            if raw not in STRATEGIES:
                raise SpecError(f"{key.name}: unknown strategy {raw!r}; allowed: {', '.join(STRATEGIES)}", where)
            return str(raw)
        if key.kind == CODE:
            if isinstance(raw, bool) or not isinstance(raw, int) or raw < 1:
                raise SpecError(f"{key.name}: got {raw!r}; allowed: a priority, an integer >= 1", where)
            return int(raw)
        values = raw if isinstance(raw, (list, tuple)) else [raw]
        if not values or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in values):
            raise SpecError(f"{key.name}: got {raw!r}; allowed: {self._allowed(key)}", where)
        numbers = tuple(float(v) for v in values)
        if not all(math.isfinite(v) for v in numbers):
            raise SpecError(f"{key.name}: got {raw!r}; allowed: finite numbers ({self._allowed(key)})", where)
        sizes = {key.size} if key.kind == SCENE else {1, key.size, key.shape[0]}
        if len(numbers) not in sizes:
            raise SpecError(f"{key.name}: got {len(numbers)} values; allowed: {self._allowed(key)}", where)
        if (key.name in _NON_NEGATIVE or key.name.endswith(".gain")) and min(numbers) < 0:
            raise SpecError(f"{key.name}: got {raw!r}; allowed: values >= 0", where)
        if key.name.endswith((".start", ".end")) and numbers[0] < 0:
            raise SpecError(f"{key.name}: got {raw!r}; allowed: a time >= 0 s", where)
        return numbers[0] if len(numbers) == 1 else numbers

    def _allowed(self, key: Key) -> str:
        rows, cols = key.shape
        if key.kind == SCENE:
            return "one number" if key.size == 1 else f"{key.size} numbers, e.g. [{', '.join(['0'] * key.size)}]"
        if cols > 1:
            return (
                f"one number (times the identity), {rows} numbers (the diagonal) "
                f"or {rows * cols} (the matrix, column-major)"
            )
        return "one number (for every row)" if rows == 1 else f"one number (for every row) or {rows} numbers"


def _plain(value: Any) -> Any:
    array = np.asarray(value, dtype=float).reshape(-1)
    return float(array[0]) if array.size == 1 else tuple(float(v) for v in array)


def parameter_block(key: Key, value: Value) -> np.ndarray:
    """The parameter block (column-major, as the controller stores it) for a checked value."""
    numbers = np.atleast_1d(np.asarray(value, dtype=float))
    rows, cols = key.shape
    if cols > 1 and rows == cols and numbers.size in (1, rows):
        return np.diag(np.broadcast_to(numbers, (rows,))).reshape(-1, order="F")
    return np.broadcast_to(numbers, (key.size,)).copy() if numbers.size == 1 else numbers.copy()


def code_values(values: dict[str, Value], keys: dict[str, Key]) -> tuple[tuple[str, Value], ...]:
    """The values of the code keys among ``values`` that differ from the spec's, in a fixed
    order: a variant's identity (the spec's own values share its controller)."""
    return tuple(sorted((k, v) for k, v in values.items() if keys[k].kind == CODE and v != keys[k].default))


def code_variant(spec: Spec, code: tuple[tuple[str, Value], ...], index: int) -> Spec:
    """``spec`` with its code keys set; renamed ``<name>_v<index>`` (its own C prefix) unless unchanged."""
    if not code:
        return spec
    controller, tasks = spec.controller, list(spec.tasks)
    for name, value in code:
        if name == "controller.strategy":
            controller = dataclasses.replace(controller, strategy=str(value))
            continue
        task_name = name.rsplit(".", 1)[0]
        priority = int(str(value))  # a code key's value, checked to be an int
        tasks = [dataclasses.replace(t, priority=priority) if t.name == task_name else t for t in tasks]
    return dataclasses.replace(spec, name=f"{spec.name}_v{index}", controller=controller, tasks=tuple(tasks))


def scene_variant(spec: Spec, values: dict[str, Value], pushes: tuple = ()) -> Spec:
    """``spec`` with its scene keys set and ``pushes`` (DisturbanceSpec) added to its scene."""
    scene = spec.scene
    if scene is None:
        return spec
    disturbances = list(scene.disturbances)
    initial = scene.initial
    for name, value in values.items():
        if name == "scene.initial":
            initial = tuple(np.atleast_1d(np.asarray(value, dtype=float)).tolist())
        elif name.startswith("scene.disturbances."):
            _, _, index, field_name = name.split(".")
            changes: dict[str, Any] = {field_name: value if isinstance(value, float) else tuple(value)}  # type: ignore[arg-type]
            disturbances[int(index)] = dataclasses.replace(disturbances[int(index)], **changes)
    if initial == scene.initial and not pushes and disturbances == list(scene.disturbances):
        return spec
    scene = dataclasses.replace(scene, initial=initial, disturbances=tuple(disturbances) + tuple(pushes))
    return dataclasses.replace(spec, scene=scene)


def limits_variant(spec: Spec, controller) -> Spec:
    """``spec`` whose stiffness and limits are the controller's current parameters (what the
    simulated arm and the log's limit measures use)."""
    block = lambda name: tuple(float(v) for v in np.asarray(controller.parameter(name)).reshape(-1))  # noqa: E731
    limits = dataclasses.replace(
        spec.limits,
        position=(block("limits.position_lower"), block("limits.position_upper")),
        velocity=block("limits.velocity"),
        acceleration=block("limits.acceleration"),
        torque=block("limits.torque"),
    )
    settings = dataclasses.replace(spec.controller, stiffness=block("controller.stiffness"))
    return dataclasses.replace(spec, limits=limits, controller=settings)


def touches_simulation(values: dict[str, Value]) -> bool:
    """Whether a parameter among ``values`` also sets the arm's impedance or the limits measured."""
    return any(name in _SIM_PARAMETERS for name in values)
