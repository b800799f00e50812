"""``strategy: reverse_priority``: the Reverse Priority recursion with unilateral constraints.

Flacco & De Luca, "Unilateral constraints in the Reverse Priority redundancy resolution
method" (IROS 2015). No QP: the solution is built from the lowest priority upward,

    qdot^{l+1} = lambda qdot_{k-1}                                           (15)
    qdot^{p}   = qdot^{p+1} + T^p (J^p T^p)^# (xdot^p - J^p qdot^{p+1})      (12)

where T^p holds the first m_p columns of the (damped) pseudo-inverse of the reverse
augmented Jacobian J_RA^p = [J^p; J^{p+1}; ...; J^l] (13-14). This module decides how the
rows of a spec map to RP *stages* (the items of that recursion) and adds the strategy's
runtime parameters; the arithmetic lives in ``codegen/templates/reverse_priority.c.j2`` and,
for checking it, in :mod:`taskdsl.runtime.reference_rp`.

Mapping of a spec, highest priority first:

* joint safety: one stage per joint j, a unilateral constraint on qdot_j with both sides
  qdot_lower_j <= qdot_j <= qdot_upper_j from :func:`taskdsl.levels.joint_velocity_bounds`
  (position, velocity, acceleration and torque limits), above every task;
* each priority level, in order: first one stage per row of its *range* tasks (tasks with
  ``min``/``max``), a unilateral constraint with a lower and an upper side (16-20); then one
  stage for all rows of its *equality* tasks (``target``), an ordinary RP task whose desired
  velocity is sigma_dot = Lambda (target - sigma).

A range row is soft for every stage above it and hard for every stage below it: "hard or
soft by its place in the stack". Within one priority level the constraints are placed above
the level's equality rows (the paper puts unilateral constraints high in the stack).
An active constraint row enters J_RA of the stages above it; a partly active one is blended
in proportion to its activation h (``blend: true``) or enters fully once h > 0 (the paper).
See docs/reverse_priority.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from taskdsl.errors import SpecError
from taskdsl.levels.strategy import Strategy
from taskdsl.spec.types import ReversePrioritySpec, Spec
from taskdsl.tasks import ParameterTable

JOINT, RANGE, EQUALITY = "joint", "range", "equality"

# Names of the runtime parameters (see add_parameters).
LAMBDA = "reverse_priority.lambda"
DAMPING = "reverse_priority.damping"
THRESHOLD = "reverse_priority.threshold"
BLEND = "reverse_priority.blend"
JOINT_BUFFER = "reverse_priority.joint_buffer"
ACTIVATION_SUFFIX = ".activation_buffer"
DEACTIVATION_SUFFIX = ".deactivation_buffer"


@dataclass(frozen=True)
class Stage:
    """One item of the RP recursion.

    Attributes:
        kind: ``"joint"`` (a joint safety constraint), ``"range"`` (one row of a range task,
            both sides) or ``"equality"`` (all equality rows of a level).
        level: 0 for the joint safety constraints, else the 1-based spec level.
        rows: the stacked task rows of the stage (for ``"joint"``: the joint index).
        task: the range task a ``"range"`` stage belongs to (its buffers), else ``None``.
    """

    kind: str
    level: int
    rows: tuple[int, ...]
    task: str | None = None


def settings_of(spec: Spec) -> ReversePrioritySpec:
    """The spec's ``controller.reverse_priority`` settings, or the defaults."""
    return spec.controller.reverse_priority or ReversePrioritySpec()


def is_range_task(task) -> bool:
    """A task with bounds (min/max) rather than a target: its rows become unilateral constraints."""
    return task.target is None


