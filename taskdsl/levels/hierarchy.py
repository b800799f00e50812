"""Stage 4: tasks grouped into priority levels, and the one symbolic function that feeds them.

The cascade of Lutscher & Cheng (Sec. III-C) solves, for each level i = 1..L in turn,

    min  1/2 rho |qdot_v|^2 + 1/2 sum_r w_r s_r^2
    s.t. sigma_dot_m,i <= A_i qdot_v - s <= sigma_dot_M,i            (this level, relaxed)
         sigma_dot_m,j + s*_j <= A_j qdot_v <= sigma_dot_M,j + s*_j  (levels j < i, hard)
         qdot_m <= qdot_v <= qdot_M                                   (joint safety, hard)

Everything numeric in these QPs comes from one function of (q, q_v, qdot_prev, p), built
here once so the kinematics are evaluated once per step for all levels:
``problem(q, q_v, qdot_prev, p) -> (A, vel_lower, vel_upper, qdot_lower, qdot_upper, sigma,
sigma_lower, sigma_upper, rho)`` with the rows of all levels stacked in priority order.
Its outputs are addressed by name, never by position: :class:`ProblemData` is the one list
(``PROBLEM_OUTPUTS`` and ``PROBLEM_OUTPUT_INDEX`` are derived from it), :func:`evaluate_problem`
evaluates it into named arrays.

The generated C evaluates ``kernel``, the same function with the joint angles (``KERNEL_OUTPUTS``,
the generated C's ``PROBLEM_OUT_<NAME>``) in place of the joint safety bounds: it computes
those from the angles itself, joint by joint, skipping the braking term of a joint far from
its limits (:mod:`taskdsl.levels.bounds`), which straight-line code cannot skip; and it takes
the sin and cos of q and q_v as inputs (``KERNEL_INPUTS``), which the C computes beforehand in
a loop that vectorizes (:func:`trig_as_inputs`).

q and q_v are configurations (nq each): a continuous joint is (cos, sin) of its angle, as in
Pinocchio (JointModelRUB*). Everything else lives in the tangent space (nv = joints): qdot_v,
the bounds, the Jacobians A = d sigma / d v (v the tangent: q_v (+) v). The tasks and bounds
are built in joint angles (:attr:`Robot.model`'s chart, where d/d angle is d/d v exactly);
the problem function then reads the angles off the configurations: q_v's angle within half
a turn of the joint's position range's centre (0 without a limit), q's as q_v's plus the
manifold difference q (-) q_v (atan2 of the two unit vectors), so K (q_v - q) and the
torque window are the short way round. Without continuous joints nothing is substituted.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import casadi as ca
import numpy as np

from taskdsl.errors import SpecError
from taskdsl.levels.bounds import joint_velocity_bounds
from taskdsl.levels.strategy import STRATEGIES, Strategy
from taskdsl.model import Robot, SymbolicKinematics
from taskdsl.model.robot import configuration_of, joint_limits
from taskdsl.spec.types import Spec
from taskdsl.tasks import ParameterTable, TaskRows, bind_tasks, make_context

# The QP needs a strictly convex cost; rho = 0 (the paper's Fig. 5) runs as this value.
RHO_MIN = 1e-6
# Hard rows of solved levels are widened by this (relative) amount against round-off; the C
# templates are rendered with it and the Python references use it, so both agree.
SHIFT_TOL = 2e-9
# Default acceleration limit when neither the spec nor the model gives one (rad/s^2).
DEFAULT_ACCELERATION = 100.0

PROBLEM_INPUTS = ("q", "q_v", "qdot_prev", "p")
#: The ``initial`` function: (q0, p) -> p with the ``target: initial`` entries filled in.
INITIAL_INPUTS = ("q0", "p")
INITIAL_OUTPUTS = ("p_initial",)


class ProblemData(NamedTuple):
    """The outputs of the ``problem`` function, in its output order (the one list of them).

    Shapes use n (joints) and rows (task rows of all levels, stacked in priority order).
    """

    A: np.ndarray
    """(rows, n): the task Jacobians d sigma / d q_v, stacked."""
    vel_lower: np.ndarray
    """(rows,): sigma_dot_m, the lower velocity bound of each row (task units / s)."""
    vel_upper: np.ndarray
    """(rows,): sigma_dot_M, the upper velocity bound of each row (task units / s)."""
    qdot_lower: np.ndarray
    """(n,): the joint safety bounds' lower side on qdot_v (rad/s)."""
    qdot_upper: np.ndarray
    """(n,): the joint safety bounds' upper side on qdot_v (rad/s)."""
    sigma: np.ndarray
    """(rows,): the task values (in their subspaces, task units)."""
    sigma_lower: np.ndarray
    """(rows,): sigma_min (task units; <= -1e20: no lower side)."""
    sigma_upper: np.ndarray
    """(rows,): sigma_max (task units; >= 1e20: no upper side)."""
    rho: float
    """The regularization rho, at least :data:`RHO_MIN`."""


