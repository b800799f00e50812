"""The structures that cross languages agree: the header's ``<prefix>_output`` (compiled), the
ctypes struct of ``taskdsl.runtime.controller``, the manifest's "outputs" and the status codes.

The header's struct is generated from ``emit.OUTPUT_FIELDS``; the ctypes struct is written by
hand in the runtime. This test compiles two specs (four levels of several rows; one level of one row) and
compares them member by member: names, element types, lengths and byte offsets as the C
compiler lays them out (``offsetof``), and the size of the whole struct.
"""

from __future__ import annotations

import ctypes
import json
import re
import subprocess
from pathlib import Path

import pytest

from taskdsl import pipeline
from taskdsl.codegen.build import compiler
from taskdsl.codegen.emit import OUTPUT_FIELDS, STATUS_CODES
from taskdsl.levels import PROBLEM_OUTPUT_INDEX
from taskdsl.levels.hierarchy import KERNEL_INPUTS, KERNEL_OUTPUTS
from taskdsl.runtime.controller import OutputLayout, _output_struct
from taskdsl.spec.load import loads_spec
from tests.conftest import SPECS

ONE_ROW = """taskdsl: 1
name: struct_one_row
robot: lwr4
controller: {rate: 500 Hz, stiffness: 200 Nm/rad, regularization: 0.01, strategy: hqp}
tasks:
  - {name: height, priority: 1, type: position, frame: tool, subspace: [z], min: 0.2, max: 0.9, gain: 1}
"""

CTYPES = {ctypes.c_double: "double", ctypes.c_int: "int"}


def header_struct(header: str, prefix: str) -> list[tuple[str, str, int]]:
    """(name, C type, length) of each member of ``<prefix>_output`` in the header text."""
    body = re.search(r"typedef struct \{\n(.*?)\} " + re.escape(prefix) + r"_output;", header, re.S)
    assert body is not None, "no output struct in the header"
    members = []
    for line in body.group(1).splitlines():
        match = re.match(r"\s*(double|int) (\w+)(?:\[(\d+)\])?;", line)
        if match:
            members.append((match.group(2), match.group(1), int(match.group(3) or 1)))
    return members


def ctypes_struct(structure: type[ctypes.Structure]) -> list[tuple[str, str, int]]:
    members = []
    for name, kind in structure._fields_:
        if issubclass(kind, ctypes.Array):
            members.append((name, CTYPES[kind._type_], kind._length_))
        else:
            members.append((name, CTYPES[kind], 1))
    return members


def c_offsets(folder: Path, prefix: str, names: list[str]) -> tuple[list[int], int]:
    """offsetof each member and sizeof the struct, from the C compiler."""
    source = folder / "offsets.c"
    prints = "".join(f'    printf("%zu\\n", offsetof({prefix}_output, {name}));\n' for name in names)
    source.write_text(
        f'#include <stddef.h>\n#include <stdio.h>\n#include "{prefix}.h"\n'
        f'int main(void) {{\n{prints}    printf("%zu\\n", sizeof({prefix}_output));\n    return 0;\n}}\n'
    )
    binary = folder / "offsets"
    subprocess.run([compiler(), "-std=c99", "-o", str(binary), str(source)], cwd=folder, check=True)
    values = [int(v) for v in subprocess.run([str(binary)], capture_output=True, text=True, check=True).stdout.split()]
    return values[:-1], values[-1]