def stages(hierarchy) -> tuple[Stage, ...]:
    """The RP stages of a lowered hierarchy, highest priority first.

    A task is a range task when :func:`add_parameters` gave it buffer parameters, so the
    layout is read from the hierarchy alone (the emitter and the reference both call this).
    """
    names = {p.name for p in hierarchy.parameters.parameters}
    out = [Stage(JOINT, 0, (j,)) for j in range(hierarchy.n)]
    for level in hierarchy.levels:
        equality: list[int] = []
        for task in (t for t in hierarchy.tasks if t.level == level.index):
            rows = range(task.offset, task.offset + task.dim)
            if task.name + ACTIVATION_SUFFIX in names:
                out += [Stage(RANGE, level.index + 1, (r,), task.name) for r in rows]
            else:
                equality += rows
        if equality:
            out.append(Stage(EQUALITY, level.index + 1, tuple(equality)))
    return tuple(out)


def check(spec: Spec) -> None:
    """Settings valid for specs built in Python (the loader checks YAML specs already)."""
    from taskdsl.spec.check import reverse_priority_diagnostics

    settings = spec.controller.reverse_priority
    if settings is not None:
        diagnostics = reverse_priority_diagnostics(settings)
        if diagnostics:
            raise SpecError(diagnostics)


#: Default joint buffer: this fraction of the acceleration step a_max T, at most DEFAULT_JOINT_BUFFER.
JOINT_BUFFER_FRACTION = 0.5
DEFAULT_JOINT_BUFFER = 0.1  # rad/s, the paper's beta_V where the acceleration limit is loose


def joint_buffers(settings: ReversePrioritySpec, acceleration: np.ndarray, period: float) -> np.ndarray:
    """beta_V of each joint's safety constraint (rad/s).

    While the acceleration limit shapes the joint bounds, they are the window
    [qdot_prev - a T, qdot_prev + a T] around the previous command, and a smooth command sits
    in its middle, a T from either side. A buffer of a T or more activates both sides of
    every joint on every step: the joint stages then pull the command towards the window's
    edges and redistribute it over the other joints, the final clip undoes part of it, and
    the loop can diverge (measured: the LWR at 600 deg/s^2 and 500 Hz with 0.1 rad/s). The
    default is therefore half the acceleration step, capped at the paper's 0.1 rad/s; an
    explicit buffer wider than a T is refused (:func:`check_joint_buffer`).
    """
    step = np.asarray(acceleration, dtype=float).reshape(-1) * period
    if settings.joint_buffer is None:
        return np.minimum(DEFAULT_JOINT_BUFFER, JOINT_BUFFER_FRACTION * step)
    return np.full(step.shape, float(settings.joint_buffer))


def check_joint_buffer(
    settings: ReversePrioritySpec, acceleration: np.ndarray, period: float, joint_names: tuple[str, ...] | None = None
) -> None:
    """Refuses an explicit ``joint_buffer`` that is not below a_max T for every joint (see :func:`joint_buffers`)."""
    if settings.joint_buffer is None:
        return
    step = np.asarray(acceleration, dtype=float).reshape(-1) * period
    too_wide = np.flatnonzero(settings.joint_buffer >= step)
    if too_wide.size:
        j = int(too_wide[np.argmin(step[too_wide])])
        name = joint_names[j] if joint_names is not None else f"joint {j}"
        window = f"{step[j]:.4g}"
        raise SpecError(
            f"reverse_priority joint_buffer {settings.joint_buffer:g} rad/s is not below the acceleration step "
            f"a_max T = {window} rad/s of {name} (limits.acceleration {step[j] / period:.4g} rad/s^2 at "
            f"{1.0 / period:g} Hz): the joint constraints would act on every smooth command and the loop can "
            f"diverge; use less than {window} rad/s (e.g. {JOINT_BUFFER_FRACTION * step[j]:.4g}), or leave it out "
            f"for the default min({DEFAULT_JOINT_BUFFER:g}, a_max T / 2)",
            settings.where("joint_buffer"),
        )


