"""Physical quantities in specs: SI numbers or strings with a unit (``"120 deg"``, ``"5 mm"``).

Every spec field expects one kind of quantity (a :class:`Dimension`). A plain number is
taken as already being in SI units (rad, m, s, N, Nm, Hz); a string ``"<number> <unit>"``
is converted to SI. A unit of the wrong kind is an error naming the units allowed there::

    >>> parse_quantity("20 deg/s", Dimension.ANGULAR_VELOCITY)
    0.3490658503988659
    >>> parse_quantity("5 mm", Dimension.LENGTH)
    0.005
"""

from __future__ import annotations

import enum
import math
import re

from taskdsl.errors import TaskdslError


class Dimension(enum.Enum):
    """The kind of a quantity; the value is the name used in messages."""

    DIMENSIONLESS = "dimensionless number"
    ANGLE = "angle"
    ANGULAR_VELOCITY = "angular velocity"
    ANGULAR_ACCELERATION = "angular acceleration"
    LENGTH = "length"
    LINEAR_VELOCITY = "linear velocity"
    LINEAR_ACCELERATION = "linear acceleration"
    FORCE = "force"
    TORQUE = "torque"
    TIME = "time"
    FREQUENCY = "frequency"
    STIFFNESS = "rotational stiffness"
    RATE = "rate (gain)"
    # Expression tasks: the value's kind depends on the formula, so any known unit is taken.
    ANY = "quantity"


_DEG = math.pi / 180.0

# unit -> (dimension, factor to SI). The first unit listed per dimension is its SI unit.
UNITS: dict[str, tuple[Dimension, float]] = {
    "rad": (Dimension.ANGLE, 1.0),
    "deg": (Dimension.ANGLE, _DEG),
    "°": (Dimension.ANGLE, _DEG),
    "rad/s": (Dimension.ANGULAR_VELOCITY, 1.0),
    "deg/s": (Dimension.ANGULAR_VELOCITY, _DEG),
    "rad/s^2": (Dimension.ANGULAR_ACCELERATION, 1.0),
    "deg/s^2": (Dimension.ANGULAR_ACCELERATION, _DEG),
    "rad/s²": (Dimension.ANGULAR_ACCELERATION, 1.0),
    "deg/s²": (Dimension.ANGULAR_ACCELERATION, _DEG),
    "m": (Dimension.LENGTH, 1.0),
    "cm": (Dimension.LENGTH, 1e-2),
    "mm": (Dimension.LENGTH, 1e-3),
    "m/s": (Dimension.LINEAR_VELOCITY, 1.0),
    "mm/s": (Dimension.LINEAR_VELOCITY, 1e-3),
    "m/s^2": (Dimension.LINEAR_ACCELERATION, 1.0),
    "m/s²": (Dimension.LINEAR_ACCELERATION, 1.0),
    "N": (Dimension.FORCE, 1.0),
    "kN": (Dimension.FORCE, 1e3),
    "Nm": (Dimension.TORQUE, 1.0),
    "N*m": (Dimension.TORQUE, 1.0),
    "N.m": (Dimension.TORQUE, 1.0),
    "s": (Dimension.TIME, 1.0),
    "ms": (Dimension.TIME, 1e-3),
    "us": (Dimension.TIME, 1e-6),
    "Hz": (Dimension.FREQUENCY, 1.0),
    "kHz": (Dimension.FREQUENCY, 1e3),
    "Nm/rad": (Dimension.STIFFNESS, 1.0),
    "N*m/rad": (Dimension.STIFFNESS, 1.0),
    "Nm/deg": (Dimension.STIFFNESS, 1.0 / _DEG),
    "1/s": (Dimension.RATE, 1.0),
}

_NUMBER = r"[-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?"
_QUANTITY_RE = re.compile(rf"^\s*({_NUMBER})\s*(\S+)?\s*$")


class UnitError(TaskdslError, ValueError):
    """A quantity that is not a number, has an unknown unit, or a unit of the wrong kind."""


def units_of(dimension: Dimension) -> tuple[str, ...]:
    """Units accepted for a dimension, SI unit first (every known unit for ``ANY``)."""
    if dimension is Dimension.ANY:
        return tuple(UNITS)
    return tuple(unit for unit, (dim, _) in UNITS.items() if dim is dimension)


