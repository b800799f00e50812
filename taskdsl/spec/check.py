"""The check pass of the spec layer: consistency of a typed spec, without a robot model.

One pass (:func:`spec_diagnostics`) for every spec, however it was built: the loader only
reads YAML into records (and reports what it cannot read), then ``load_spec`` runs this
pass; a :class:`Spec` built in Python gets the same messages from :func:`check_spec`. The
names that later layers own (robot models, strategies) are checked by
``taskdsl.pipeline.check``, which runs this pass too; frame names and joint counts are
checked when the spec is bound to a robot.
"""

from __future__ import annotations

import difflib
import math
import numbers
import re
from collections.abc import Iterable
from typing import Any

import numpy as np

from taskdsl.errors import Diagnostic, Location, SpecError
from taskdsl.spec.task_types import TASK_TYPES, frame_types
from taskdsl.spec.types import (
    FORMAT_VERSION,
    SOLVERS,
    ControllerSpec,
    DisturbanceSpec,
    GhcSpec,
    LimitsSpec,
    ObstacleSpec,
    ReversePrioritySpec,
    SceneSpec,
    Spec,
    TaskSpec,
    ToolSpec,
)

OBSTACLE_TYPES = ("box", "plane")
TOOL_TYPES = ("sphere", "box", "cylinder")
# Number of `size` values of each tool shape, and what they mean.
TOOL_SIZES = {"sphere": (1, "radius"), "box": (3, "half extents x, y, z"), "cylinder": (2, "radius, half length")}
MAX_TIMESTEP = 0.001  # s; the simulation must step at least as fast as 1 kHz
ORTHONORMAL_TOLERANCE = 1e-9
# The one rule for the names a spec gives (the spec, its tasks, obstacles, ghc relations),
# in the loader and in check_spec alike. \Z, not $: "$" also matches before a final newline.
# Short enough for file names; the C gets them only mapped (codegen.emit.c_prefix makes any
# name a C identifier and CasADi function name) or escaped (codegen.emit.c_string).
IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,63}\Z")
IDENTIFIER_RULE = (
    "an identifier (ASCII letters, digits and _, not a digit first; at most 64)"  # what IDENTIFIER allows, for messages
)


class _Collector:
    """Accumulates diagnostics instead of stopping at the first problem."""

    def __init__(self) -> None:
        self.diagnostics: list[Diagnostic] = []

    def error(self, location: Location | None, message: str) -> None:
        self.diagnostics.append(Diagnostic(location, message))


def did_you_mean(word: str, choices: Iterable[str]) -> str:
    """``"; did you mean 'x'?"`` for the closest choice, or an empty string."""
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f"; did you mean '{close[0]}'?" if close else ""


def one_of(word: str, choices: Iterable[str]) -> str:
    """``"did you mean ...; allowed: a, b, c"`` tail of an unknown-name message."""
    choices = list(choices)
    hint = did_you_mean(word, choices)
    return f"{hint[2:] + ' ' if hint else ''}allowed: {', '.join(choices)}"


def by_position(diagnostics: Iterable[Diagnostic]) -> list[Diagnostic]:
    """Diagnostics in file order (line, column); those without a location last."""

    def order(diagnostic: Diagnostic) -> tuple[int, int, int]:
        loc = diagnostic.location
        return (0, loc.line, loc.col) if loc is not None else (1, 0, 0)

    return sorted(diagnostics, key=order)


def raise_if_any(diagnostics: Iterable[Diagnostic]) -> None:
    """Raise one :class:`SpecError` with the diagnostics in file order, if there are any."""
    ordered = by_position(diagnostics)
    if ordered:
        raise SpecError(ordered)


def check_spec(spec: Spec) -> None:
    """Check a whole spec; raise one :class:`SpecError` listing every problem found.

    Raises:
        SpecError: with one located diagnostic per problem, in file order.
    """
    raise_if_any(spec_diagnostics(spec))


