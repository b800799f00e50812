"""The compiler as a short list of named passes: load, bind, lower, emit, build.

Each pass can be run alone; :func:`compile` chains them and reuses an unchanged build.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from taskdsl.codegen import build_library, c_prefix, emit_sources, spec_digest
from taskdsl.errors import Diagnostic, SpecError, TaskdslError
from taskdsl.levels import Hierarchy, lower_hierarchy
from taskdsl.model import Robot, SymbolicKinematics, load_robot, symbolic_kinematics
from taskdsl.model.scene_check import scene_robot_diagnostics
from taskdsl.runtime import Controller
from taskdsl.spec import Spec, check_spec, load_spec
from taskdsl.spec.types import SOLVERS

Progress = Callable[[str], None]


def _stderr(message: str) -> None:
    print(f"taskdsl: {message}", file=sys.stderr, flush=True)


def _quiet(message: str) -> None:
    pass


# -- the passes ----------------------------------------------------------------------
def load(source: str | os.PathLike | Spec) -> Spec:
    """Pass 1: read and check a spec file, or check a spec built in Python (the same checks)."""
    if isinstance(source, Spec):
        check_spec(source)
        return source
    return load_spec(source)


def bind(spec: Spec) -> tuple[Robot, SymbolicKinematics]:
    """Pass 2: the robot model and its symbolic kinematics."""
    robot = load_robot(spec.robot, spec.base_dir)
    return robot, symbolic_kinematics(robot)


def check_scene(spec: Spec, robot: Robot) -> list[Diagnostic]:
    """Pass 2b (validate): what is wrong with the spec's ``scene:`` for the robot, as ``taskdsl sim`` checks it.

    The controller does not read the scene, so ``compile`` skips this pass.
    """
    return scene_robot_diagnostics(spec, robot, spec.controller.rate) if spec.scene is not None else []


def lower(spec: Spec, robot: Robot, kinematics: SymbolicKinematics) -> Hierarchy:
    """Pass 3: tasks bound to the robot and stacked into priority levels."""
    return lower_hierarchy(spec, robot, kinematics)


def emit_and_build(hierarchy: Hierarchy, out_dir: Path, digest: str, solver: str, progress: Progress) -> Path:
    """Passes 4-5: C sources rendered into a scratch folder, built, then moved into place.

    Nothing is left in ``out_dir`` when a pass fails: the folder is replaced only at the end.
    """
    prefix = c_prefix(hierarchy.name)
    library = f"lib{prefix}.so"
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    scratch = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=out_dir.parent))
    try:
        progress(f"emit C sources ({hierarchy.rows} task rows in {len(hierarchy.levels)} levels)")
        emit_sources(hierarchy, scratch, digest, solver, library)
        progress("build the shared library")
        build_library(scratch, prefix, library)
        if out_dir.exists():
            shutil.rmtree(out_dir)
        scratch.rename(out_dir)
    except BaseException:
        shutil.rmtree(scratch, ignore_errors=True)
        raise
    return out_dir


def _up_to_date(out_dir: Path, digest: str) -> bool:
    manifest = out_dir / "manifest.json"
    if not manifest.exists():
        return False
    try:
        data = json.loads(manifest.read_text())
    except ValueError:
        return False
    return data.get("spec_digest") == digest and (out_dir / data.get("library", "")).exists()


def compile(  # noqa: A001 - the product's verb
    source: str | os.PathLike | Spec,
    out_dir: str | os.PathLike,
    *,
    solver: str | None = None,
    progress: Progress | bool = False,
    force: bool = False,
) -> Controller:
    """Compiles a spec into ``out_dir`` (reusing an unchanged build) and loads it."""
    report = _stderr if progress is True else (progress or _quiet)
    out_dir = Path(out_dir)
    report("load and check the spec")
    spec = load(source)
    solver = solver or spec.controller.solver
    if solver not in SOLVERS:
        raise TaskdslError(f"unknown solver '{solver}'; available: {', '.join(SOLVERS)}")
    report("bind to the robot model")
    robot, kinematics = bind(spec)
    digest = spec_digest(spec, robot.digest, solver)
    if not force and _up_to_date(out_dir, digest):
        report(f"up to date: {out_dir}")
        return Controller(out_dir)
    report("lower tasks into QP levels")
    hierarchy = lower(spec, robot, kinematics)
    emit_and_build(hierarchy, out_dir, digest, solver, report)
    report(f"done: {out_dir}")
    return Controller(out_dir)


# -- validate / inspect --------------------------------------------------------------
@dataclass
class Validation:
    spec: Spec
    robot: Robot
    hierarchy: Hierarchy

    def summary(self) -> str:
        h = self.hierarchy
        return (
            f"{self.spec.source or self.spec.name}: ok: '{self.spec.name}', {len(self.spec.tasks)} tasks in "
            f"{len(h.levels)} levels ({h.rows} rows), robot {self.robot.name} ({h.n} joints), strategy {h.strategy.name}"
        )

    def describe(self) -> str:
        h = self.hierarchy
        defaults = h.parameters.defaults()
        by_name = {p.name: p for p in h.parameters.parameters}

        def values(name: str) -> str:
            p = by_name[name]
            if p.initial:
                return "initial"
            block = defaults[p.offset: p.offset + p.size]
            return "[" + ", ".join("-inf" if v <= -1e20 else "inf" if v >= 1e20 else f"{v:.4g}" for v in block) + "]"

        lines = [self.summary(), f"rate {h.rate:g} Hz, joints: {', '.join(h.joint_names)}",
                 "level 0 (hard): joint safety bounds on qdot_v (position, velocity, acceleration, torque)"]
        for p in ("limits.position_lower", "limits.position_upper", "limits.velocity", "limits.acceleration", "limits.torque", "controller.stiffness", "controller.regularization"):
            lines.append(f"    {p} = {values(p)}")
        for level in h.levels:
            lines.append(f"level {level.index + 1} (priority {level.priority}): {level.dim} rows")
            for task in (t for t in h.tasks if t.level == level.index):
                lines.append(f"  {task.name} [{task.type}] rows {', '.join(task.row_names)}, weight {task.weight:g}")
                lines.append(f"      min {values(task.name + '.min')}  max {values(task.name + '.max')}")
        return "\n".join(lines)


def validate(source: str | os.PathLike | Spec) -> Validation:
    """Runs every pass up to code generation; raises SpecError with all errors found."""
    spec = load(source)
    robot, kinematics = bind(spec)
    scene_problems = check_scene(spec, robot)
    try:
        hierarchy = lower(spec, robot, kinematics)
    except SpecError as exc:
        raise SpecError(scene_problems + exc.diagnostics) from None
    if scene_problems:
        raise SpecError(scene_problems)
    return Validation(spec, robot, hierarchy)
