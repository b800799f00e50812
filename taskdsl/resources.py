"""Where the non-Python parts of taskdsl live once installed.

The C side (``codegen/``) and the MuJoCo assets (``sim/``) sit at the top of the repository
and are installed as data inside the package (see ``pyproject.toml``).
"""

from __future__ import annotations

import importlib.util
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
    import os

    root = os.environ.get("TASKDSL_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "taskdsl")
    return Path(root)