PROBLEM_OUTPUTS: tuple[str, ...] = ProblemData._fields
#: name -> index of the output of the ``problem`` function (and of ``res[]`` in the C).
PROBLEM_OUTPUT_INDEX: dict[str, int] = {name: i for i, name in enumerate(PROBLEM_OUTPUTS)}
#: Shape of each output in the symbols "rows" and "n" (() for a scalar), for the C's arrays.
PROBLEM_OUTPUT_SHAPES: dict[str, tuple[str, ...]] = {
    "A": ("rows", "n"),
    "vel_lower": ("rows",),
    "vel_upper": ("rows",),
    "qdot_lower": ("n",),
    "qdot_upper": ("n",),
    "sigma": ("rows",),
    "sigma_lower": ("rows",),
    "sigma_upper": ("rows",),
    "rho": (),
}


#: The outputs of the ``kernel`` function, the one the generated C evaluates: the problem's, with
#: the joints' angles (n each: q's and q_v's, read off the configurations) in place of
#: qdot_lower and qdot_upper, which the C computes from them (codegen/templates/_core.c.j2).
KERNEL_OUTPUTS: tuple[str, ...] = tuple(
    name for name in PROBLEM_OUTPUTS if name not in ("qdot_lower", "qdot_upper")
) + ("q_angle", "q_v_angle")
KERNEL_OUTPUT_SHAPES: dict[str, tuple[str, ...]] = {
    **{name: PROBLEM_OUTPUT_SHAPES[name] for name in KERNEL_OUTPUTS if name in PROBLEM_OUTPUT_SHAPES},
    "q_angle": ("n",),
    "q_v_angle": ("n",),
}
#: The ``kernel`` function's inputs: the problem's, then sin and cos of [q; q_v] entrywise (2 nq
#: each), which the generated C computes with a vectorized loop beforehand; the kernel reads its
#: sin and cos of configuration entries there (:func:`trig_as_inputs`).
KERNEL_INPUTS: tuple[str, ...] = (*PROBLEM_INPUTS, "sin_q_q_v", "cos_q_q_v")


@dataclass(frozen=True)
class TaskLayout:
    name: str
    type: str
    priority: int
    level: int  # 0-based level index
    offset: int  # first row in the stacked rows
    row_names: tuple[str, ...]
    weight: float

    @property
    def dim(self) -> int:
        return len(self.row_names)


@dataclass(frozen=True)
class LevelLayout:
    index: int
    priority: int
    tasks: tuple[str, ...]
    offset: int
    dim: int
    weights: tuple[float, ...]  # slack weight of each row


@dataclass
class Hierarchy:
    """The lowered problem: layout of levels and rows, parameters, symbolic functions."""

    name: str
    joint_names: tuple[str, ...]
    rate: float
    strategy: Strategy
    levels: tuple[LevelLayout, ...]
    tasks: tuple[TaskLayout, ...]
    parameters: ParameterTable
    problem: ca.Function
    initial: ca.Function  # (q0, p) -> p with the `target: initial` entries filled in
    kernel: ca.Function  # the problem as the generated C evaluates it (KERNEL_OUTPUTS)
    #: Per joint: continuous (its q and q_v are (cos, sin)); empty: none is.
    continuous: tuple[bool, ...] = ()

    @property
    def n(self) -> int:
        """Joints: the tangent size nv (qdot_v, the bounds, A's columns)."""
        return len(self.joint_names)

    @property
    def nq(self) -> int:
        """Length of q and q_v: n plus one per continuous joint."""
        return self.n + sum(self.continuous)

    @property
    def rows(self) -> int:
        return sum(level.dim for level in self.levels)

    @property
    def period(self) -> float:
        return 1.0 / self.rate