def spec_diagnostics(spec: Spec) -> list[Diagnostic]:
    """Every problem of a spec, as a list (empty when the spec is consistent).

    Nothing is said at ``spec.unloaded``: there the loader could not read the value (it
    said so) and the record holds a default, so a message would be about the default. A
    task whose type did not load is not checked at all (its rows and units are unknown).
    """
    out = _Collector()
    if spec.version != FORMAT_VERSION:
        out.error(spec.loc, f"unsupported format version {spec.version!r}; this taskdsl reads version {FORMAT_VERSION}")
    if not isinstance(spec.name, str) or not IDENTIFIER.match(spec.name):
        out.error(spec.where("name"), f"spec name must be {IDENTIFIER_RULE}, got {spec.name!r}")
    if not spec.tasks:
        out.error(spec.where("tasks"), "a spec needs at least one task under 'tasks'")
    diagnostics = out.diagnostics
    diagnostics += controller_diagnostics(spec.controller)
    diagnostics += limits_diagnostics(spec.limits)
    for task in spec.tasks:
        if not spec.unloaded or task.where("type") not in spec.unloaded:
            diagnostics += task_diagnostics(task)
    diagnostics += duplicate_name_diagnostics(spec.tasks, "task")
    if spec.scene is not None:
        diagnostics += scene_diagnostics(spec.scene)
    if spec.controller.ghc is not None:  # needs the task names
        diagnostics += ghc_task_diagnostics(spec.controller.ghc, spec.tasks)
    diagnostics += gain_rate_diagnostics(spec)  # gains against the rate
    return [d for d in diagnostics if d.location not in spec.unloaded] if spec.unloaded else diagnostics


def gain_rate_diagnostics(spec: Spec) -> list[Diagnostic]:
    """Gains the control rate cannot follow.

    Each step moves a task by T Lambda times its distance to the bounds (T = 1 / rate), so
    the error evolves as (I - T Lambda)^k: it diverges once an eigenvalue mu of Lambda has
    |1 - T mu| > 1, for a scalar gain once gain > 2 rate.
    """
    out = _Collector()
    rate = spec.controller.rate
    if not _is_real(rate) or not math.isfinite(rate) or rate <= 0:
        return out.diagnostics  # reported by controller_diagnostics
    for task in spec.tasks:
        try:
            gain = np.array(task.gain, dtype=float)
        except (TypeError, ValueError):
            continue  # reported by task_diagnostics
        if not np.all(np.isfinite(gain)) or gain.ndim > 2 or (gain.ndim == 2 and gain.shape[0] != gain.shape[1]):
            continue
        eigenvalues = np.linalg.eigvals(gain) if gain.ndim == 2 and gain.size else gain.reshape(-1)
        if np.any(np.real(eigenvalues) < 0):
            continue  # a negative gain: reported by task_diagnostics
        worst = float(np.max(np.abs(1.0 - eigenvalues / rate))) if eigenvalues.size else 0.0
        if worst > 1.0 + 1e-9:
            largest = float(np.max(np.abs(eigenvalues)))
            out.error(
                task.where("gain"),
                f"gain of task '{task.name}' ({largest:g} 1/s) is too high for the control rate {rate:g} Hz: each step "
                f"moves the task gain/rate = {largest / rate:g} of its distance to the bounds, and above 2 it "
                f"diverges; use at most {2 * rate:g} 1/s (a fraction of the rate in practice)",
            )
    return out.diagnostics


def duplicate_name_diagnostics(records: Iterable[Any], what: str) -> list[Diagnostic]:
    """One diagnostic per record whose ``name`` repeats an earlier one."""
    out = _Collector()
    first: dict[str, Any] = {}
    for record in records:
        name = record.name
        if not isinstance(name, str) or not name:
            continue
        if name in first:
            earlier = first[name].where("name")
            where = f" (first defined at line {earlier.line})" if earlier and earlier.line else ""
            out.error(record.where("name"), f"duplicate {what} name '{name}'{where}; {what} names must be unique")
        else:
            first[name] = record
    return out.diagnostics


