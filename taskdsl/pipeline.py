"""The compiler as a short list of named passes: load, check, bind, lower, emit, build.

Each pass can be run alone; :func:`compile` chains them and reuses an unchanged build.
Every spec goes through :func:`check` between load and bind, however it was built (a YAML
file or :class:`~taskdsl.spec.Spec` objects made in Python).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from taskdsl.codegen import build_library, c_prefix, emit_sources, seal_manifest, spec_digest
from taskdsl.errors import Diagnostic, SpecError, TaskdslError
from taskdsl.levels import STRATEGIES, Hierarchy, lower_hierarchy
from taskdsl.levels.hierarchy import strategy_of
from taskdsl.model import (
    Robot,
    SymbolicKinematics,
    builtin_robot_names,
    load_robot,
    robot_diagnostics,
    symbolic_kinematics,
)
from taskdsl.model.scene_check import initial_configuration, scene_robot_diagnostics
from taskdsl.outdir import damaged_library, read_manifest, replace_folder
from taskdsl.runtime import Controller
from taskdsl.spec import Spec
from taskdsl.spec import json_schema as spec_json_schema
from taskdsl.spec.check import IDENTIFIER, by_position, one_of, spec_diagnostics
from taskdsl.spec.load import read_spec, read_spec_file
from taskdsl.spec.types import SOLVERS

Progress = Callable[[str], None]


def _stderr(message: str) -> None:
    print(f"taskdsl: {message}", file=sys.stderr, flush=True)


def _quiet(message: str) -> None:
    pass


# -- the passes ----------------------------------------------------------------------
def load(source: str | os.PathLike | Spec) -> Spec:
    """Passes 1 and 1b: read a spec file (or take a spec built in Python), then :func:`check` it.

    Raises:
        SpecError: every problem found while reading and checking, together, in file order.
    """
    if isinstance(source, Spec):
        return check(source)
    return check(*read_spec_file(source))


def loads(text: str | bytes, filename: str = "<string>") -> Spec:
    """:func:`load` for YAML text (``filename`` as in :func:`taskdsl.spec.load.read_spec`)."""
    return check(*read_spec(text, filename))


def check(spec: Spec | None, found: Iterable[Diagnostic] = ()) -> Spec:
    """Pass 1b: the check pass, one for every spec however it was built.

    The spec layer's consistency checks (:func:`taskdsl.spec.check.spec_diagnostics`), then
    the names that later layers own: the robot (a built-in model of :mod:`taskdsl.model`, or
    a URDF file that exists) and the strategy (one of the levels registry, and that
    strategy's own ``check``).

    Args:
        spec: the spec; ``None`` when reading found no spec at all.
        found: what reading it reported (collected with the check's own diagnostics).

    Returns:
        ``spec``, when nothing is wrong.

    Raises:
        SpecError: every problem, in file order.
    """
    diagnostics = list(found)
    if spec is not None:
        diagnostics += spec_diagnostics(spec)
        diagnostics += [d for d in robot_diagnostics(spec.robot, spec.base_dir) if d.location not in spec.unloaded]
        diagnostics += _strategy_diagnostics(spec, consistent=not diagnostics)
    if diagnostics or spec is None:
        raise SpecError(by_position(diagnostics))
    return spec


def _strategy_diagnostics(spec: Spec, consistent: bool) -> list[Diagnostic]:
    """An unknown strategy (with the registered ones); the strategy's own check of a consistent spec."""
    name = spec.controller.strategy
    where = spec.controller.where("strategy")
    if where in spec.unloaded or not isinstance(name, str) or not IDENTIFIER.match(name):
        return []  # reported by the loader or by the spec check
    if name not in STRATEGIES:
        return [Diagnostic(where, f"unknown strategy {name!r}; {one_of(name, STRATEGIES)}")]
    if not consistent:
        return []  # a strategy's check may rely on what the spec check guarantees
    try:
        strategy_of(spec).check(spec)
    except SpecError as exc:
        return exc.diagnostics
    return []


def json_schema() -> dict[str, Any]:
    """The JSON Schema of spec files (``taskdsl schema``): the spec layer's, with the built-in robots' names."""
    return spec_json_schema(robots=builtin_robot_names())


def bind(spec: Spec) -> tuple[Robot, SymbolicKinematics]:
    """Pass 2: the robot model and its symbolic kinematics."""
    robot = load_robot(spec.robot, spec.base_dir)
    return robot, symbolic_kinematics(robot)


def check_scene(spec: Spec, robot: Robot) -> list[Diagnostic]:
    """Pass 2b (validate): what is wrong with the spec's ``scene:`` for the robot, as ``taskdsl sim`` checks it.

    The controller does not read the scene, so ``compile`` skips this pass; it checks only
    ``scene.initial``, where the generated example starts.
    """
    return scene_robot_diagnostics(spec, robot, spec.controller.rate) if spec.scene is not None else []


def lower(spec: Spec, robot: Robot, kinematics: SymbolicKinematics) -> Hierarchy:
    """Pass 3: tasks bound to the robot and stacked into priority levels."""
    return lower_hierarchy(spec, robot, kinematics)


def emit_and_build(
    hierarchy: Hierarchy, out_dir: Path, digest: str, solver: str, progress: Progress, initial=None
) -> Controller:
    """Passes 4-5: C sources rendered into a scratch folder, built, loaded, then swapped into place.

    ``initial``: the joint positions the generated example starts from (the spec's
    ``scene.initial``), or None for the middle of each joint's range.

    ``out_dir`` keeps its old content until the new build is complete, and is replaced only
    if it is new, empty or a previous taskdsl controller (:mod:`taskdsl.outdir`). The
    library's name carries the digest, so a process that loaded an earlier build of the
    same spec name loads this one as itself (ctypes never unloads a library). It is loaded
    from the scratch folder, before the swap: a concurrent compile into the same folder may
    replace it right after, and this call still returns its own build.
    """
    prefix = c_prefix(hierarchy.name)
    library = f"lib{prefix}-{digest[:16]}.so"
    built: list[Controller] = []

    def fill(scratch: Path) -> None:
        progress(f"emit C sources ({hierarchy.rows} task rows in {len(hierarchy.levels)} levels)")
        emit_sources(hierarchy, scratch, digest, solver, library, initial)
        progress("build the shared library")
        build_library(scratch, prefix, library)
        seal_manifest(scratch, library)
        built.append(Controller(scratch))

    replace_folder(out_dir, fill, progress)
    built[0].folder = out_dir  # where its files are now
    return built[0]


def _up_to_date(out_dir: Path, digest: str) -> bool:
    """The folder holds this digest's build, its library intact (else it is rebuilt)."""
    manifest = read_manifest(out_dir)
    return manifest is not None and manifest.get("spec_digest") == digest and damaged_library(out_dir, manifest) is None


def _checked_solver(spec: Spec, solver: str | None) -> str:
    solver = solver or spec.controller.solver
    if solver not in SOLVERS:
        raise TaskdslError(f"unknown solver '{solver}'; available: {', '.join(SOLVERS)}")
    return solver


def compile(  # noqa: A001 - the product's verb
    source: str | os.PathLike | Spec,
    out_dir: str | os.PathLike,
    *,
    solver: str | None = None,
    progress: Progress | bool = False,
    force: bool = False,
) -> Controller:
    """Compiles a spec into ``out_dir`` (reusing an unchanged build) and loads it.

    Raises:
        SpecError: a bad spec, or an ``out_dir`` to build in that taskdsl may not replace
            (see :func:`taskdsl.outdir.check_target`); nothing is written then. An
            up-to-date ``out_dir`` is only read (it may be read-only).
    """
    report = _stderr if progress is True else (progress or _quiet)
    out_dir = Path(out_dir)
    report("load and check the spec")
    spec = load(source)
    solver = _checked_solver(spec, solver)
    report("bind to the robot model")
    robot, kinematics = bind(spec)
    digest = spec_digest(spec, robot.digest, solver)
    if not force and _up_to_date(out_dir, digest):
        report(f"up to date: {out_dir}")
        return Controller(out_dir)
    report("lower tasks into QP levels")
    hierarchy = lower(spec, robot, kinematics)  # the spec's errors before the folder's (replace_folder checks it)
    # The example's start: the scene's initial configuration, checked as `taskdsl sim` checks it.
    initial = initial_configuration(spec, robot) if spec.scene is not None and spec.scene.initial is not None else None
    controller = emit_and_build(hierarchy, out_dir, digest, solver, report, initial)
    report(f"done: {out_dir}")
    return controller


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
            f"{len(h.levels)} levels ({h.rows} rows), robot {self.robot.name} ({h.n} joints), strategy "
            f"{h.strategy.name}"
        )

    def describe(self) -> str:
        h = self.hierarchy
        defaults = h.parameters.defaults()
        by_name = {p.name: p for p in h.parameters.parameters}

        def values(name: str) -> str:
            p = by_name[name]
            if p.initial:
                return "initial"
            block = defaults[p.offset : p.offset + p.size]
            return "[" + ", ".join("-inf" if v <= -1e20 else "inf" if v >= 1e20 else f"{v:.4g}" for v in block) + "]"

        lines = [
            self.summary(),
            f"rate {h.rate:g} Hz, joints: {', '.join(h.joint_names)}",
            "level 0 (hard): joint safety bounds on qdot_v (position, velocity, acceleration, torque)",
        ]
        for p in (
            "limits.position_lower",
            "limits.position_upper",
            "limits.velocity",
            "limits.acceleration",
            "limits.torque",
            "controller.stiffness",
            "controller.regularization",
        ):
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
