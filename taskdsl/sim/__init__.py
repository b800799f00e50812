"""Stage 7: the MuJoCo simulation runner (``taskdsl sim``).

A compiled controller drives a MuJoCo model of the robot, built from the robot's own URDF
plus the spec's ``scene:``, whose joints are impedance-controlled about the virtual set
point q_v (:mod:`taskdsl.sim.arm`, stepped in C by :mod:`taskdsl.sim.loop`, run by
:mod:`taskdsl.sim.run`). The run is logged (:mod:`taskdsl.sim.log`, completed by
:mod:`taskdsl.sim.measurements`), measured (:mod:`taskdsl.sim.metrics`), summarized
(:mod:`taskdsl.sim.summary`), plotted (:mod:`taskdsl.sim.plot`) and optionally rendered
(:mod:`taskdsl.sim.video`). ``taskdsl compare`` is :mod:`taskdsl.comparison` (it crosses
the stages, as the pipeline does)::

    from taskdsl import pipeline
    from taskdsl.model import load_robot
    from taskdsl.sim import simulate

    spec = pipeline.load("specs/table2_point_to_point.yaml")
    result = simulate(spec, pipeline.compile(spec, "build/t2"), load_robot(spec.robot, spec.base_dir))
    print(result.realtime_factor, result.log.task("contact_force")[0][-1])

The names below load on first use, so that importing :mod:`taskdsl.sim.cli` (for the
argument parser) does not load MuJoCo.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

# Sets MUJOCO_GL for headless machines before anything here imports mujoco.
from taskdsl.sim import _gl  # noqa: F401

_EXPORTS = {
    "simulate": "taskdsl.sim.run",
    "SimResult": "taskdsl.sim.run",
    "ImpedanceArm": "taskdsl.sim.arm",
    "effective_limits": "taskdsl.sim.measurements",
    "Scene": "taskdsl.sim.scene",
    "build_scene": "taskdsl.sim.scene",
    "SimLog": "taskdsl.sim.log",
    "format_summary": "taskdsl.sim.summary",
    "plot_log": "taskdsl.sim.plot",
    "plot_comparison": "taskdsl.sim.plot",
    "add_sim_parser": "taskdsl.sim.cli",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'taskdsl.sim' has no attribute '{name}'")
