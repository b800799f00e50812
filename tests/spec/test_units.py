"""Quantities: SI numbers or strings with units, checked against the kind each field expects."""

from __future__ import annotations

import math

import pytest

from taskdsl.spec.units import Dimension, UnitError, parse_quantity, quantity_pattern, units_of


@pytest.mark.parametrize(
    ("text", "dimension", "si"),
    [
        ("120 deg", Dimension.ANGLE, math.radians(120)),
        ("-120deg", Dimension.ANGLE, -math.radians(120)),
        ("1.5 rad", Dimension.ANGLE, 1.5),
        ("20 deg/s", Dimension.ANGULAR_VELOCITY, math.radians(20)),
        ("1000 deg/s^2", Dimension.ANGULAR_ACCELERATION, math.radians(1000)),
        ("5 mm", Dimension.LENGTH, 0.005),
        ("2.5 cm", Dimension.LENGTH, 0.025),
        ("0.8 m", Dimension.LENGTH, 0.8),
        ("15 Nm", Dimension.TORQUE, 15.0),
        ("5 N", Dimension.FORCE, 5.0),
        ("2 s", Dimension.TIME, 2.0),
        ("1 ms", Dimension.TIME, 0.001),
        ("500 Hz", Dimension.FREQUENCY, 500.0),
        ("200 Nm/rad", Dimension.STIFFNESS, 200.0),
        ("1e3 mm", Dimension.LENGTH, 1.0),
        ("  7  ", Dimension.LENGTH, 7.0),  # a bare number in a string is SI
    ],
)
def test_unit_strings_convert_to_si(text, dimension, si):
    assert parse_quantity(text, dimension) == pytest.approx(si, rel=1e-15)


@pytest.mark.parametrize("value", [3, 3.0, -0.25])
def test_plain_numbers_are_si(value):
    assert parse_quantity(value, Dimension.ANGLE) == float(value)


def test_wrong_kind_names_the_allowed_units():
    with pytest.raises(UnitError, match=r"unit 'mm' measures length.*allowed: .*rad, deg"):
        parse_quantity("5 mm", Dimension.ANGLE)


def test_unknown_unit_names_the_allowed_units():
    with pytest.raises(UnitError, match=r"unknown unit 'furlong'.*m, cm, mm"):
        parse_quantity("3 furlong", Dimension.LENGTH)


@pytest.mark.parametrize("value", [float("nan"), float("inf"), "-inf", True, None, [1.0], "abc", "1 2 3"])
def test_non_quantities_are_rejected(value):
    with pytest.raises(UnitError):
        parse_quantity(value, Dimension.LENGTH)


def test_several_kinds_may_be_allowed():
    both = (Dimension.LENGTH, Dimension.ANGLE)
    assert parse_quantity("90 deg", both) == pytest.approx(math.pi / 2)
    assert parse_quantity("10 cm", both) == pytest.approx(0.1)
    with pytest.raises(UnitError):
        parse_quantity("1 N", both)


def test_any_takes_every_known_unit():
    assert parse_quantity("5 mm", Dimension.ANY) == pytest.approx(0.005)
    assert parse_quantity("90 deg", Dimension.ANY) == pytest.approx(math.pi / 2)


def test_dimensionless_fields_take_no_unit():
    with pytest.raises(UnitError, match="allowed: a plain number"):
        parse_quantity("3 m", Dimension.DIMENSIONLESS)


def test_si_unit_is_listed_first():
    assert units_of(Dimension.ANGLE)[0] == "rad"
    assert units_of(Dimension.LENGTH)[0] == "m"
    assert units_of(Dimension.ANGULAR_VELOCITY)[0] == "rad/s"


def test_schema_pattern_agrees_with_parser():
    import re

    pattern = re.compile(quantity_pattern((Dimension.ANGULAR_ACCELERATION,)))
    assert pattern.match("1000 deg/s^2") and pattern.match("3 rad/s^2") and pattern.match("4")
    assert not pattern.match("1000 deg/s") and not pattern.match("5 mm")