def _per_joint(values, n: int, what: str, loc) -> np.ndarray:
    array = np.asarray(values, dtype=float).reshape(-1)
    if array.size == 1:
        return np.full(n, array[0])
    if array.size != n:
        raise SpecError(f"{what} has {array.size} values; expected 1 or {n} (one per joint)", loc)
    return array


def strategy_of(spec: Spec) -> Strategy:
    name = spec.controller.strategy
    if name not in STRATEGIES:
        raise SpecError(
            f"strategy '{name}' is not available; available: {', '.join(STRATEGIES)}", spec.controller.where("strategy")
        )
    return STRATEGIES[name]


def lower_hierarchy(spec: Spec, robot: Robot, kinematics: SymbolicKinematics) -> Hierarchy:
    """Binds the tasks and stacks them into priority levels with joint safety bounds."""
    n = robot.nv
    controller, limits = spec.controller, spec.limits
    strategy = strategy_of(spec)
    strategy.check(spec)
    parameters = ParameterTable()
    rho = parameters.add("controller.regularization", controller.regularization)
    stiffness = parameters.add(
        "controller.stiffness", _per_joint(controller.stiffness, n, "controller.stiffness", controller.loc)
    )
    if limits.position is not None:
        lower_default = _per_joint(limits.position[0], n, "limits.position (lower)", limits.loc)
        upper_default = _per_joint(limits.position[1], n, "limits.position (upper)", limits.loc)
    else:
        lower_default, upper_default = robot.position_lower, robot.position_upper
    q_lower = parameters.add("limits.position_lower", lower_default)
    q_upper = parameters.add("limits.position_upper", upper_default)

    # Each with the spec's limits by joint name over it (taskdsl.model.joint_limits).
    def joint_limit(kind: str, given: object, default: np.ndarray) -> ca.SX:
        values = _per_joint(given, n, f"limits.{kind}", limits.loc) if given is not None else default
        return parameters.add(f"limits.{kind}", joint_limits(robot, limits, kind, values))

    velocity = joint_limit("velocity", limits.velocity, robot.velocity_limit)
    acceleration = joint_limit("acceleration", limits.acceleration, np.full(n, DEFAULT_ACCELERATION))
    torque = joint_limit("torque", limits.torque, robot.torque_limit)

    context = make_context(robot, kinematics, parameters, stiffness, spec.source or "<spec>")
    bound = bind_tasks(spec, robot, kinematics, context)
    strategy.add_parameters(spec, parameters)

    by_priority: dict[int, list[TaskRows]] = {}
    for row in bound:
        by_priority.setdefault(row.priority, []).append(row)
    task_types = {task.name: task.type for task in spec.tasks}
    ordered: list[TaskRows] = []
    tasks: list[TaskLayout] = []
    levels: list[LevelLayout] = []
    offset = 0
    for index, priority in enumerate(sorted(by_priority)):
        members = by_priority[priority]
        start = offset
        weights: list[float] = []
        for row in members:
            tasks.append(TaskLayout(row.name, task_types[row.name], priority, index, offset, row.row_names, row.weight))
            weights += [row.weight] * row.dim
            offset += row.dim
            ordered.append(row)
        levels.append(
            LevelLayout(index, priority, tuple(r.name for r in members), start, offset - start, tuple(weights))
        )

    q, q_v = context.q, context.q_v
    qdot_prev = ca.SX.sym("qdot_prev", n)
    p = parameters.vector()
    qdot_lower, qdot_upper = joint_velocity_bounds(
        q, q_v, qdot_prev, 1.0 / controller.rate, stiffness, q_lower, q_upper, velocity, acceleration, torque
    )

    def stack(attribute: str) -> ca.SX:
        return ca.vertcat(*[getattr(row, attribute) for row in ordered]) if ordered else ca.SX(0, 1)

    jacobian = ca.vertcat(*[row.jacobian for row in ordered]) if ordered else ca.SX(0, n)
    symbolic: dict[str, ca.SX] = {
        "A": ca.densify(jacobian),
        "vel_lower": ca.densify(stack("velocity_lower")),
        "vel_upper": ca.densify(stack("velocity_upper")),
        "qdot_lower": ca.densify(qdot_lower),
        "qdot_upper": ca.densify(qdot_upper),
        "sigma": ca.densify(stack("value")),
        "sigma_lower": ca.densify(stack("lower")),
        "sigma_upper": ca.densify(stack("upper")),
        "rho": ca.fmax(rho, RHO_MIN),
    }
    symbolic["q_angle"], symbolic["q_v_angle"] = q, q_v
    continuous = robot.continuous if any(robot.continuous) else ()
    q0 = ca.SX.sym("q0", n)
    q0_angles = q0
    inputs = [q, q_v]
    if continuous:
        # The angles the tasks are written in, read off the configurations (module docstring).
        centre = 0.5 * (q_lower + q_upper)
        q_cfg, q_v_cfg = ca.SX.sym("q", robot.nq), ca.SX.sym("q_v", robot.nq)
        angle_v = configuration_angles(q_v_cfg, continuous, centre)
        angle = configuration_angles(q_cfg, continuous, angle_v, reference=q_v_cfg)
        symbolic = dict(zip(symbolic, ca.substitute(list(symbolic.values()), [q, q_v], [angle, angle_v]), strict=True))
        inputs = [q_cfg, q_v_cfg]
        q0 = ca.SX.sym("q0", robot.nq)
        q0_angles = configuration_angles(q0, continuous, centre)

    # cse: frames used by several tasks are inlined once per use; merge the common parts.
    def function(name: str, outputs: tuple[str, ...]) -> ca.Function:
        return ca.Function(
            name,
            [*inputs, qdot_prev, p],
            [symbolic[o] for o in outputs],
            list(PROBLEM_INPUTS),
            list(outputs),
            {"cse": True},
        )

    problem = function("problem", PROBLEM_OUTPUTS)
    kernel = trig_as_inputs(function("kernel", KERNEL_OUTPUTS))

    # p_out = p with the `initial` blocks replaced by their value at q = q_v = q0.
    replacements = {name: value for row in ordered for name, value in row.initial}
    blocks = []
    for parameter in parameters.parameters:
        symbol = ca.vec(parameters.symbol(parameter.name))
        blocks.append(ca.vec(replacements[parameter.name]) if parameter.name in replacements else symbol)
    filled = ca.substitute(ca.vertcat(*blocks), ca.vertcat(q, q_v), ca.vertcat(q0_angles, q0_angles)) if blocks else p
    initial = ca.Function("initial", [q0, p], [ca.densify(filled)], list(INITIAL_INPUTS), list(INITIAL_OUTPUTS))

    return Hierarchy(
        spec.name,
        robot.joint_names,
        controller.rate,
        strategy,
        tuple(levels),
        tuple(tasks),
        parameters,
        problem,
        initial,
        kernel,
        continuous,
    )


