"""The generated C under valgrind memcheck and AddressSanitizer + UBSan: zero errors.

``codegen/harness/random_steps.c`` runs random states and parameters (and 10 % hostile
inputs: NaN, inf, 1e300, negative stiffness) through the generated step, destroying and
re-creating the workspace on the way. It is built from the compiled output folder with the
sources of the manifest's ``example_build`` (the harness replaces ``example_main.c``):

* with ``-g -O0 -fsanitize=address,undefined -fno-omit-frame-pointer
  -fno-sanitize-recover=all`` and run for :data:`STEPS` (10 000) steps, LeakSanitizer
  included (ASAN_OPTIONS/UBSAN_OPTIONS exitcode=99, so that a sanitizer report cannot pass
  for the harness's own exit status 1);
* with ``-g -O1`` and run under ``valgrind --error-exitcode=99 --leak-check=full
  --track-origins=yes`` for :data:`VALGRIND_STEPS` steps: the full 10 000 for Table II,
  :data:`DEFAULT_VALGRIND_STEPS` (2 000) for the others, because valgrind runs the step
  ~50x slower and the test should stay near a minute on a loaded 2-core machine.

The ``asan_works`` fixture first checks that gcc's ASan, LeakSanitizer and UBSan catch a
planted heap overflow, leak and signed overflow here (Debian's gcc-12 brings libasan8,
liblsan0 and libubsan1; nothing else to install). The valgrind tests are skipped where
valgrind is missing (``apt-get install valgrind``).

The specs: the shipped Table II and Table III, and two built here: an expression task
undefined on part of the space (``sqrt``, ``log``: the status -2 paths) and the three_link
fixture robot (a prismatic joint; rho = 0, so the RHO_MIN path). DAQP's sources are compiled
once per flag set and linked into every harness (they are the same vendored files in every
output folder; the digest is checked).

Besides memory errors, the harness checks every command (finite; inside the joint bounds;
zero with status -1). The harness counts two former bugs apart, now fixed and pinned by
tests: ``nonfinite_qdot`` (status 0 with NaN when an input was finite but huge, e.g.
q_v = 1e300) and ``crossed_bounds`` (negative runtime limits).
"""

from __future__ import annotations

import glob
import hashlib
import json
import os
import shlex
import shutil
import subprocess
from pathlib import Path

import pytest

from taskdsl.spec import ControllerSpec, RobotSpec, Spec, TaskSpec
from tests.conftest import SPECS

ROOT = Path(__file__).resolve().parents[2]
HARNESS = ROOT / "codegen" / "harness" / "random_steps.c"
STEPS = 10_000
VALGRIND_STEPS = {"table2_point_to_point": 10_000}  # others: DEFAULT_VALGRIND_STEPS
DEFAULT_VALGRIND_STEPS = 2_000
# -O0 builds four times faster than -O1 under the sanitizers and hides nothing from them.
SANITIZE = ["-g", "-O0", "-fsanitize=address,undefined", "-fno-omit-frame-pointer", "-fno-sanitize-recover=all"]
VALGRIND_FLAGS = ["-g", "-O1"]

UNDEFINED_EXPRESSION = Spec(
    name="undefined_expression",
    tasks=(
        TaskSpec(name="above", type="expression", expr="sqrt(position(tool).z - 0.9)", min=(0.1,), gain=2.0),
        TaskSpec(name="spread", type="expression", priority=2, expr="log(q[1] * q[3])", max=(1.0,), gain=1.0),
        TaskSpec(name="posture", type="joint_position", priority=3, target=(0.0,), gain=0.5),
    ),
)
THREE_LINK = Spec(
    name="three_link_mix",
    robot=RobotSpec(urdf=str(ROOT / "tests" / "model" / "fixtures" / "three_link.urdf")),
    controller=ControllerSpec(regularization=0.0),
    tasks=(
        TaskSpec(name="reach", type="position", frame="ee", min=(-0.2, -0.2, 0.3), max=(0.2, 0.2, 0.5), gain=3.0),
        TaskSpec(
            name="push", type="wrench", frame="ee", subspace=("fz",), min=(1.0,), max=(3.0,), gain=50.0, priority=2
        ),
        TaskSpec(name="soft", type="joint_torque", target=(0.0,), gain=10.0, priority=3),
    ),
)
CASES = {
    "table2_point_to_point": SPECS / "table2_point_to_point.yaml",
    "table3_cup_holding": SPECS / "table3_cup_holding.yaml",
    "undefined_expression": UNDEFINED_EXPRESSION,
    "three_link_mix": THREE_LINK,
}