def controller_diagnostics(controller: ControllerSpec) -> list[Diagnostic]:
    """Rate and stiffness positive, rho >= 0, a strategy name, a known solver.

    Which strategies exist is the levels registry's to say (``taskdsl.pipeline.check``).
    """
    out = _Collector()
    _positive(out, controller, "rate", controller.rate, "controller rate (Hz)")
    _vector_all(out, controller, "stiffness", controller.stiffness, "controller stiffness (Nm/rad)", strict=True)
    _non_negative(out, controller, "regularization", controller.regularization, "controller regularization rho")
    if not isinstance(controller.strategy, str) or not IDENTIFIER.match(controller.strategy):
        out.error(
            controller.where("strategy"),
            f"controller strategy must be a strategy name, {IDENTIFIER_RULE}, got {controller.strategy!r}",
        )
    if controller.solver not in SOLVERS:
        out.error(
            controller.where("solver"),
            f"unknown solver {controller.solver!r}; {one_of(str(controller.solver), SOLVERS)}",
        )
    if controller.reverse_priority is not None:
        out.diagnostics += reverse_priority_diagnostics(controller.reverse_priority)
    if controller.ghc is not None:
        out.diagnostics += ghc_diagnostics(controller.ghc)
    return out.diagnostics


def ghc_diagnostics(settings: GhcSpec) -> list[Diagnostic]:
    """Tolerance > 0, soft alphas in [0, 1], schedule in time order without overlaps."""
    out = _Collector()
    _positive(out, settings, "tolerance", settings.tolerance, "ghc tolerance (epsilon)")
    stages = settings.schedule
    relations = list(settings.priorities) + [r for stage in stages for r in stage.priorities]
    for relation in relations:
        if (
            relation.kind == "soft"
            and _finite(out, relation, "alpha", relation.alpha, "ghc alpha")
            and not 0.0 <= relation.alpha <= 1.0
        ):
            out.error(
                relation.where("alpha"),
                f"ghc alpha of '{relation.tasks[0]} > {relation.tasks[1]}' must be in [0, 1] (1: strictly higher, 0: "
                f"strictly lower), got {relation.alpha:g}",
            )
    end = -math.inf
    for index, stage in enumerate(stages, start=1):
        timed = _finite(out, stage, "at", stage.at, f"ghc schedule entry {index} 'at'")
        timed = _non_negative(out, stage, "duration", stage.duration, f"ghc schedule entry {index} duration") and timed
        if timed and stage.at < end:
            out.error(
                stage.where("at"),
                f"ghc schedule entry {index} starts at {stage.at:g} s, before the previous transition ends ({end:g} "
                "s); transitions must not overlap",
            )
        if timed:
            end = max(end, stage.at + stage.duration)
    return out.diagnostics


def ghc_task_diagnostics(settings: GhcSpec, tasks: Iterable[TaskSpec]) -> list[Diagnostic]:
    """Every name is a task; insertions and removals alternate; no relation names an absent task."""
    out = _Collector()
    names = [task.name for task in tasks]
    present = set(names)

    def known(name: str, where: Location | None) -> bool:
        if name not in names:
            out.error(where, f"ghc: unknown task '{name}'; {one_of(name, names)}")
            return False
        return True

    def relations(items, what: str) -> None:
        for relation in items:
            if len(set(relation.tasks)) != len(relation.tasks):
                out.error(relation.loc, f"{what}: a task cannot be related to itself ({' > '.join(relation.tasks)})")
            for name in relation.tasks:
                if known(name, relation.loc) and name not in present:
                    out.error(
                        relation.loc,
                        f"{what}: task '{name}' is absent or removed at this point; insert it first (or in the same "
                        "schedule entry)",
                    )

    for name in settings.absent:
        if known(name, settings.where("absent")):
            present.discard(name)
    relations(settings.priorities, "ghc priorities")
    for index, stage in enumerate(settings.schedule, start=1):
        what = f"ghc schedule entry {index}"
        for name in stage.remove:
            if known(name, stage.where("remove")):
                if name not in present:
                    out.error(stage.where("remove"), f"{what}: task '{name}' is already removed")
                present.discard(name)
        for name in stage.insert:
            if known(name, stage.where("insert")):
                if name in present and name not in stage.remove:
                    out.error(
                        stage.where("insert"),
                        f"{what}: task '{name}' is present already; only a removed (or absent) task can be inserted",
                    )
                present.add(name)
        relations(stage.priorities, what)
    return out.diagnostics