def si_unit(dimension: Dimension) -> str | None:
    """The SI unit of a dimension (``None`` for dimensionless numbers and ``ANY``)."""
    units = units_of(dimension) if dimension is not Dimension.ANY else ()
    return units[0] if units else None


def describe_allowed(dimensions: tuple[Dimension, ...]) -> str:
    """Human-readable list of what a field accepts, e.g. ``"a number (SI) or a string with deg, rad"``."""
    units: list[str] = []
    for dimension in dimensions:
        units.extend(unit for unit in units_of(dimension) if unit not in units)
    if not units:
        return "a plain number"
    return "a number (SI units) or a string with one of the units " + ", ".join(units)


def quantity_pattern(dimensions: tuple[Dimension, ...]) -> str:
    """A regular expression (JSON Schema ``pattern``) of the unit strings of these dimensions."""
    units: list[str] = []
    for dimension in dimensions:
        units.extend(unit for unit in units_of(dimension) if unit not in units)
    alternatives = "|".join(re.escape(unit) for unit in sorted(units, key=len, reverse=True))
    # The unit may be left out: a bare number in a string is read as SI, like the loader does.
    unit_part = rf"(?:\s*(?:{alternatives}))?" if alternatives else ""
    return rf"^\s*{_NUMBER}{unit_part}\s*$"


def parse_quantity(value: object, dimensions: Dimension | tuple[Dimension, ...]) -> float:
    """Convert a number or ``"<number> <unit>"`` string to an SI float.

    Args:
        value: a plain number (already SI) or a string such as ``"20 deg/s"``.
        dimensions: the kind (or kinds) of quantity the field accepts.

    Returns:
        The value in SI units.

    Raises:
        UnitError: the value is not a finite number, the unit is unknown, or it measures
            another kind of quantity; the message lists the units allowed.
    """
    if isinstance(dimensions, Dimension):
        dimensions = (dimensions,)
    allowed = describe_allowed(dimensions)
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise UnitError(f"expected {_kind_phrase(dimensions)}, got {describe_value(value)}; allowed: {allowed}")
    if isinstance(value, str):
        number = _parse_string(value, dimensions, allowed)
    else:
        number = float(value)
    if not math.isfinite(number):
        raise UnitError(f"expected a finite number, got {value!r}; NaN and infinity are not allowed")
    return number


def _parse_string(text: str, dimensions: tuple[Dimension, ...], allowed: str) -> float:
    match = _QUANTITY_RE.match(text)
    if match is None:
        raise UnitError(f"cannot read {text!r} as {_kind_phrase(dimensions)}; allowed: {allowed}")
    number, unit = float(match.group(1)), match.group(2)
    if unit is None:
        return number
    known = UNITS.get(unit)
    if known is None:
        raise UnitError(f"unknown unit {unit!r} in {text!r}; allowed: {allowed}")
    dimension, factor = known
    if Dimension.ANY not in dimensions and dimension not in dimensions:
        raise UnitError(
            f"unit {unit!r} measures {dimension.value}, but {_kind_phrase(dimensions)} is expected here; "
            f"allowed: {allowed}"
        )
    return number * factor


def _kind_phrase(dimensions: tuple[Dimension, ...]) -> str:
    names = " or ".join(dimension.value for dimension in dimensions)
    return "a number" if dimensions == (Dimension.DIMENSIONLESS,) else f"a number ({names})"


def describe_value(value: object) -> str:
    """How a wrong value reads in a message: ``a list``, ``the string 'abc'``, ``true``..."""
    if value is None:
        return "nothing (null)"
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, str):
        return f"the string {value!r}"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, (list, tuple)):
        return "a list"
    return repr(value)


def unit_dimension(value: object) -> Dimension | None:
    """The dimension of the unit a quantity string names (``"0.05 m/s"`` -> LINEAR_VELOCITY); ``None`` for a
    plain number or an unknown unit."""
    if not isinstance(value, str):
        return None
    match = _QUANTITY_RE.match(value)
    unit = match.group(2) if match else None
    return UNITS[unit][0] if unit in UNITS else None