def _example_build(folder: Path) -> tuple[str, list[str], list[str], list[str]]:
    """(compiler, generated sources, DAQP sources, other flags) of the manifest's example_build."""
    manifest = json.loads((folder / "manifest.json").read_text())
    words = shlex.split(manifest["example_build"])
    assert "example_main.c" in words and "-o" in words, manifest["example_build"]
    out = words.index("-o")
    del words[out : out + 2]  # "-o example"
    generated, daqp, flags = [], [], []
    for word in words[1:]:
        if word.startswith("-O") or word == "example_main.c":
            continue  # our optimization level; the harness replaces the example
        if "*" in word:
            daqp += sorted(glob.glob(str(folder / word)))
        elif word.endswith(".c"):
            generated.append(word)
        else:
            flags.append(word)
    return words[0], generated, daqp, flags


_DAQP_OBJECTS: dict[tuple, list[str]] = {}


def _daqp_objects(cc: str, sources: list[str], include: list[str], flags: list[str], root: Path) -> list[str]:
    """The DAQP sources compiled once per flag set (they are the same vendored files in every folder)."""
    digest = hashlib.sha256(b"".join(Path(source).read_bytes() for source in sources)).hexdigest()[:16]
    key = (digest, tuple(flags))
    if key not in _DAQP_OBJECTS:
        folder = root / f"daqp_{digest}_{len(_DAQP_OBJECTS)}"
        folder.mkdir(parents=True)
        result = subprocess.run(
            [cc, *flags, "-c", *include, *sources], cwd=folder, capture_output=True, text=True, timeout=600
        )
        assert result.returncode == 0, result.stderr
        _DAQP_OBJECTS[key] = sorted(str(path) for path in folder.glob("*.o"))
    return _DAQP_OBJECTS[key]


