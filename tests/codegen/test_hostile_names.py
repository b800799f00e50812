"""Names from a robot file or a spec never become code (issue 12.1).

A URDF joint named ``j */ ... __attribute__((constructor)) ... system("...") ... /*`` used to
close the comment of the reverse-priority stage table and run its command when the library
loaded. Names now reach the C only as escaped string literals (``emit.c_string``); comments
carry indices. The tests compile a robot with hostile joint and frame names under every
strategy, and check the one escaping function against every C-special sequence by
compiling a program that prints what it escaped.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from taskdsl import pipeline
from taskdsl.codegen.emit import c_string
from taskdsl.errors import SpecError
from taskdsl.levels import STRATEGIES

FIXTURE = Path(__file__).resolve().parent.parent / "model" / "fixtures" / "three_link.urdf"
MARKER = "PWN"  # in every hostile name, so that any copy of one in the C can be found

# The attack of the issue (without its newlines, which validate now refuses) and the other
# sequences that mean something to C: comment ends and starts, line comments with a
# trigraph line splice, quotes, backslashes, trigraphs, preprocessor and printf directives.
HOSTILE_JOINTS = {
    "yaw": f'{MARKER}0 */ }}; __attribute__((constructor)) static void pwn(void){{ system("touch PWNED"); }} '
    "static const stage_t x[] = { /*",
    "pitch": f'{MARKER}1 // ??/ line splice \\ "); system("touch PWNED"); printf("',
    "skew": f"{MARKER}2 ??= define ??( ??) ??' ??< ??> ??! ??- %n %s #include <stdlib.h>",
    "extend": f'{MARKER}3 /* " \\" \\\\ */ */',
}
HOSTILE_FRAME = f'{MARKER}_ee */ #define return system("touch PWNED"); /* // \\'

EVERY_SEQUENCE = [
    "*/",
    "/*",
    "//",
    '"',
    "\\",
    "\n",
    "\r\n",
    "\t",
    "??=",
    "??/",
    "??'",
    "??(",
    "??)",
    "??!",
    "??<",
    "??>",
    "??-",
    "#",
    "%n",
    "\0",
    "\x7f",
    "é",
    "日本",
    "\U0001f600",
    "\\\n",
    "?\\?",
    "\\0",
    "\\x41",
    "1",
]


def hostile_urdf(folder: Path, joints: dict[str, str], frame: str) -> Path:
    """three_link.urdf with its joints and its end link renamed (ElementTree escapes the XML)."""
    tree = ET.parse(FIXTURE)
    for joint in tree.getroot().iter("joint"):
        joint.set("name", joints.get(joint.get("name"), joint.get("name")))
    for element in tree.getroot().iter():
        for key in ("name", "link"):
            if element.get(key) == "ee" and element.tag in ("link", "child"):
                element.set(key, frame)
    path = folder / "hostile.urdf"
    tree.write(path, encoding="utf-8", xml_declaration=True)
    return path


def hostile_spec(folder: Path, strategy: str) -> Path:
    """Every task type that carries robot names: joint rows by name, a task on the hostile frame."""
    quote = json.dumps  # a JSON string is a YAML double-quoted scalar
    pitch = quote(HOSTILE_JOINTS["pitch"])
    text = f"""taskdsl: 1
name: hostile_{strategy}
robot: {{urdf: hostile.urdf}}
controller: {{rate: 500 Hz, strategy: {strategy}}}
tasks:
  - {{name: posture_range, priority: 1, type: joint_position, min: -1, max: 1, gain: 1}}
  - {{name: reach, priority: 2, type: position, frame: {quote(HOSTILE_FRAME)}, target: [0.2, 0.1, 0.5], gain: 1}}
  - {{name: one_joint, priority: 3, type: joint_position, subspace: [{pitch}], target: 0.1, gain: 1}}