def trig_as_inputs(function: ca.Function) -> ca.Function:
    """``function`` of (q, q_v, ...) with each sin and cos of an entry of q or q_v read from two
    more inputs (``KERNEL_INPUTS``: sin and cos of [q; q_v]) instead of computed in its body.

    Pinocchio's chain takes sin and cos of every revolute joint's angle deep inside straight-line
    code, one scalar call at a time; the C computes them in a loop that vectorizes. The
    function's instructions are replayed in order, the rest unchanged.
    """
    inputs = function.sx_in()
    nq = inputs[0].numel()
    sin_q_q_v, cos_q_q_v = (ca.SX.sym(name, 2 * nq) for name in KERNEL_INPUTS[len(PROBLEM_INPUTS) :])
    read_off = {ca.OP_SIN: sin_q_q_v, ca.OP_COS: cos_q_q_v}
    configurations = (PROBLEM_INPUTS.index("q"), PROBLEM_INPUTS.index("q_v"))  # [q; q_v], in that order
    work: dict[int, ca.SX] = {}
    entry_of: dict[int, int] = {}  # work slot -> the entry of [q; q_v] it holds
    outputs: list[dict[int, ca.SX]] = [{} for _ in range(function.n_out())]  # nonzero -> expression
    for k in range(function.n_instructions()):
        op, arg, res = function.instruction_id(k), function.instruction_input(k), function.instruction_output(k)
        if op == ca.OP_OUTPUT:
            outputs[res[0]][res[1]] = work[arg[0]]
            continue
        entry_of.pop(res[0], None)
        if op == ca.OP_INPUT:
            work[res[0]] = inputs[arg[0]].nz[arg[1]]
            if arg[0] in configurations:
                entry_of[res[0]] = configurations.index(arg[0]) * nq + arg[1]
        elif op == ca.OP_CONST:
            work[res[0]] = ca.SX(function.instruction_constant(k))
        elif op in read_off and arg[0] in entry_of:
            work[res[0]] = read_off[op][entry_of[arg[0]]]
        elif len(arg) == 1:
            work[res[0]] = ca.SX.unary(op, work[arg[0]])
        else:
            work[res[0]] = ca.SX.binary(op, work[arg[0]], work[arg[1]])
    results = [
        ca.SX(function.sparsity_out(i), ca.vertcat(*(nonzeros[k] for k in range(function.nnz_out(i)))))
        for i, nonzeros in enumerate(outputs)
    ]
    return ca.Function(
        function.name(),
        [*inputs, sin_q_q_v, cos_q_q_v],
        results,
        list(KERNEL_INPUTS),
        function.name_out(),
        {"cse": True},
    )