def build_harness(folder: Path, exe: Path, flags: list[str], scratch: Path) -> Path:
    """The harness built from the sources of the manifest's example_build, with ``flags`` added."""
    manifest = json.loads((folder / "manifest.json").read_text())
    cc, generated, daqp, other = _example_build(folder)
    include = [
        flag if not flag.startswith("-I") else "-I" + str(folder / flag[2:]) for flag in other if flag.startswith("-I")
    ]
    libraries = [flag for flag in other if not flag.startswith("-I")]
    objects = _daqp_objects(cc, daqp, include, flags, scratch)
    prefix = manifest["prefix"]
    command = [
        cc,
        *flags,
        "-Wall",
        "-I.",
        *include,
        "-o",
        str(exe),
        f"-DTD_PREFIX={prefix}",
        f"-DTD_PREFIX_UPPER={prefix.upper()}",
        f'-DTD_HEADER="{prefix}.h"',
        f"-DTD_N={manifest['n']}",
        f"-DTD_NP={manifest['parameter_count']}",
        str(HARNESS),
        *generated,
        *objects,
        *libraries,
    ]
    result = subprocess.run(command, cwd=folder, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    return exe


def report(result: subprocess.CompletedProcess) -> dict:
    lines = result.stdout.strip().splitlines()
    assert lines, result.stderr[-3000:]
    return json.loads(lines[-1])


def check_report(data: dict, steps: int) -> None:
    assert data["steps"] == steps
    assert data["violations"] == 0, data
    assert data["nonfinite_qdot"] == 0 and data["crossed_bounds"] == 0, data  # the two former bugs
    assert data["ok"] > 0 and data["nonfinite_input"] > 0, data  # both the solve and the -1 path ran
    # Every step's status is one of the header's codes (counted by name) or a failed level.
    assert sum(data["statuses"].values()) == steps, data
    assert data["statuses"]["OK"] == data["ok"] and data["statuses"]["LEVEL_FAILED"] == data["level_failed"], data


@pytest.fixture(scope="module")
def asan_works(tmp_path_factory):
    """gcc's ASan, LeakSanitizer and UBSan work here (Debian's gcc-12 pulls in libasan8, liblsan0, libubsan1)."""
    folder = tmp_path_factory.mktemp("asan_probe")
    probes = {
        "address": (
            "#include <stdlib.h>\n"
            "int main(int c, char **v) { char *p = malloc(4); p[3 + c] = 1; free(p); return 0; }\n",
            "heap-buffer-overflow",
        ),
        "leak": (
            "#include <stdlib.h>\nvoid *kept;\nint main(int c, char **v) { kept = malloc(64); kept = 0; return 0; }\n",
            "detected memory leaks",
        ),
        "undefined": (
            "#include <limits.h>\nint main(int c, char **v) { volatile int x = INT_MAX; x = x + c; return x < 0; }\n",
            "signed integer overflow",
        ),
    }
    for kind, (code, expected) in probes.items():
        source, exe = folder / f"{kind}.c", folder / kind
        source.write_text(code)
        sanitizer = "address" if kind == "leak" else kind
        build = subprocess.run(
            ["cc", "-g", f"-fsanitize={sanitizer}", "-fno-sanitize-recover=all", "-o", str(exe), str(source)],
            capture_output=True,
            text=True,
        )
        assert build.returncode == 0, f"cannot build with -fsanitize={kind}: {build.stderr}"
        run = subprocess.run([str(exe)], capture_output=True, text=True)
        assert run.returncode != 0 and expected in run.stderr, (
            f"-fsanitize={kind} did not report {expected!r}: {run.stderr}"
        )


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    return tmp_path_factory.mktemp("memory_safety")


@pytest.mark.parametrize("name", sorted(CASES))
def test_sanitizers_find_nothing(name, compiled, tmp_path, asan_works, scratch):
    controller, _ = compiled(CASES[name])
    exe = build_harness(controller.folder, tmp_path / "random_steps_asan", SANITIZE, scratch)
    env = {
        **os.environ,
        "ASAN_OPTIONS": "detect_leaks=1:halt_on_error=1:exitcode=99",
        "UBSAN_OPTIONS": "halt_on_error=1:print_stacktrace=1:exitcode=99",
    }
    result = subprocess.run([str(exe), str(STEPS), "1"], capture_output=True, text=True, env=env, timeout=300)
    assert result.returncode == 0, result.stderr[-5000:]
    assert "runtime error" not in result.stderr and "ERROR: " not in result.stderr, result.stderr[-5000:]
    check_report(report(result), STEPS)


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind is not installed (apt-get install valgrind)")
@pytest.mark.parametrize("name", sorted(CASES))
def test_valgrind_finds_nothing(name, compiled, tmp_path, scratch):
    controller, _ = compiled(CASES[name])
    exe = build_harness(controller.folder, tmp_path / "random_steps", VALGRIND_FLAGS, scratch)
    steps = VALGRIND_STEPS.get(name, DEFAULT_VALGRIND_STEPS)
    result = subprocess.run(
        [
            "valgrind",
            "--error-exitcode=99",
            "--leak-check=full",
            "--errors-for-leak-kinds=definite,indirect,possible",
            "--track-origins=yes",
            "-q",
            str(exe),
            str(steps),
            "2",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr[-5000:]
    assert "ERROR SUMMARY" not in result.stderr or "ERROR SUMMARY: 0 errors" in result.stderr, result.stderr[-5000:]
    check_report(report(result), steps)


def test_harness_sees_only_finite_commands(compiled, tmp_path, scratch):
    controller, _ = compiled(CASES["table3_cup_holding"])
    exe = build_harness(controller.folder, tmp_path / "random_steps", VALGRIND_FLAGS, scratch)
    result = subprocess.run([str(exe), str(STEPS), "1"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    assert report(result)["nonfinite_qdot"] == 0, result.stderr[-3000:]
