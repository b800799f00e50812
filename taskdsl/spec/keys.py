"""The keys of each section of the spec format, in file order, with their documentation.

One table serves the loader (which keys are allowed, which are required), the dumper (the
order keys are written in) and the JSON Schema (the description of every key).
"""

from __future__ import annotations

from taskdsl.spec.task_types import TASK_TYPES, frame_types


def _choices(names: tuple[str, ...] | list[str]) -> str:
    return ", ".join(names[:-1]) + " or " + names[-1] if len(names) > 1 else "".join(names)


# section -> key -> description. Order is the order of keys in dumped files.
KEYS: dict[str, dict[str, str]] = {
    "spec": {
        "taskdsl": "Format version of this file; must be 1.",
        "name": "Name of the spec (an identifier: letters, digits, _); names the generated controller.",
        "robot": (
            "The robot: a name (lwr4, or an arm of an installed description package: `taskdsl robots`), "
            "{urdf: path} or {mjcf: path} with a path relative to this file."
        ),
        "controller": "Controller settings: rate, joint stiffness K, regularization rho, strategy, QP solver.",
        "limits": "Joint safety bounds, above every task; a missing key takes the robot model's value.",
        "tasks": "The task hierarchy: a list of tasks, each with a priority (1 is the highest).",
        "scene": "Simulation scene (read only by `taskdsl sim`): initial configuration, tool, obstacles, disturbances.",
    },
    "robot": {
        "urdf": "Path of a URDF file, relative to the spec file's folder (or absolute).",
        "mjcf": "Path of a MuJoCo MJCF file (a fixed-base arm), relative to the spec file's folder (or absolute).",
        "package_dirs": (
            "Folders searched first for package://NAME/... URIs (a folder holding NAME/, or NAME itself), "
            "relative to the spec file; then ROS_PACKAGE_PATH, AMENT_PREFIX_PATH and installed description packages."
        ),
        "locked_joints": (
            "Joints fixed at a value (angle or length) and removed from the controlled joints, e.g. "
            "{panda_finger_joint1: 0.02 m}."
        ),
    },
    "controller": {
        "rate": "Control rate in Hz (e.g. 500 or '500 Hz'); the control period is T = 1/rate.",
        "stiffness": "Joint impedance stiffness K in Nm/rad: one value for all joints or one per joint.",
        "regularization": "Regularization rho >= 0 of the virtual joint velocities in each QP level.",
        "strategy": (
            "How the hierarchy is solved: the name of a registered strategy "
            "(built in: cascade (Lutscher & Cheng), hqp, reverse_priority or ghc)."
        ),
        "solver": "QP solver of the generated controller: daqp.",
        "reverse_priority": (
            "Settings of strategy reverse_priority: lambda, damping, threshold and the activation buffers."
        ),
        "ghc": (
            "Settings of strategy ghc: the priority matrix (pairwise priorities), its schedule over time, the "
            "Gram-Schmidt tolerance."
        ),
    },
    "ghc": {
        "tolerance": (
            "Gram-Schmidt tolerance epsilon > 0 of the generalized projectors (Liu et al., Algorithm 2): a row whose "
            "remainder is shorter is dependent. Default 1e-6."
        ),
        "priorities": (
            "Pairwise priorities over the tasks' priority numbers: 'a > b > c' (strict, alpha = 1 / 0), "
            "{'a > b': alpha} (soft: alpha_ba = alpha, alpha_ab = 1 - alpha, alpha in [0, 1]) or 'a = b' (weighted, "
            "alpha = 0 both ways)."
        ),
        "absent": "Tasks that start removed (alpha_ii = 1), for the schedule to insert.",
        "schedule": (
            "Priority changes over time, in order: each {at, duration, priorities, insert, remove}, smoothed by eq. "
            "(20)."
        ),
    },
    "ghc_stage": {
        "at": "Start of the transition (a time, e.g. '4 s').",
        "duration": "Length of the transition (a time >= 0; 0 switches at once). Default 1 s.",
        "priorities": (
            "Pairwise priorities that hold after the transition (same forms as controller.ghc.priorities); other "
            "pairs keep their values."
        ),
        "insert": "Tasks inserted by this transition (alpha_ii 1 -> 0).",
        "remove": "Tasks removed by this transition (alpha_ii 0 -> 1; no task stays projected below them).",
    },
    "reverse_priority": {
        "lambda": (
            "Minimum-variation factor in [0, 1] (Flacco & De Luca, eq. 15): the recursion starts from lambda times "
            "the previous command. Default 0.9."
        ),
        "damping": (
            "Damping factor mu_max >= 0 at a singularity (eq. 7); the paper's mu^2 = 0.1 is 0.316. 0 disables "
            "damping. Default 0.05."
        ),
        "threshold": "Singular values below this epsilon > 0 are damped (eq. 7). Default 0.01.",
        "activation_buffer": (
            "Activation buffer beta_P > 0 of the range tasks' bounds (eq. 21), in the units of the task values. "
            "Default 0.1."
        ),
        "deactivation_buffer": (
            "Deactivation buffer beta_V > 0 on the nominal task velocity (eq. 22), in task units per second. Default "
            "0.1."
        ),
        "joint_buffer": (
            "Deactivation buffer beta_V > 0 of the joint safety velocity bounds, an angular velocity (e.g. '5 "
            "deg/s'). Default: per joint min(0.1 rad/s, a_max T / 2) from the acceleration limit and the period; it "
            "must be below a_max T (a wider one acts on every smooth command and can make the loop diverge)."
        ),
        "blend": (
            "true: a partly active constraint enters the stages above it in proportion to its activation h "
            "(continuous command); false: fully once h > 0, as in the paper (only lambda smooths). Default true."
        ),
    },
    "limits": {
        "position": (
            "Joint position bounds [lower, upper] (angles; each a number or a per-joint list), or one number for "
            "+-value."
        ),
        "velocity": "Joint velocity limit (symmetric), angular velocity: one value or one per joint, e.g. '20 deg/s'.",
        "acceleration": "Joint acceleration limit (symmetric), e.g. '1000 deg/s^2': one value or one per joint.",
        "torque": "Joint torque limit (symmetric) in Nm: one value or one per joint.",
    },
    "task": {
        "name": "Unique task name (an identifier: letters, digits, _).",
        "type": f"Task type: {_choices(list(TASK_TYPES))}.",
        "priority": "Priority level, a positive integer; 1 is the highest. Tasks of equal priority share one level.",
        "frame": f"Robot frame of a {_choices(frame_types())} task (e.g. tool).",
        "subspace": (
            "Rows of the task to control: named rows (x y z / rx ry rz / fx fy fz tx ty tz / joint names) "
            "or an explicit matrix S whose rows are orthonormal directions. Default: all rows."
        ),
        "target": "Equality task: the value to reach (sets min = max), or 'initial' for the value at the start.",
        "min": "Lower bound of a range (inequality) task; omit for a one-sided range.",
        "max": "Upper bound of a range (inequality) task; omit for a one-sided range.",
        "gain": "Convergence gain Lambda in 1/s: a scalar, one value per row, or a square matrix (rows x rows).",
        "weight": "Relative weight (> 0) of this task among the tasks that share its priority. Default 1.",
        "expr": "Formula of an expression task over robot quantities, e.g. 'position(tool).z - position(link4).z'.",
    },
    "scene": {
        "initial": "Joint configuration at t = 0 (angles, one per joint; one value for all). Default: zeros.",
        "duration": "Simulated time in s (e.g. '10 s').",
        "timestep": "Physics time step in s, at most 1 ms (e.g. '1 ms').",
        "tool": "Tool geometry fixed to a robot frame: the contact point of force tasks.",
        "obstacles": "Static obstacles: boxes and planes.",
        "disturbances": "External forces and torques applied to robot bodies during time windows.",
        "armature": (
            "Reflected rotor inertia of the simulated joints, kg m^2 (kg for prismatic): one value or one per "
            "joint. Default: the robot's (0.01 for a robot file)."
        ),
        "damping": "Viscous joint damping of the simulation, Nm s/rad (N s/m): one value or one per joint. "
        "Default: the robot file's <dynamics damping>.",
        "friction": "Dry joint friction of the simulation, Nm (N): one value or one per joint. "
        "Default: the robot file's <dynamics friction>.",
    },
    "tool": {
        "frame": "Robot frame the tool is fixed to (e.g. tool).",
        "type": "Tool shape: sphere, box or cylinder.",
        "size": "Sphere: radius; box: half extents x, y, z; cylinder: radius, half length (lengths).",
        "offset": "Position of the tool centre in the frame [x, y, z] (lengths).",
    },
    "obstacle": {
        "name": "Unique obstacle name (an identifier).",
        "type": "Obstacle type: box or plane.",
        "position": "Centre of a box, or a point of a plane, in world coordinates [x, y, z] (lengths).",
        "size": "Half extents of a box [x, y, z] (lengths); ignored for a plane.",
        "normal": "Normal of a plane in world coordinates [x, y, z]; ignored for a box.",
        "friction": "Sliding friction coefficient (>= 0).",
    },
    "disturbance": {
        "body": "Robot body the disturbance acts on (e.g. link7).",
        "force": "Force in world coordinates [fx, fy, fz] (N).",
        "torque": "Torque in world coordinates [tx, ty, tz] (Nm).",
        "start": "Start time in s.",
        "end": "End time in s (after start).",
    },
}

REQUIRED: dict[str, tuple[str, ...]] = {
    "spec": ("taskdsl", "name", "tasks"),
    "robot": (),
    "task": ("name", "type"),
    "obstacle": ("name", "type"),
    "disturbance": ("body",),
    "ghc_stage": ("at",),
}
