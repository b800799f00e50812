"""Building and running the C harnesses of ``codegen/harness/`` against compiled controllers.

The harnesses are compiled with the controller library's own flags
(:data:`taskdsl.codegen.build.CFLAGS`), so the numbers are those of the shipped code.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np

from taskdsl.codegen.build import CFLAGS, compiler, daqp_library
from taskdsl.errors import CompileError

from .common import REPO

HARNESS_DIR = REPO / "codegen" / "harness"
DAQP_DIR = REPO / "codegen" / "third_party" / "daqp"
LEVEL_HARNESS = Path(__file__).resolve().parent / "level_harness.c"
WRAPPED = ("malloc", "calloc", "realloc", "free")


def _run(command: list[str], cwd: Path) -> None:
    result = subprocess.run(command, cwd=cwd, capture_output=True, text=True, check=False)
    if result.returncode != 0:
        raise CompileError(f"harness build failed:\n$ {' '.join(command)}\n{result.stderr[-4000:]}")


def _manifest(folder: Path) -> dict:
    return json.loads((folder / "manifest.json").read_text())


def step_harness(folder: Path, exe: Path, *, count_alloc: bool = False, extra_flags: tuple[str, ...] = ()) -> Path:
    """Builds ``step_harness.c`` for the controller in ``folder``.

    Args:
        folder: a compiled controller output folder.
        exe: the executable to write.
        count_alloc: link the generated sources and the static DAQP library with
            ``-Wl,--wrap=malloc,...`` and count allocations; otherwise link the shipped
            shared library.
        extra_flags: appended to the compiler flags (e.g. ``-g`` for callgrind).

    Returns:
        ``exe``.
    """
    m = _manifest(folder)
    prefix = m["prefix"]
    defines = [
        f"-DTD_PREFIX={prefix}",
        f'-DTD_HEADER="{prefix}.h"',
        f"-DTD_N={m['n']}",
        f"-DTD_NP={m['parameter_count']}",
    ]
    source = str(HARNESS_DIR / "step_harness.c")
    command = [compiler(), *CFLAGS, *extra_flags, *defines, "-I", str(folder), "-I", str(folder / "daqp" / "include")]
    if count_alloc:
        wrap = "-Wl," + ",".join(f"--wrap={name}" for name in WRAPPED)
        command += [
            "-DTD_COUNT_ALLOC",
            source,
            str(folder / f"{prefix}.c"),
            str(folder / f"{prefix}_problem.c"),
            str(daqp_library()),
            wrap,
            "-lm",
            "-o",
            str(exe),
        ]
    elif extra_flags:
        # Profiling builds link the sources (with the same flags) so that symbols resolve.
        daqp_sources = sorted(str(p) for p in (folder / "daqp" / "src").glob("*.c"))
        command += [
            source,
            str(folder / f"{prefix}.c"),
            str(folder / f"{prefix}_problem.c"),
            *daqp_sources,
            "-lm",
            "-o",
            str(exe),
        ]
    else:
        command += [source, "-L", str(folder), f"-l:{m['library']}", f"-Wl,-rpath,{folder}", "-lm", "-o", str(exe)]
    exe.parent.mkdir(parents=True, exist_ok=True)
    _run(command, exe.parent)
    return exe


def level_harness(folder: Path, exe: Path) -> Path:
    """Builds ``level_harness.c`` (evaluate and each level timed apart) for the controller in ``folder``."""
    m = _manifest(folder)
    prefix = m["prefix"]
    command = [
        compiler(),
        *CFLAGS,
        f"-DTD_PREFIX={prefix}",
        f'-DTD_HEADER="{prefix}.h"',
        f"-DTD_N={m['n']}",
        f"-DTD_NP={m['parameter_count']}",
        "-I",
        str(folder),
        "-I",
        str(HARNESS_DIR),
        str(LEVEL_HARNESS),
        "-L",
        str(folder),
        f"-l:{m['library']}",
        f"-Wl,-rpath,{folder}",
        "-ldl",
        "-lm",
        "-o",
        str(exe),
    ]
    exe.parent.mkdir(parents=True, exist_ok=True)
    _run(command, exe.parent)
    return exe


def run_levels(exe: Path, data: Path, mode: str, levels: int, warmup: int, passes: int, work: Path) -> np.ndarray:
    """Runs the level harness: nanoseconds per call (rows) of evaluate and each level (columns)."""
    times = work / f"{exe.name}.{mode}.times.bin"
    proc = subprocess.run(
        [str(exe), str(data), mode, str(levels), str(warmup), str(passes), str(times)],
        capture_output=True,
        text=True,
        check=False,
    )
    if proc.returncode != 0:
        raise RuntimeError(f"{exe.name} failed (exit {proc.returncode}): {proc.stderr[-2000:]}")
    return np.fromfile(times, dtype=np.float64).reshape(-1, levels + 1)


def daqp_harness(exe: Path) -> Path:
    """Builds ``daqp_hiqp_harness.c`` against the vendored DAQP (static, same flags)."""
    command = [
        compiler(),
        *CFLAGS,
        "-I",
        str(DAQP_DIR / "include"),
        str(HARNESS_DIR / "daqp_hiqp_harness.c"),
        str(daqp_library()),
        "-lm",
        "-o",
        str(exe),
    ]
    exe.parent.mkdir(parents=True, exist_ok=True)
    _run(command, exe.parent)
    return exe


def run_timed(
    exe: Path, data: Path, warmup: int, passes: int, work: Path, count: int, n: int, wrapper: tuple[str, ...] = ()
) -> tuple[dict, np.ndarray, np.ndarray]:
    """Runs a harness and reads back its report, per-call times (ns) and outputs (count x n)."""
    times, outputs = work / f"{exe.name}.times.bin", work / f"{exe.name}.out.bin"
    proc = subprocess.run(
        [*wrapper, str(exe), str(data), str(warmup), str(passes), str(times), str(outputs)],
        capture_output=True,
        text=True,
        check=False,
    )
    if proc.returncode != 0:
        raise RuntimeError(f"{exe.name} failed (exit {proc.returncode}): {proc.stderr[-2000:]}")
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    return report, np.fromfile(times, dtype=np.float64), np.fromfile(outputs, dtype=np.float64).reshape(count, n)