"""
    path = folder / f"hostile_{strategy}.yaml"
    path.write_text(text)
    return path


def c_regions(source: str) -> list[tuple[str, int, int]]:
    """``(kind, start, end)`` of every comment, string literal and character literal of C source."""
    regions, i, n = [], 0, len(source)
    while i < n:
        if source.startswith("/*", i):
            end = source.find("*/", i + 2)
            end = n if end < 0 else end + 2
            regions.append(("comment", i, end))
        elif source.startswith("//", i):
            end = source.find("\n", i)
            end = n if end < 0 else end
            regions.append(("comment", i, end))
        elif source[i] in "\"'":
            end = i + 1
            while end < n and source[end] not in (source[i], "\n"):
                end += 2 if source[end] == "\\" else 1
            end += 1
            regions.append(("string" if source[i] == '"' else "char", i, end))
        else:
            i += 1
            continue
        i = end
    return regions


def outside_string_literals(source: str) -> str:
    """The source with its string literals blanked: what the compiler reads as code or comments."""
    kept, last = [], 0
    for kind, start, end in c_regions(source):
        if kind == "string":
            kept.append(source[last:start])
            last = end
    return "".join(kept) + source[last:]


@pytest.fixture(scope="module")
def hostile_folder(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("hostile")
    hostile_urdf(folder, HOSTILE_JOINTS, HOSTILE_FRAME)
    return folder


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_hostile_robot_names_never_reach_the_generated_c(strategy, hostile_folder, monkeypatch):
    monkeypatch.chdir(hostile_folder)  # where a constructor's "touch PWNED" would land
    spec = hostile_spec(hostile_folder, strategy)
    validation = pipeline.validate(spec)
    assert set(HOSTILE_JOINTS.values()) <= set(validation.robot.joint_names)
    out = hostile_folder / f"out_{strategy}"
    controller = pipeline.compile(spec, out)

    sources = sorted(p for p in out.rglob("*") if p.suffix in (".c", ".h"))
    assert any(p.name == "example_main.c" for p in sources)
    for path in sources:
        text = path.read_text(errors="surrogateescape")
        code = outside_string_literals(text)
        assert MARKER not in code, f"{path.name}: a robot name is in the C outside a string literal"
        assert "PWNED" not in code and "??" not in code, path.name
    # The names live in the manifest, verbatim.
    manifest = json.loads((out / "manifest.json").read_text())
    assert list(manifest["joint_names"]) == list(validation.robot.joint_names)
    assert HOSTILE_JOINTS["pitch"] in [row for task in manifest["tasks"] for row in task["rows"]]

    q = np.array([0.1, -0.2, 0.3, 0.02])
    controller.reset(q)
    result = controller.step(q, q)
    assert result.status == 0 and np.all(np.isfinite(result.qdot_v))
    assert not list(hostile_folder.rglob("PWNED")), "a name from the robot file ran as code"


def test_the_example_main_prints_task_names_through_escaped_literals(hostile_folder, monkeypatch):
    """The example program (built with the documented command, no Python) runs and prints its tasks."""
    monkeypatch.chdir(hostile_folder)
    out = hostile_folder / "out_example"
    pipeline.compile(hostile_spec(hostile_folder, "cascade"), out)
    command = json.loads((out / "manifest.json").read_text())["example_build"]
    subprocess.run(
        ["cc", "-fsyntax-only", "-Wall", "-Wextra", "-Werror", "-trigraphs", "example_main.c"],
        cwd=out,
        check=True,
        capture_output=True,
    )
    subprocess.run(command, shell=True, cwd=out, check=True, capture_output=True)
    printed = subprocess.run(["./example"], cwd=out, check=True, capture_output=True, text=True).stdout
    assert [line.split(":")[0] for line in printed.splitlines()[1:]] == ["posture_range", "reach", "one_joint"]
    assert not list(hostile_folder.rglob("PWNED"))


def test_c_string_survives_every_c_special_sequence(tmp_path):
    """A C program prints each escaped literal; its bytes are the name's UTF-8 bytes."""
    texts = EVERY_SEQUENCE + ["".join(EVERY_SEQUENCE), *HOSTILE_JOINTS.values(), HOSTILE_FRAME, "a\0" + "7"]
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    # 0xff separates the texts: no UTF-8 text holds that byte (some hold NUL).
    lines = [f"    fwrite({c_string(t)}, 1, sizeof({c_string(t)}) - 1, stdout); putchar(255);" for t in texts]
    program = "#include <stdio.h>\nint main(void) {\n" + "\n".join(lines) + "\n    return 0;\n}\n"
    for literal in map(c_string, texts):
        assert literal.isascii() and literal.isprintable(), literal  # no newline or other byte to misread
        assert "??" not in literal and "*" not in literal  # safe inside a comment too: it cannot open or close one
    source = tmp_path / "names.c"
    source.write_text(program)
    # -trigraphs: the strictest reading (ISO C before C23 replaces ??/ even inside literals).
    subprocess.run(
        [
            cc,
            "-std=c99",
            "-trigraphs",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-pedantic",
            "-o",
            str(tmp_path / "names"),
            str(source),
        ],
        check=True,
        capture_output=True,
    )
    printed = subprocess.run([str(tmp_path / "names")], check=True, capture_output=True).stdout
    assert printed.split(b"\xff")[:-1] == [t.encode("utf-8") for t in texts]


@pytest.mark.parametrize("name", ["joint3 */\n#include <stdlib.h>\n/*", "gelenk_\u00e9", "tab\there", "del\x7f"])
@pytest.mark.parametrize("kind", ["joint", "frame"])
def test_validate_refuses_robot_names_that_are_not_printable_ascii(name, kind, tmp_path):
    joints = {"skew": name} if kind == "joint" else {}
    hostile_urdf(tmp_path, joints, name if kind == "frame" else "ee")
    (tmp_path / "s.yaml").write_text(
        "taskdsl: 1\nname: s\nrobot:\n  urdf: hostile.urdf\ntasks:\n  - {name: p, type: joint_position, target: 0}\n"
    )
    with pytest.raises(SpecError) as caught:
        pipeline.validate(tmp_path / "s.yaml")
    (diagnostic,) = caught.value.diagnostics
    assert (diagnostic.location.line, diagnostic.location.col) == (4, 3)  # the spec's robot key's value
    assert kind in diagnostic.message and ascii(name) in diagnostic.message and "printable ASCII" in diagnostic.message
    assert str(diagnostic).isascii() and "\n" not in str(diagnostic)