def configuration_angles(
    q: ca.SX, continuous: tuple[bool, ...], centre: ca.SX, reference: ca.SX | None = None
) -> ca.SX:
    """Joint angles (nv) of a configuration q (nq).

    A joint with one coordinate: that coordinate. A continuous joint's (cos, sin): ``centre[j]`` plus the
    angle from the direction ``centre[j]`` to q (within half a turn of it), or, with ``reference`` (a
    configuration too), ``centre[j]`` plus the manifold difference q (-) reference (atan2 of the rotation
    between the two: exact on the circle, blind to the vectors' norms).
    """
    rows, i = [], 0
    for j, wraps in enumerate(continuous):
        if not wraps:
            rows.append(q[i])
            i += 1
            continue
        cos, sin = q[i], q[i + 1]
        if reference is None:
            ref_cos, ref_sin = ca.cos(centre[j]), ca.sin(centre[j])
        else:
            ref_cos, ref_sin = reference[i], reference[i + 1]
        rows.append(centre[j] + ca.atan2(sin * ref_cos - cos * ref_sin, cos * ref_cos + sin * ref_sin))
        i += 2
    return ca.vertcat(*rows)


def evaluate_problem(hierarchy: Hierarchy, q, q_v, qdot_prev, p) -> ProblemData:
    """The ``problem`` function at one state, as named float arrays (A as (rows, n)).

    q and q_v: configurations (nq each), or, with continuous joints, joint angles (n each).
    """
    if hierarchy.continuous:
        q, q_v = (
            configuration_of(np.asarray(x, dtype=float).reshape(-1), hierarchy.continuous)
            if np.size(x) == hierarchy.n
            else x
            for x in (q, q_v)
        )
    out = hierarchy.problem(q, q_v, qdot_prev, p)
    values = {name: np.array(out[PROBLEM_OUTPUT_INDEX[name]], dtype=float) for name in PROBLEM_OUTPUTS}
    arrays = {name: value.ravel() for name, value in values.items() if name not in ("A", "rho")}
    return ProblemData(
        A=values["A"].reshape(hierarchy.rows, hierarchy.n), rho=float(values["rho"].reshape(-1)[0]), **arrays
    )