def reverse_priority_diagnostics(settings: ReversePrioritySpec) -> list[Diagnostic]:
    """lambda in [0, 1], damping >= 0, threshold and buffers > 0."""
    out = _Collector()
    if (
        _finite(out, settings, "lambda", settings.lambda_, "reverse_priority lambda")
        and not 0.0 <= settings.lambda_ <= 1.0
    ):
        out.error(
            settings.where("lambda"),
            "reverse_priority lambda must be in [0, 1] (0: no minimum variation, 0.9 in the paper), got "
            f"{settings.lambda_:g}",
        )
    _non_negative(out, settings, "damping", settings.damping, "reverse_priority damping (mu_max)")
    _positive(out, settings, "threshold", settings.threshold, "reverse_priority threshold (epsilon)")
    for key in ("activation_buffer", "deactivation_buffer", "joint_buffer"):
        if key != "joint_buffer" or settings.joint_buffer is not None:
            _positive(out, settings, key, getattr(settings, key), f"reverse_priority {key}")
    if not isinstance(settings.blend, bool):
        out.error(settings.where("blend"), f"reverse_priority blend must be true or false, got {settings.blend!r}")
    return out.diagnostics


def limits_diagnostics(limits: LimitsSpec) -> list[Diagnostic]:
    """Position bounds as lower <= upper; velocity, acceleration and torque limits positive."""
    out = _Collector()
    if limits.position is not None:
        position = limits.position
        if not (isinstance(position, tuple) and len(position) == 2):
            out.error(limits.where("position"), "limits position must be a pair [lower, upper]")
        else:
            lower, upper = position
            ok = _vector_finite(out, limits, "position", lower, "lower position limit")
            ok = _vector_finite(out, limits, "position", upper, "upper position limit") and ok
            if ok:
                _check_ordered(
                    out, limits.where("position"), lower, upper, "lower position limit", "upper position limit"
                )
    for key in ("velocity", "acceleration", "torque"):
        value = getattr(limits, key)
        if value is not None:
            _vector_all(out, limits, key, value, f"{key} limit", strict=True)
    return out.diagnostics


def unknown_task_type(name: object, label: str) -> str:
    """The message for a ``type:`` that is not in :data:`TASK_TYPES` (loader and check alike)."""
    return f"unknown task type {name!r} in {label}; {one_of(str(name), TASK_TYPES)}"


def task_row_names(task: TaskSpec) -> tuple[str, ...] | None:
    """Names of the task's rows after its subspace, if they can be named without the robot."""
    if task.subspace is None:
        return task.full_rows
    if task.subspace_is_matrix:
        return None
    return tuple(str(name) for name in task.subspace)


def _size_phrase(task: TaskSpec) -> tuple[set[int], str] | None:
    """Allowed lengths of a target/min/max vector and how to say it, or None if unknown."""
    full = task.full_rows
    full_size: int | None = len(full) if full else None
    if task.subspace is not None and task.subspace_is_matrix and task.subspace and isinstance(task.subspace[0], tuple):
        full_size = len(task.subspace[0])
    sub_size = len(task.subspace) if task.subspace is not None else None
    if full_size is None:
        return None
    sizes = {1, full_size} | ({sub_size} if sub_size else set())
    parts = [f"{full_size} values" + (f" ({', '.join(full)})" if full else "")]
    if sub_size is not None and sub_size != full_size:
        names = "" if task.subspace_is_matrix else f" ({', '.join(map(str, task.subspace or ()))})"
        parts.append(f"{sub_size}{names}")
    if 1 not in (full_size, sub_size):
        parts.append("1")
    text = ", ".join(parts[:-1]) + " or " + parts[-1] if len(parts) > 1 else parts[0]
    return sizes, text


