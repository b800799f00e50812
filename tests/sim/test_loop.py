"""The C simulation loop: a compiled controller called from C and the same controller
called back through Python give the same log, bit for bit; a stand-in's exception ends
the run with that exception."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from taskdsl import pipeline
from taskdsl.model import load_robot
from taskdsl.sim.run import simulate
from tests.sim.conftest import HoldController, scene_spec

SPEC = Path(__file__).resolve().parents[2] / "specs" / "table3_cup_holding.yaml"


class PythonSide:
    """Forwards to a compiled controller, so the loop must call it back through Python."""

    def __init__(self, controller):
        self._controller = controller

    def __getattr__(self, name):
        return getattr(self._controller, name)


def test_c_and_callback_paths_log_the_same(tmp_path):
    spec = pipeline.load(SPEC)  # with a disturbance: chunks end at its start and end
    controller = pipeline.compile(spec, tmp_path / "controller")
    robot = load_robot(spec.robot, spec.base_dir)
    direct = simulate(spec, controller, robot, duration=3.0, progress=False).log
    called_back = simulate(spec, PythonSide(controller), robot, duration=3.0, progress=False).log
    assert len(direct) == len(called_back) == 1500
    for key, value in direct.arrays.items():
        assert np.array_equal(value, called_back[key], equal_nan=True), key
    assert np.abs(direct["q_v"][-1] - direct["q_v"][0]).max() > 1e-3  # it did move


def test_an_exception_in_a_stand_in_controller_ends_the_run(robot):
    def fail_at_7(k, q, q_v):
        if k == 7:
            raise ValueError("stand-in failed")
        return np.zeros(7)

    with pytest.raises(ValueError, match="stand-in failed"):
        simulate(scene_spec("duration: 0.1 s\n"), HoldController(qdot_v=fail_at_7), robot, progress=False)
