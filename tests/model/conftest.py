"""Shared fixtures of the model tests.

The symbolic kinematics need the C++ bridge, which takes about a minute to build the first
time in an environment; it is cached on disk, and the session-scoped fixtures below make
every test of a run share one in-process copy too.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from taskdsl import resources
from taskdsl.model import Robot, SymbolicKinematics, bridge, load_robot, symbolic_kinematics
from taskdsl.spec.types import RobotSpec

FIXTURES = Path(__file__).parent / "fixtures"


@pytest.fixture(scope="session")
def lwr4() -> Robot:
    return load_robot(RobotSpec(builtin="lwr4"), ".")


@pytest.fixture(scope="session")
def three_link() -> Robot:
    # A nonzero armature, so that M(q) is checked with armature on the second robot too.
    return load_robot(RobotSpec(builtin=None, urdf="three_link.urdf"), FIXTURES, armature=[0.0, 0.02, 0.005, 0.1])


@pytest.fixture(scope="session", params=["lwr4", "three_link"])
def robot(request: pytest.FixtureRequest) -> Robot:
    return request.getfixturevalue(request.param)


@pytest.fixture(scope="session")
def kin(robot: Robot) -> SymbolicKinematics:
    return symbolic_kinematics(robot)


@pytest.fixture
def private_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """$TASKDSL_CACHE pointed at an empty folder holding a copy of the bridge's entry.

    For tests that damage or lock cache entries: they must not touch the entries of the
    cache the session uses, which other runs rely on; the copy saves the bridge's 2-minute build.
    """
    if bridge.has_pinocchio_casadi():
        pytest.skip("pinocchio.casadi is available: the bridge is not used")
    shared = bridge.ensure_bridge().parent  # built once per environment (about 2 min)
    cache = tmp_path / "cache"
    cache.mkdir()
    shutil.copytree(shared, cache / shared.name, symlinks=False)
    monkeypatch.setenv("TASKDSL_CACHE", str(cache))
    assert resources.damage(cache / shared.name) is None
    return cache