def task_diagnostics(task: TaskSpec) -> list[Diagnostic]:
    """Everything that can be checked on one task without the robot model."""
    out = _Collector()
    label = f"task '{task.name}'"
    if not isinstance(task.name, str) or not IDENTIFIER.match(task.name):
        out.error(task.where("name"), f"task name must be {IDENTIFIER_RULE}, got {task.name!r}")
    if task.type not in TASK_TYPES:
        out.error(task.where("type"), unknown_task_type(task.type, label))
        return out.diagnostics
    if isinstance(task.priority, bool) or not isinstance(task.priority, numbers.Integral) or task.priority < 1:
        out.error(
            task.where("priority"),
            f"priority of {label} must be a positive integer, got {task.priority!r}; 1 is the highest",
        )
    _frame_diagnostics(out, task, label)
    subspace_ok = _subspace_diagnostics(out, task, label)
    _bounds_diagnostics(out, task, label, subspace_ok)
    _gain_diagnostics(out, task, label, subspace_ok)
    if not _is_real(task.weight) or not math.isfinite(task.weight) or task.weight <= 0:
        out.error(task.where("weight"), f"weight of {label} must be a positive number, got {task.weight!r}")
    if task.type == "expression":
        if task.expr is None or (isinstance(task.expr, str) and not task.expr.strip()):
            out.error(
                task.where("expr"),
                f"expression {label} needs 'expr', e.g. expr: \"position(tool).z - position(link4).z\"",
            )
        elif not isinstance(task.expr, str) and not callable(task.expr):
            out.error(task.where("expr"), f"'expr' of {label} must be a formula string (or, in Python, a callable)")
    elif task.expr is not None:
        out.error(task.where("expr"), f"'expr' is only used by expression tasks, not by the {task.type} {label}")
    return out.diagnostics


def _frame_diagnostics(out: _Collector, task: TaskSpec, label: str) -> None:
    if task.type in frame_types():
        if task.frame is None:
            out.error(
                task.where("frame"),
                f"{task.type} {label} needs 'frame' (the robot frame it controls, e.g. frame: tool)",
            )
        elif not isinstance(task.frame, str) or not task.frame:
            out.error(task.where("frame"), f"'frame' of {label} must be a frame name")
    elif task.frame is not None:
        out.error(
            task.where("frame"),
            f"'frame' is not used by the {task.type} {label}; only {', '.join(frame_types())} tasks take a frame",
        )


def _subspace_diagnostics(out: _Collector, task: TaskSpec, label: str) -> bool:
    """Check the subspace; True if the later size checks can rely on it."""
    subspace: Any = task.subspace  # checked here: not yet known to be of its declared type
    if subspace is None:
        return True
    where = task.where("subspace")
    if not isinstance(subspace, tuple) or not subspace:
        out.error(where, f"subspace of {label} must be a non-empty list of row names or a matrix")
        return False
    if all(isinstance(row, str) for row in subspace):
        if task.type == "expression":
            out.error(where, f"named subspace rows are not available for expression {label}; use an explicit matrix")
            return False
        allowed = task.full_rows
        ok = True
        for index, name in enumerate(subspace):
            if allowed is not None and name not in allowed:
                item = task.field_locs.get(f"subspace[{index}]", where)
                out.error(item, f"unknown row '{name}' in subspace of {task.type} {label}; {one_of(name, allowed)}")
                ok = False
        repeated = sorted({name for name in subspace if subspace.count(name) > 1})
        if repeated:
            out.error(
                where, f"subspace of {label} names row(s) {', '.join(repeated)} more than once; each row at most once"
            )
            ok = False
        return ok
    if not all(isinstance(row, tuple) and row and all(_is_real(v) for v in row) for row in subspace):
        out.error(where, f"subspace of {label} must be row names or a matrix of numbers (a list of rows), not a mix")
        return False
    widths = {len(row) for row in subspace}
    full = task.full_rows
    if len(widths) != 1:
        out.error(
            where, f"subspace matrix of {label} has rows of different lengths ({', '.join(map(str, sorted(widths)))})"
        )
        return False
    width = widths.pop()
    if full is not None and width != len(full):
        out.error(
            where,
            f"subspace matrix of {task.type} {label}: expected {len(full)} columns ({', '.join(full)}), got {width}",
        )
        return False
    matrix = np.array(subspace, dtype=float)
    if not np.all(np.isfinite(matrix)):
        out.error(where, f"subspace matrix of {label} contains NaN or infinity; only finite numbers are allowed")
        return False
    deviation = float(np.max(np.abs(matrix @ matrix.T - np.eye(len(subspace)))))
    if len(subspace) > width or deviation > ORTHONORMAL_TOLERANCE:
        out.error(
            where,
            f"subspace matrix S of {label} is not orthonormal (max |S S^T - I| = {deviation:.3g}); "
            f"its rows must be orthonormal directions (tolerance {ORTHONORMAL_TOLERANCE:g})",
        )
        return False
    return True


