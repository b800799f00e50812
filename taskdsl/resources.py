"""Where the non-Python parts of taskdsl live once installed.

The C side (``codegen/``) and the MuJoCo assets (``sim/``) sit at the top of the repository
and are installed as data inside the package (see ``pyproject.toml``).
"""

from __future__ import annotations

import fcntl
import importlib.util
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path


def codegen_dir() -> Path:
    """The installed ``codegen/`` folder: C templates, the C++ bridge, vendored DAQP."""
    return _data_package("taskdsl._codegen")


def sim_dir() -> Path:
    """The installed ``sim/`` folder: MuJoCo scene assets."""
    return _data_package("taskdsl._sim")


def robots_dir() -> Path:
    """Built-in robot model files (URDF)."""
    return Path(__file__).parent / "model" / "robots"


def _data_package(name: str) -> Path:
    # Installed, the data folders are namespace packages inside taskdsl (no __init__.py):
    # ask the import system where they are. Run from a source checkout (the checkout's
    # taskdsl/ shadowing the installed mapping), they are the top-level folders beside it.
    try:
        spec = importlib.util.find_spec(name)
    except ImportError:
        spec = None
    if spec is not None and spec.submodule_search_locations:
        return Path(next(iter(spec.submodule_search_locations)))
    return Path(__file__).resolve().parent.parent / {"taskdsl._codegen": "codegen", "taskdsl._sim": "sim"}[name]


def cache_dir() -> Path:
    """Per-user cache of build products that outlive one compile ($TASKDSL_CACHE overrides)."""
    root = os.environ.get("TASKDSL_CACHE")
    return Path(root).expanduser() if root else Path.home() / ".cache" / "taskdsl"


def build_once(final: Path, build: Callable[[Path], None]) -> None:
    """Fill ``final`` (a folder) with ``build(tmp)`` unless it exists; safe against races."""
    if final.is_dir():
        return
    final.parent.mkdir(parents=True, exist_ok=True)
    with open(final.parent / f".{final.name}.lock", "w") as lock:
        # A second process (CI beside a user) waits here instead of compiling the same thing
        # on the same two cores; the rename below still guards file systems without flock.
        fcntl.flock(lock, fcntl.LOCK_EX)
        if final.is_dir():
            return
        tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.", dir=final.parent))
        try:
            build(tmp)
            try:
                # rename(2) of a folder onto an existing non-empty folder fails: if another
                # process finished first, keep its copy (same inputs, same content).
                os.rename(tmp, final)
            except OSError:
                if not final.is_dir():
                    raise
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
