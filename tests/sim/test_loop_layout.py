"""The loop's struct and status codes cross from C (``sim/impedance_loop.c``) to Python
(``taskdsl.sim.loop``) by hand: this test reads the C source and checks the ctypes mirror
field by field (name, order, C type, array length) and the status enum value by value, so
a field added on one side only fails here instead of corrupting memory."""

from __future__ import annotations

import ctypes
import re

import pytest

from taskdsl.resources import sim_dir
from taskdsl.sim.loop import SOURCE, LoopStatus, _Loop

C_SOURCE = (sim_dir() / SOURCE).read_text()

# What each C declaration type is in ctypes (pointers are all c_void_p on the Python side).
C_SCALARS = {"int": ctypes.c_int, "double": ctypes.c_double}


def _without_comments(text: str) -> str:
    return re.sub(r"/\*.*?\*/", "", text, flags=re.S)


def c_struct_fields(source: str, name: str) -> list[tuple[str, object]]:
    """``(field, ctypes type)`` per field of ``typedef struct { ... } name;``, in order."""
    match = re.search(r"typedef struct \{(.*?)\}\s*" + name + r"\s*;", _without_comments(source), re.S)
    assert match, f"no typedef struct {name} in {SOURCE}"
    fields = []
    for declaration in match.group(1).split(";"):
        declaration = " ".join(declaration.split())
        if not declaration:
            continue
        head = re.match(r"(?:const )?(\w+)\s*(.*)", declaration)
        assert head, declaration
        base, declarators = head.groups()
        for declarator in declarators.split(","):
            parts = re.fullmatch(r"\s*(\*?)\s*(\w+)\s*(?:\[(\d+)\])?\s*", declarator)
            assert parts, f"cannot read the declarator {declarator!r} of {declaration!r}"
            pointer, field, length = parts.groups()
            if pointer or base not in C_SCALARS:  # pointers, and typedef'd pointers (mjModel *, controller_step)
                assert pointer or base == "controller_step", f"{field}: unexpected type {base}"
                kind: object = ctypes.c_void_p
            else:
                kind = C_SCALARS[base]
            fields.append((field, kind * int(length) if length else kind))
    return fields


def c_enum(source: str, prefix: str) -> dict[str, int]:
    """``NAME -> value`` of the enum whose members start with ``prefix``."""
    text = _without_comments(source)
    members = dict(re.findall(r"\b(" + prefix + r"\w+)\s*=\s*(\d+)\s*,", text))
    assert members, f"no enum members {prefix}* in {SOURCE}"
    return {name[len(prefix) :]: int(value) for name, value in members.items()}


def _same_type(a: object, b: object) -> bool:
    if isinstance(a, type) and issubclass(a, ctypes.Array):
        return isinstance(b, type) and issubclass(b, ctypes.Array) and a._type_ is b._type_ and a._length_ == b._length_
    return a is b


def test_the_ctypes_struct_mirrors_the_c_struct_field_by_field():
    c_fields = c_struct_fields(C_SOURCE, "ImpedanceLoop")
    py_fields = list(_Loop._fields_)
    assert [name for name, _ in py_fields] == [name for name, _ in c_fields]
    for (name, py_type), (_, c_type) in zip(py_fields, c_fields, strict=True):
        assert _same_type(py_type, c_type), f"{name}: ctypes {py_type}, C {c_type}"


def test_the_status_codes_match_the_c_enum():
    assert {status.name: int(status) for status in LoopStatus} == c_enum(C_SOURCE, "LOOP_")


@pytest.mark.parametrize(
    "broken",
    [
        ("int rows, commanded;", "int rows, commanded, extra;"),
        ("double period, max_speed;", "int period; double max_speed;"),
        ("int warning_counts[3];", "int warning_counts[4];"),
    ],
    ids=["field added", "type changed", "array length changed"],
)
def test_a_change_on_the_c_side_only_is_caught(broken):
    old, new = broken
    assert old in C_SOURCE
    c_fields = c_struct_fields(C_SOURCE.replace(old, new), "ImpedanceLoop")
    py_fields = list(_Loop._fields_)
    same = len(c_fields) == len(py_fields) and all(
        a[0] == b[0] and _same_type(a[1], b[1]) for a, b in zip(py_fields, c_fields, strict=True)
    )
    assert not same