def _bounds_diagnostics(out: _Collector, task: TaskSpec, label: str, subspace_ok: bool) -> None:
    if task.target is not None and (task.min is not None or task.max is not None):
        out.error(
            task.where("target"),
            f"{label} has both 'target' and 'min'/'max'; use 'target' for an equality task or 'min'/'max' for a range",
        )
    if task.target is None and task.min is None and task.max is None:
        # Located at a bounds key given as null (or whose value did not load), else at the task.
        given = [key for key in ("target", "min", "max") if key in task.field_locs]
        where = task.where(given[0]) if given else task.loc
        out.error(where, f"{label} has neither 'target' nor 'min'/'max'; give a target or a range")
    sizes = _size_phrase(task) if subspace_ok else None
    values: dict[str, tuple] = {}
    for key in ("target", "min", "max"):
        value = getattr(task, key)
        if value is None or (key == "target" and value == "initial"):
            continue
        if isinstance(value, str):
            kinds = "'initial' or numbers" if key == "target" else "numbers"
            out.error(task.where(key), f"'{key}' of {label} must be {kinds}, got {value!r}")
            continue
        if not _vector_finite(out, task, key, value, f"'{key}' of {label}"):
            continue
        allowed = sizes
        if key == "target" and TASK_TYPES[task.type].whole_target and task.full_rows:
            # The target is a rotation (and position): only a whole one defines it.
            allowed = ({len(task.full_rows)}, f"{len(task.full_rows)} values ({', '.join(task.full_rows)})")
        if allowed is not None and len(value) not in allowed[0]:
            out.error(task.where(key), f"'{key}' of {task.type} {label}: expected {allowed[1]}, got {len(value)}")
            continue
        values[key] = value
    if "min" in values and "max" in values:
        count = max(len(values["min"]), len(values["max"]))
        names = task.full_rows if task.full_rows and len(task.full_rows) == count else task_row_names(task)
        _check_ordered(out, task.where("min"), values["min"], values["max"], "min", "max", names)


def _gain_diagnostics(out: _Collector, task: TaskSpec, label: str, subspace_ok: bool) -> None:
    gain: Any = task.gain  # checked here: not yet known to be of its declared type
    where = task.where("gain")
    rows = task.dimension if subspace_ok else None
    if task.type == "expression" and task.subspace is None:
        rows = None
    if _is_real(gain):
        if not math.isfinite(gain):
            out.error(where, f"gain of {label} must be finite, got {gain!r}")
        elif gain < 0:
            out.error(where, f"gain of {label} must be >= 0, got {gain:g}; a negative gain drives the task away")
        return
    if not isinstance(gain, tuple) or not gain:
        out.error(where, f"gain of {label} must be a number, a per-row list or a square matrix")
        return
    if all(isinstance(row, tuple) for row in gain):
        if not all(_is_real(v) for row in gain for v in row):
            out.error(where, f"gain matrix of {label} must contain numbers only")
            return
        shape = f"{len(gain)}x{'/'.join(sorted({str(len(row)) for row in gain}))}"
        if any(len(row) != len(gain) for row in gain):
            out.error(where, f"gain matrix of {label} must be square, got {shape}")
            return
        if rows is not None and len(gain) != rows:
            out.error(
                where,
                f"gain matrix of {label} must be square of the task dimension: expected {rows}x{rows}, got {shape}",
            )
            return
        matrix = np.array(gain, dtype=float)
        if not np.all(np.isfinite(matrix)):
            out.error(where, f"gain matrix of {label} contains NaN or infinity; only finite numbers are allowed")
        elif np.min(np.linalg.eigvalsh((matrix + matrix.T) / 2)) < -1e-12:
            out.error(where, f"gain matrix of {label} must be positive semidefinite (no negative gains)")
        return
    if not _vector_finite(out, task, "gain", gain, f"gain of {label}"):
        return
    if rows is not None and len(gain) not in (1, rows):
        out.error(where, f"gain of {task.type} {label}: expected {rows} values (one per row) or 1, got {len(gain)}")
    elif any(v < 0 for v in gain):
        out.error(where, f"gain of {label} must be >= 0 in every row, got {', '.join(f'{v:g}' for v in gain)}")


