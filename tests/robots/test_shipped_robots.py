"""The shipped specs of the example-robot-data arms (UR5, xArm7), their URDFs unmodified: validated,
compiled and simulated under every strategy with status 0, no hard-limit violation, the inequality and
orientation tasks held and the reach target met (cascade and hqp exactly; reverse_priority and ghc,
whose damping and smooth activation leave a small residual, within 1 cm)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from taskdsl import pipeline
from taskdsl.model import load_robot
from taskdsl.sim.metrics import final_task_error, limit_violations, status_counts, task_inside_fraction
from taskdsl.sim.run import simulate

SPECS = Path(__file__).resolve().parents[2] / "specs"
STRATEGIES = ("cascade", "hqp", "reverse_priority", "ghc")
#: Final reach error allowed, m: the QP strategies converge (about 1e-7 m after 6 s), the others get
#: within 6 mm (measured: 0.5-5.6 mm).
REACH_TOL = {"cascade": 1e-4, "hqp": 1e-4, "reverse_priority": 0.01, "ghc": 0.01}


@pytest.mark.parametrize("strategy", STRATEGIES)
@pytest.mark.parametrize("name", ["ur5_reach", "xarm7_reach"])
def test_shipped_arm_runs_under_every_strategy(share, tmp_path: Path, name: str, strategy: str) -> None:
    spec = pipeline.load(SPECS / f"{name}.yaml")
    spec = dataclasses.replace(
        spec, name=f"{spec.name}_{strategy}", controller=dataclasses.replace(spec.controller, strategy=strategy)
    )
    pipeline.validate(spec)
    controller = pipeline.compile(spec, tmp_path / "controller")
    robot = load_robot(spec.robot, spec.base_dir)
    result = simulate(spec, controller, robot, progress=False)
    assert result.completed
    log = result.log
    assert status_counts(log) == {0: len(log.t)}
    assert all(v == 0 for v in limit_violations(log).values()), limit_violations(log)
    assert task_inside_fraction(log, "above_table") == 1.0
    assert final_task_error(log, "point_down") < 1e-3
    assert final_task_error(log, "reach") < REACH_TOL[strategy]
    assert np.all(np.isfinite(log["q"]))
