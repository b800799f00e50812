"""Fixtures of the simulation tests: the built-in robot, scene specs from YAML text, and a
stand-in controller for runs that do not need the compiled one."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

from taskdsl.model import load_robot
from taskdsl.spec import loads_spec
from taskdsl.spec.types import RobotSpec

# A configuration with the tool pointing along +x in front of the base (used by the
# shipped Table II specs too): well away from joint limits and singularities.
Q_FRONT = np.radians([29, -8, 27, 83, 86, 56, -89])

SPEC_HEAD = """\
taskdsl: 1
name: scene_test
robot: lwr4
controller: {rate: 500 Hz, stiffness: 200 Nm/rad}
tasks:
  - {name: hold, type: joint_position, target: initial, gain: 1}
"""


@pytest.fixture(scope="session")
def robot():
    return load_robot(RobotSpec(), ".")


def scene_spec(scene_yaml: str, filename: str = "scene_test.yaml"):
    """A spec with one joint task and the given ``scene:`` section (YAML text, unindented)."""
    text = SPEC_HEAD + "scene:\n" + textwrap.indent(textwrap.dedent(scene_yaml), "  ")
    return loads_spec(text, filename)


class HoldController:
    """Stands in for a compiled controller: ``qdot_v`` from a callback, no tasks.

    Args:
        qdot_v: ``f(k, q, q_v) -> qdot_v``; default: zero (q_v stays at q0).
    """

    def __init__(self, n: int = 7, rate: float = 500.0, qdot_v=None):
        self.n, self.rate = n, rate
        self._qdot_v = qdot_v or (lambda k, q, q_v: np.zeros(n))
        self.k = 0

    def reset(self, q0):
        self.k = 0

    def step(self, q, q_v):
        qdot_v = np.asarray(self._qdot_v(self.k, q, q_v), dtype=float)
        self.k += 1
        inf = np.full(self.n, np.inf)
        return _Result(qdot_v, -inf, inf)


class _Result:
    def __init__(self, qdot_v, lower, upper):
        self.qdot_v = qdot_v
        self.status = 0
        self.level_status = (1,)
        self.slacks = (np.zeros(1),)
        self.tasks = {"hold": (np.zeros(1), np.zeros(1), np.zeros(1))}
        self.joint_velocity_lower = lower
        self.joint_velocity_upper = upper