def scene_diagnostics(scene: SceneSpec) -> list[Diagnostic]:
    """Scene timing, tool shape, obstacles and disturbance windows."""
    out = _Collector()
    if scene.initial is not None:
        _vector_finite(out, scene, "initial", scene.initial, "initial configuration")
    _positive(out, scene, "duration", scene.duration, "scene duration (s)")
    if _positive(out, scene, "timestep", scene.timestep, "scene timestep (s)") and scene.timestep > MAX_TIMESTEP:
        out.error(
            scene.where("timestep"),
            f"scene timestep must be at most {MAX_TIMESTEP * 1000:g} ms, got {scene.timestep * 1000:g} ms",
        )
    if scene.tool is not None:
        _tool(out, scene.tool)
    for obstacle in scene.obstacles:
        _obstacle(out, obstacle)
    out.diagnostics += duplicate_name_diagnostics(scene.obstacles, "obstacle")
    for disturbance in scene.disturbances:
        _disturbance(out, disturbance)
    for key, what in (("armature", "kg m^2"), ("damping", "Nm s/rad"), ("friction", "Nm")):
        if getattr(scene, key) is not None:
            _vector_all(out, scene, key, getattr(scene, key), f"scene {key} ({what})", strict=False)
    return out.diagnostics


def _tool(out: _Collector, tool: ToolSpec) -> None:
    if not isinstance(tool.frame, str) or not tool.frame:
        out.error(tool.where("frame"), "tool 'frame' must be a frame name")
    if tool.type not in TOOL_TYPES:
        out.error(tool.where("type"), f"unknown tool type {tool.type!r}; {one_of(str(tool.type), TOOL_TYPES)}")
    elif _vector_all(out, tool, "size", tool.size, "tool size", strict=True):
        count, meaning = TOOL_SIZES[tool.type]
        if len(tool.size) != count:
            out.error(
                tool.where("size"),
                f"size of a {tool.type} tool: expected {count} value(s) ({meaning}), got {len(tool.size)}",
            )
    _sized(out, tool, "offset", tool.offset, 3, "tool offset (x, y, z)")


def _obstacle(out: _Collector, obstacle: ObstacleSpec) -> None:
    if not isinstance(obstacle.name, str) or not IDENTIFIER.match(obstacle.name):
        out.error(obstacle.where("name"), f"obstacle name must be {IDENTIFIER_RULE}, got {obstacle.name!r}")
    if obstacle.type not in OBSTACLE_TYPES:
        out.error(
            obstacle.where("type"),
            f"unknown obstacle type {obstacle.type!r}; {one_of(str(obstacle.type), OBSTACLE_TYPES)}",
        )
    _sized(out, obstacle, "position", obstacle.position, 3, "obstacle position (x, y, z)")
    if obstacle.type == "box" and _sized(out, obstacle, "size", obstacle.size, 3, "box size (half extents x, y, z)"):
        if any(v <= 0 for v in obstacle.size):
            out.error(
                obstacle.where("size"),
                f"box half extents must be > 0, got {', '.join(f'{v:g}' for v in obstacle.size)}",
            )
    if obstacle.type == "plane" and _sized(out, obstacle, "normal", obstacle.normal, 3, "plane normal (x, y, z)"):
        if math.hypot(*obstacle.normal) < 1e-12:
            out.error(obstacle.where("normal"), "plane normal must not be the zero vector")
    _non_negative(out, obstacle, "friction", obstacle.friction, "obstacle friction")


