"""A private build cache for tests that damage or lock cache entries.

It starts with a copy of the bridge executable's entry (a 2-minute build) from the cache the
session uses, never with that cache itself: the tests below must not touch entries other
runs rely on.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from taskdsl import resources
from taskdsl.model import bridge


@pytest.fixture
def private_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """$TASKDSL_CACHE pointed at an empty folder holding a copy of the bridge's entry."""
    if bridge.has_pinocchio_casadi():
        pytest.skip("pinocchio.casadi is available: the bridge is not used")
    shared = bridge.ensure_bridge().parent  # built once per environment (about 2 min)
    cache = tmp_path / "cache"
    cache.mkdir()
    shutil.copytree(shared, cache / shared.name, symlinks=False)
    monkeypatch.setenv("TASKDSL_CACHE", str(cache))
    assert resources.damage(cache / shared.name) is None
    return cache