@pytest.mark.parametrize("source", ["table2", "one_row"])
def test_header_ctypes_and_manifest_describe_one_output_struct(source, tmp_path):
    spec = pipeline.load(SPECS / "table2_point_to_point.yaml") if source == "table2" else loads_spec(ONE_ROW, "<t>")
    folder = tmp_path / "out"
    pipeline.compile(spec, folder)
    manifest = json.loads((folder / "manifest.json").read_text())
    prefix = manifest["prefix"]
    header = header_struct((folder / f"{prefix}.h").read_text(), prefix)

    structure = _output_struct(manifest["n"], manifest["rows"], len(manifest["levels"]))
    assert header == ctypes_struct(structure)
    assert [name for name, _, _ in header] == [f.name for f in OUTPUT_FIELDS]
    # The manifest gives the used lengths; the C arrays have at least one element.
    assert [(o["name"], max(o["size"], 1)) for o in manifest["outputs"]] == [(name, n) for name, _, n in header]

    offsets, size = c_offsets(folder, prefix, [name for name, _, _ in header])
    assert offsets == [getattr(structure, name).offset for name, _, _ in header]
    assert size == ctypes.sizeof(structure)
    # The runtime's flat view of the struct (doubles, then ints) matches the C offsets.
    layout = OutputLayout.of(manifest)
    for (name, kind, _), offset in zip(header, offsets, strict=True):
        if kind == "double":
            assert 8 * layout.slices[name][0] == offset
    assert 8 * layout.doubles == offsets[[name for name, _, _ in header].index("level_status")]


def test_status_codes_come_from_the_one_table(tmp_path):
    controller = pipeline.compile(loads_spec(ONE_ROW, "<t>"), tmp_path / "out")
    manifest = controller.manifest
    prefix = manifest["prefix"].upper()
    header = (tmp_path / "out" / f"{manifest['prefix']}.h").read_text()
    defined = {m.group(1): int(m.group(2)) for m in re.finditer(rf"#define {prefix}_([A-Z_]+) \(?(-?\d+)\)?\n", header)}
    codes = {name: value for name, value, _ in STATUS_CODES}
    assert {k: v for k, v in defined.items() if k in codes} == codes
    x_macro = re.search(rf"#define {prefix}_STATUS_CODES\(X\) (.*)\n", header)
    assert x_macro is not None
    assert re.findall(r"X\((\w+), \(?(-?\d+)\)?\)", x_macro.group(1)) == [(n, str(v)) for n, v, _ in STATUS_CODES]
    assert manifest["status_codes"] == {
        **{str(value): meaning for _, value, meaning in STATUS_CODES},
        "k>0": "QP of level k failed",
    }


def test_generated_c_addresses_the_problem_function_by_the_python_names(tmp_path):
    """The C's PROBLEM_IN_<NAME> and PROBLEM_OUT_<NAME> indices are the positions in the CasADi
    function it evaluates (the hierarchy's kernel: the problem's inputs and the sin and cos of the
    configurations; the problem's outputs, the joint angles for the joint bounds)."""
    spec = loads_spec(ONE_ROW, "<t>")
    controller = pipeline.compile(spec, tmp_path / "out")
    source = (tmp_path / "out" / f"{controller.manifest['prefix']}.c").read_text()
    for kind, names in (("IN", KERNEL_INPUTS), ("OUT", KERNEL_OUTPUTS)):
        enum = dict(re.findall(rf"PROBLEM_{kind}_(\w+) = (\d+)", source))
        assert {name.lower(): int(i) for name, i in enum.items()} == {n.lower(): i for i, n in enumerate(names)}
    robot, kinematics = pipeline.bind(spec)
    hierarchy = pipeline.lower(spec, robot, kinematics)
    assert hierarchy.kernel.name_in() == list(KERNEL_INPUTS)
    assert [hierarchy.kernel.name_out(i) for i in range(hierarchy.kernel.n_out())] == list(KERNEL_OUTPUTS)
    assert [hierarchy.problem.name_out(i) for i in range(hierarchy.problem.n_out())] == list(PROBLEM_OUTPUT_INDEX)
    assert set(KERNEL_OUTPUTS) - {"q_angle", "q_v_angle"} == set(PROBLEM_OUTPUT_INDEX) - {"qdot_lower", "qdot_upper"}
    # Every result pointer is set by name, none by a number.
    assert re.search(r"(res|arg)\[\d+\] =", source) is None