def _disturbance(out: _Collector, disturbance: DisturbanceSpec) -> None:
    if not isinstance(disturbance.body, str) or not disturbance.body:
        out.error(disturbance.where("body"), "disturbance 'body' must be a robot body name")
    _sized(out, disturbance, "force", disturbance.force, 3, "disturbance force (fx, fy, fz)")
    _sized(out, disturbance, "torque", disturbance.torque, 3, "disturbance torque (tx, ty, tz)")
    start_ok = _non_negative(out, disturbance, "start", disturbance.start, "disturbance start (s)")
    end_ok = _finite(out, disturbance, "end", disturbance.end, "disturbance end (s)")
    if start_ok and end_ok and disturbance.end <= disturbance.start:
        out.error(
            disturbance.where("end"),
            f"disturbance end ({disturbance.end:g} s) must be after its start ({disturbance.start:g} s)",
        )


# -- small value checks ------------------------------------------------------------------


def _is_real(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _finite(out: _Collector, record: Any, key: str, value: Any, what: str) -> bool:
    if not _is_real(value):
        out.error(record.where(key), f"{what} must be a number, got {value!r}")
        return False
    if not math.isfinite(value):
        out.error(record.where(key), f"{what} must be finite, got {value!r}; NaN and infinity are not allowed")
        return False
    return True


def _positive(out: _Collector, record: Any, key: str, value: Any, what: str) -> bool:
    if not _finite(out, record, key, value, what):
        return False
    if value <= 0:
        out.error(record.where(key), f"{what} must be > 0, got {value:g}")
        return False
    return True


def _non_negative(out: _Collector, record: Any, key: str, value: Any, what: str) -> bool:
    if not _finite(out, record, key, value, what):
        return False
    if value < 0:
        out.error(record.where(key), f"{what} must be >= 0, got {value:g}")
        return False
    return True


def _vector_finite(out: _Collector, record: Any, key: str, value: Any, what: str) -> bool:
    if not isinstance(value, tuple) or not value or not all(_is_real(v) for v in value):
        out.error(record.where(key), f"{what} must be a number or a non-empty list of numbers, got {value!r}")
        return False
    if not all(math.isfinite(v) for v in value):
        out.error(record.where(key), f"{what} must be finite; NaN and infinity are not allowed")
        return False
    return True


def _vector_all(out: _Collector, record: Any, key: str, value: Any, what: str, strict: bool) -> bool:
    """A finite vector whose entries are all > 0 (``strict``) or >= 0."""
    if not _vector_finite(out, record, key, value, what):
        return False
    bad = [v for v in value if (v <= 0 if strict else v < 0)]
    if bad:
        out.error(
            record.where(key), f"{what} must be {'>' if strict else '>='} 0, got {', '.join(f'{v:g}' for v in bad)}"
        )
        return False
    return True


def _sized(out: _Collector, record: Any, key: str, value: Any, size: int, what: str) -> bool:
    if not _vector_finite(out, record, key, value, what):
        return False
    if len(value) != size:
        out.error(record.where(key), f"{what}: expected {size} values, got {len(value)}")
        return False
    return True


def _check_ordered(
    out: _Collector,
    where: Location | None,
    lower: tuple,
    upper: tuple,
    lower_name: str,
    upper_name: str,
    row_names: tuple[str, ...] | None = None,
) -> None:
    """Report rows where ``lower > upper`` (vectors of equal length, or one of length 1)."""
    if len(lower) != len(upper) and 1 not in (len(lower), len(upper)):
        out.error(
            where, f"{lower_name} has {len(lower)} values but {upper_name} has {len(upper)}; give both in the same rows"
        )
        return
    count = max(len(lower), len(upper))
    lows = lower * count if len(lower) == 1 else lower
    highs = upper * count if len(upper) == 1 else upper
    for index, (low, high) in enumerate(zip(lows, highs, strict=False)):
        if low > high:
            row = (
                f" in row {row_names[index]}"
                if row_names and len(row_names) == count
                else (f" in row {index + 1}" if count > 1 else "")
            )
            out.error(
                where, f"{lower_name} ({low:g}) > {upper_name} ({high:g}){row}; {lower_name} must be <= {upper_name}"
            )
            return