def add_parameters(spec: Spec, parameters: ParameterTable) -> None:
    """Runtime parameters: lambda (15), mu_max and epsilon (7), blend (0/1), the buffers of (21-22).

    ``<task>.activation_buffer`` (beta_P) and ``<task>.deactivation_buffer`` (beta_V) are
    added per row of every range task, so that each task can be tuned in its own units;
    ``reverse_priority.joint_buffer`` per joint, from the acceleration limit
    (:func:`joint_buffers`).
    """
    settings = settings_of(spec)
    parameters.add(LAMBDA, settings.lambda_)
    parameters.add(DAMPING, settings.damping)
    parameters.add(THRESHOLD, settings.threshold)
    parameters.add(BLEND, 1.0 if settings.blend else 0.0)
    acceleration = next(p.default for p in parameters.parameters if p.name == "limits.acceleration")
    period = 1.0 / spec.controller.rate
    check_joint_buffer(settings, acceleration, period)
    parameters.add(JOINT_BUFFER, joint_buffers(settings, acceleration, period))
    for task in spec.tasks:
        if is_range_task(task):
            k = parameters.symbol(f"{task.name}.min").shape[0]
            parameters.add(task.name + ACTIVATION_SUFFIX, np.full(k, settings.activation_buffer))
            parameters.add(task.name + DEACTIVATION_SUFFIX, np.full(k, settings.deactivation_buffer))


#: Stage kinds as the template's ``STAGE_*`` codes.
STAGE_CODES = {JOINT: 0, RANGE: 1, EQUALITY: 2}


def context(hierarchy) -> dict[str, Any]:
    """The template's stage table (from :func:`stages`), its row list and parameter offsets.

    ``rp_stages``: per stage (highest priority first, the fields of the C ``stage_t``) its
    ``kind`` code, ``level``, ``first`` entry in ``rp_stage_rows``, row ``count``, the offsets
    in p of its activation (``beta_p``) and deactivation (``beta_v``) buffer (-1: none), and a
    ``comment`` naming it by indices (names reach C only as strings).
    """
    offsets = {p.name: p.offset for p in hierarchy.parameters.parameters}
    task_index = {task.name: i for i, task in enumerate(hierarchy.tasks)}
    rows: list[int] = []
    table: list[dict[str, Any]] = []
    for stage in stages(hierarchy):
        if stage.kind == JOINT:
            j = stage.rows[0]
            beta_p, beta_v, comment = -1, offsets[JOINT_BUFFER] + j, f"joint {j}"
        elif stage.kind == RANGE:
            name = str(stage.task)  # a range stage names its task
            i = stage.rows[0] - hierarchy.tasks[task_index[name]].offset
            beta_p = offsets[name + ACTIVATION_SUFFIX] + i
            beta_v = offsets[name + DEACTIVATION_SUFFIX] + i
            comment = f"task {task_index[name]} row {i} (range)"
        else:
            members = sorted(
                {task_index[t.name] for t in hierarchy.tasks for r in stage.rows if t.offset <= r < t.offset + t.dim}
            )
            beta_p, beta_v, comment = -1, -1, f"tasks {', '.join(map(str, members))} (equality)"
        table.append(
            {
                "kind": STAGE_CODES[stage.kind],
                "level": stage.level,
                "first": len(rows),
                "count": len(stage.rows),
                "beta_p": beta_p,
                "beta_v": beta_v,
                "comment": comment,
            }
        )
        rows += stage.rows
    equality_sizes = [len(stage.rows) for stage in stages(hierarchy) if stage.kind == EQUALITY]
    return {
        "rp_stages": table,
        "rp_stage_rows": rows,
        "rp_mmax": max([1, *equality_sizes]),
        "rp_offsets": {
            name.removeprefix("reverse_priority."): offsets[name] for name in (LAMBDA, DAMPING, THRESHOLD, BLEND)
        },
    }


REVERSE_PRIORITY = Strategy("reverse_priority", "reverse_priority.c.j2", check, add_parameters, context)
