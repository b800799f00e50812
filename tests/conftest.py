"""Fixtures shared by the pipeline tests: shipped specs, bound robots, compiled controllers."""

from __future__ import annotations

from pathlib import Path

import pytest

from taskdsl import pipeline

ROOT = Path(__file__).resolve().parent.parent
SPECS = ROOT / "specs"
SHIPPED_SPECS = sorted(SPECS.glob("*.yaml"))


def _hypothesis_without_local_constants() -> None:
    """Make the property tests' examples depend on their seed only.

    Hypothesis (6.131 and later) also draws numbers found in the source of the code under
    test, collected from the modules loaded at that moment: the examples of a derandomized
    test then change with every edit to taskdsl and with which modules earlier tests
    imported (tests/properties drew a different spec after tests/runtime had run). No
    setting turns it off, so the collector is replaced by an empty one.
    """
    try:
        from hypothesis.internal.conjecture import providers
    except ImportError:
        return
    if hasattr(providers, "_get_local_constants") and hasattr(providers, "Constants"):
        providers._get_local_constants = providers.Constants


_hypothesis_without_local_constants()


def specs_with_strategy(strategy: str) -> list[Path]:
    """The shipped specs that select ``strategy`` (the cascade is the default)."""
    return [path for path in SHIPPED_SPECS if pipeline.load(path).controller.strategy == strategy]


CASCADE_SPECS = specs_with_strategy("cascade")


@pytest.fixture(scope="session")
def compiled(tmp_path_factory):
    """compiled(spec_path_or_spec) -> (Controller, Hierarchy), compiled once per session."""
    cache: dict[str, tuple] = {}
    root = tmp_path_factory.mktemp("controllers")

    def get(source):
        spec = pipeline.load(source)
        key = str(source) if not isinstance(source, (str, Path)) else str(Path(source).resolve())
        if key not in cache:
            robot, kinematics = pipeline.bind(spec)
            hierarchy = pipeline.lower(spec, robot, kinematics)
            controller = pipeline.compile(spec, root / f"{spec.name}_{len(cache)}")
            cache[key] = (controller, hierarchy)
        return cache[key]

    return get
