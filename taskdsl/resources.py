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
    # Data folders are namespace packages (no __init__.py); ask the import system where it
    # mapped them (the source tree in an editable install, site-packages otherwise).
    spec = importlib.util.find_spec(name)
    assert spec is not None and spec.submodule_search_locations, name
    return Path(next(iter(spec.submodule_search_locations)))
