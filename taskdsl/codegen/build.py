"""Building the generated C: DAQP compiled once per environment, the controller per spec."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
from pathlib import Path

from taskdsl.errors import CompileError, ToolchainError
from taskdsl.outdir import MANIFEST, file_sha256, owned_entries
from taskdsl.resources import build_once, cache_dir, codegen_dir

CFLAGS = ("-O3", "-fPIC", "-std=c99", "-D_POSIX_C_SOURCE=200112L")


def compiler() -> str:
    """The C compiler: $CC, else cc/gcc/clang found on PATH."""
    for candidate in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if candidate and shutil.which(candidate):
            return candidate
    raise ToolchainError("no C compiler found; install one (Debian/Ubuntu: apt-get install gcc) or set CC")


def run_compiler(command: list[str], cwd: Path) -> None:
    """Run a compiler command in ``cwd``; its error output becomes a CompileError."""
    result = subprocess.run(command, cwd=cwd, capture_output=True, text=True)
    if result.returncode != 0:
        raise CompileError(f"C build failed in {cwd}:\n$ {' '.join(command)}\n{result.stderr[-4000:]}")


def daqp_library() -> Path:
    """A position-independent static DAQP library, built once and cached."""
    source = codegen_dir() / "third_party" / "daqp"
    cc = compiler()
    digest = hashlib.sha256(" ".join((cc, *CFLAGS)).encode())
    for path in sorted(source.rglob("*.[ch]")):
        digest.update(path.read_bytes())
    final = cache_dir() / f"daqp-{digest.hexdigest()[:16]}"

    def build(work: Path) -> None:
        objects = []
        for c_file in sorted((source / "src").glob("*.c")):
            obj = work / (c_file.stem + ".o")
            run_compiler([cc, *CFLAGS, "-I", str(source / "include"), "-c", str(c_file), "-o", str(obj)], work)
            objects.append(str(obj))
        run_compiler(["ar", "rcs", "libdaqp.a", *objects], work)
        for name in objects:
            os.remove(name)

    # build_once checks the entry's recorded digests and rebuilds a damaged archive.
    build_once(final, build)
    return final / "libdaqp.a"


def build_library(folder: Path, prefix: str, library: str) -> Path:
    """Compiles the generated sources in ``folder`` into the shared library ``library``."""
    cc = compiler()
    daqp = daqp_library()
    try:
        run_compiler(
            [
                cc,
                *CFLAGS,
                "-shared",
                "-I",
                ".",
                "-I",
                "daqp/include",
                "-o",
                library,
                f"{prefix}.c",
                f"{prefix}_problem.c",
                str(daqp),
                "-lm",
            ],
            folder,
        )
    except CompileError as exc:
        raise CompileError(
            f"{exc}\n(the cached DAQP library linked here is {daqp}; if the error points at it, "
            f"delete {daqp.parent} and taskdsl rebuilds it)"
        ) from None
    return folder / library


def seal_manifest(folder: Path, library: str) -> dict:
    """Record the built library's sha256 and the folder's files in its manifest."""
    path = folder / MANIFEST
    data = json.loads(path.read_text())
    data["library_sha256"] = file_sha256(folder / library)
    data["files"] = sorted({*owned_entries(folder), MANIFEST})
    path.write_text(json.dumps(data, indent=2) + "\n")
    return data
