"""Run a compiled controller against the MuJoCo arm under joint impedance.

The loop mirrors the paper's setup (Sec. IV-A): a joint impedance controller holds the
physical arm at the virtual set point ``q_v``, and the task controller (the compiled C
code, called through :mod:`taskdsl.runtime`) sets ``qdot_v`` at the control rate:

.. code-block:: text

    every control period T (2 ms at 500 Hz):
        r      = controller.step(q, q_v)              # qdot_v, task values, slacks, ...
        q_v   += T * r.qdot_v
        tau    = K (q_v - q) - D qdot + bias(q, qdot) # D_i = 2 * 0.7 * sqrt(K_i M_ii(q))
        hold tau for T / timestep physics steps (external disturbances via xfrc_applied)

The bias term (gravity, Coriolis) is MuJoCo's ``qfrc_bias``: the impedance then acts as a
pure spring-damper about ``q_v``, as a real LWR's gravity-compensated joint impedance does.

The loop itself runs in C (:mod:`taskdsl.sim.loop`), a chunk of steps per call: Python
only applies disturbances where they start or stop, draws the progress bar and renders
frames between chunks. What can be derived from the logged q afterwards is: the tool's
pose, the world-axes contact wrench (from the raw tool sensor readings) and the
controller's static wrench estimate (Pinocchio).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from taskdsl.errors import SimulationError
from taskdsl.sim import _gl  # noqa: F401  (chooses the GL back end before mujoco loads)
from taskdsl.sim.log import LogBuffer, SimLog
from taskdsl.sim.loop import ImpedanceLoop
from taskdsl.sim.progress import Progress
from taskdsl.sim.scene import Scene, build_scene, initial_configuration, scene_of

import mujoco  # noqa: E402  (after _gl)
import pinocchio as pin  # noqa: E402

#: Damping ratio of the joint impedance (FACTS.md: D_i = 2 * 0.7 * sqrt(K_i M_ii)).
DAMPING_RATIO = 0.7

class ControllerLike(Protocol):
    """What the runner needs of :class:`taskdsl.runtime.Controller`."""

    n: int
    rate: float

    def reset(self, q0: np.ndarray) -> None: ...

    def step(self, q: np.ndarray, q_v: np.ndarray) -> Any: ...


@dataclass(frozen=True)
class SimResult:
    """Outcome of :func:`simulate`.

    Attributes:
        log: the per-step log (also saved in :attr:`out_dir` when one was given).
        scene: the compiled scene the run used.
        wall_time: seconds spent in the simulation loop (without writing files).
        out_dir: folder with ``log.npz``, ``log.csv`` (and ``video.mp4``), or ``None``.
        video_path: the MP4 file if ``video=True``.
    """

    log: SimLog
    scene: Scene
    wall_time: float
    out_dir: Path | None = None
    video_path: Path | None = None

    @property
    def sim_time(self) -> float:
        """Simulated seconds covered by the log."""
        return len(self.log) / float(self.log.meta["rate"])

    @property
    def realtime_factor(self) -> float:
        """Simulated time over wall time (> 1: faster than real time)."""
        return self.sim_time / self.wall_time if self.wall_time > 0 else math.inf

    @property
    def completed(self) -> bool:
        return bool(self.log.meta.get("completed"))


def _per_joint(values: Sequence[float] | None, n: int, default: np.ndarray | float) -> np.ndarray:
    if values is None:
        return np.broadcast_to(np.asarray(default, dtype=float), (n,)).copy()
    a = np.asarray(values, dtype=float).reshape(-1)
    return np.full(n, a[0]) if a.size == 1 else a.copy()


def effective_limits(spec, robot) -> dict[str, list[float]]:
    """The joint limits the controller enforces: the spec's ``limits:``, else the robot's.

    Returns:
        ``position_lower``, ``position_upper`` (rad), ``velocity`` (rad/s), ``acceleration``
        (rad/s^2, ``inf`` when unlimited), ``torque`` (Nm, the static impedance torque bound)
        and ``motor_torque`` (Nm, the robot's rating, used as the motors' range).
    """
    n = robot.nq
    lim = spec.limits
    if lim.position is not None:
        lower = _per_joint(lim.position[0], n, 0.0)
        upper = _per_joint(lim.position[1], n, 0.0)
    else:
        lower, upper = np.asarray(robot.position_lower, float), np.asarray(robot.position_upper, float)
    return {
        "position_lower": lower.tolist(),
        "position_upper": upper.tolist(),
        "velocity": _per_joint(lim.velocity, n, robot.velocity_limit).tolist(),
        "acceleration": _per_joint(lim.acceleration, n, math.inf).tolist(),
        "torque": _per_joint(lim.torque, n, robot.torque_limit).tolist(),
        "motor_torque": np.asarray(robot.torque_limit, float).tolist(),
    }


class ImpedanceArm:
    """The MuJoCo arm under joint impedance (stepped by :class:`taskdsl.sim.loop.ImpedanceLoop`).

    Args:
        scene: the compiled scene (:func:`taskdsl.sim.scene.build_scene`).
        stiffness: K per joint, Nm/rad.
        control_period: T, s; a whole number of the scene's physics steps.
        disturbances: the scene's :class:`DisturbanceSpec` objects (same order as
            ``scene.disturbance_bodies``).
    """

    def __init__(self, scene: Scene, stiffness: np.ndarray, control_period: float, disturbances=()):
        self.scene = scene
        self.model = scene.model
        self.data = mujoco.MjData(self.model)
        self.K = np.asarray(stiffness, dtype=float)
        self.period = float(control_period)
        self.substeps = max(1, int(round(control_period / self.model.opt.timestep)))
        self.period_exact = self.substeps * float(self.model.opt.timestep)  # physics time per period
        #: D_i = damping_factor_i * sqrt(M_ii(q)).
        self.damping_factor = 2.0 * DAMPING_RATIO * np.sqrt(self.K)
        self._ctrl_lo, self._ctrl_hi = self.model.actuator_ctrlrange[scene.actuator_ids].T.copy()
        self._disturbances = [
            (body, np.asarray(d.force, float), np.asarray(d.torque, float), float(d.start), float(d.end))
            for body, d in zip(scene.disturbance_bodies, disturbances)
        ]
        self._active: tuple[int, ...] = ()
        self._f6 = np.zeros(6)

    # --- state --------------------------------------------------------------------------

    def reset(self, q0: np.ndarray) -> None:
        """Put the arm at rest at ``q0`` and clear forces."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self.scene.qpos_adr] = q0
        mujoco.mj_forward(self.model, self.data)
        self._active = ()

    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def q(self) -> np.ndarray:
        """Measured joint positions (a copy), rad."""
        return self.data.qpos[self.scene.qpos_adr]

    @property
    def qdot(self) -> np.ndarray:
        """Measured joint velocities (a copy), rad/s."""
        return self.data.qvel[self.scene.dof_adr]

    def tool_position(self) -> np.ndarray:
        """World position of the tool frame, m (NaN without a tool frame)."""
        if self.scene.tool_site < 0:
            return np.full(3, math.nan)
        return self.data.site_xpos[self.scene.tool_site].copy()

    # --- stepping -----------------------------------------------------------------------

    def clip_to_motors(self, tau: np.ndarray) -> np.ndarray:
        """``tau`` (any leading shape) clipped to the motors' range, as MuJoCo applies it."""
        return np.minimum(np.maximum(tau, self._ctrl_lo), self._ctrl_hi)

    def active_disturbances(self, t: float) -> tuple[int, ...]:
        """Indices of the disturbances acting at time ``t``."""
        return tuple(i for i, (_, _, _, start, end) in enumerate(self._disturbances) if start <= t < end)

    def apply_disturbances(self, t: float) -> None:
        """Set ``xfrc_applied`` from the disturbances active at time ``t``."""
        active = self.active_disturbances(t)
        if active == self._active:
            return
        self._active = active
        self.data.xfrc_applied[:] = 0.0
        for i in active:
            body, force, torque, _, _ = self._disturbances[i]
            self.data.xfrc_applied[body, :3] += force
            self.data.xfrc_applied[body, 3:] += torque

    # --- measurement --------------------------------------------------------------------

    def contact_wrench(self) -> np.ndarray:
        """Wrench the tool exerts on the environment: (fx, fy, fz, tx, ty, tz), world axes.

        Read from MuJoCo's force and torque sensors at the tool frame, which sits on a
        massless body welded to the arm that carries the tool geom: the reaction there is
        the tool's contact wrench alone, with the moment about the tool frame origin. This is
        the sign of the controller's static wrench h: pressing into a wall in +x gives
        fx > 0. Zero without contact; NaN without a tool frame.
        """
        adr = self.scene.tool_sensor_adr
        if adr < 0:
            return np.full(6, math.nan)
        d = self.data
        rotation = d.site_xmat[self.scene.tool_site].reshape(3, 3)
        reading = d.sensordata[adr : adr + 6]
        out = np.empty(6)
        out[:3] = rotation @ reading[:3]
        out[3:] = rotation @ reading[3:]
        return out

    def contact_wrench_from_contacts(self) -> np.ndarray:
        """The same wrench as :meth:`contact_wrench`, summed over the tool geom's contacts.

        A cross-check of the sensors (slower: a Python loop over the contacts).
        """
        out = np.zeros(6)
        tool = self.scene.tool_geom
        d = self.data
        if tool < 0 or d.ncon == 0:
            return out
        contacts = d.contact
        geoms = contacts.geom
        mine = np.flatnonzero((geoms == tool).any(axis=1) & (contacts.efc_address >= 0))
        if mine.size == 0:  # excluded or inactive contacts carry no force
            return out
        origin = d.site_xpos[self.scene.tool_site]
        f6 = self._f6
        frames, positions = contacts.frame, contacts.pos
        for i in mine:
            mujoco.mj_contactForce(self.model, d, int(i), f6)
            # mj_contactForce gives the force geom1 exerts on geom2 in the contact frame,
            # whose rows are the frame's axes (normal first); the tool exerts it when it is geom1.
            rows = frames[i].reshape(3, 3)
            sign = 1.0 if geoms[i, 0] == tool else -1.0
            force = sign * (f6[:3] @ rows)
            torque = sign * (f6[3:] @ rows)
            out[:3] += force
            out[3:] += torque + np.cross(positions[i] - origin, force)
        return out


def tool_kinematics(robot, frame: str, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position (N, 3), rotation (N, 3, 3) and LOCAL_WORLD_ALIGNED Jacobian (N, 6, n) of a
    robot frame at many configurations ``q`` (N, n), from Pinocchio.

    The MuJoCo tool site sits exactly at this frame (the scene is built from the same
    URDF), so the runner computes these after the run instead of reading them every step.
    """
    model = robot.model
    data = model.createData()
    fid = model.getFrameId(frame)
    rows = q.shape[0]
    position, rotation = np.empty((rows, 3)), np.empty((rows, 3, 3))
    jac = np.empty((rows, 6, model.nv))
    for k in range(rows):
        jac[k] = pin.computeFrameJacobian(model, data, q[k], fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        pose = pin.updateFramePlacement(model, data, fid)
        position[k] = pose.translation
        rotation[k] = pose.rotation
    return position, rotation, jac


def static_wrench_estimate(robot, frame: str | None, q: np.ndarray, tau_static: np.ndarray, jac: np.ndarray | None = None) -> np.ndarray:
    """The controller's static wrench model ``h = (J(q)^T)^+ tau`` for many samples.

    Args:
        robot: the loaded robot (Pinocchio model).
        frame: the tool frame; ``None`` gives NaN.
        q: measured joint positions, shape (N, n).
        tau_static: ``K (q_v - q)``, shape (N, n).
        jac: the frame's Jacobians at ``q`` if already computed (:func:`tool_kinematics`).

    Returns:
        Shape (N, 6): force and moment about the frame origin, world axes.
    """
    rows = q.shape[0]
    if frame is None or rows == 0:
        return np.full((rows, 6), math.nan)
    if jac is None:
        jac = tool_kinematics(robot, frame, q)[2]
    # A relative cut-off on the singular values: near a singularity the estimate is
    # ill-conditioned (the paper warns about exactly that), not infinite.
    jt_pinv = np.linalg.pinv(np.transpose(jac, (0, 2, 1)), rcond=1e-8)
    return np.einsum("kij,kj->ki", jt_pinv, tau_static)


def simulate(
    spec,
    controller: ControllerLike,
    robot,
    *,
    duration: float | None = None,
    out_dir: str | Path | None = None,
    progress: bool = True,
    video: bool = False,
    viewer: bool = False,
) -> SimResult:
    """Simulate ``spec``'s scene with ``controller`` driving the impedance-controlled arm.

    Args:
        spec: the :class:`~taskdsl.spec.types.Spec` (its ``scene:`` and ``controller:``).
        controller: the compiled controller (:class:`taskdsl.runtime.Controller`).
        robot: the loaded :class:`taskdsl.model.Robot` the controller was built for.
        duration: simulated seconds; default: the scene's ``duration``.
        out_dir: where to write ``log.npz``, ``log.csv``, ``scene.xml`` (and
            ``video.mp4``); ``None`` writes nothing.
        progress: show a progress bar on stderr.
        video: render an MP4 offscreen into ``out_dir`` (needs ``out_dir``).
        viewer: show MuJoCo's interactive viewer (needs a display), paced to real time.

    Returns:
        The :class:`SimResult` with the log.

    Raises:
        SpecError: bad scene input (located).
        SimulationError: the simulation went unstable, the controller returned a
            non-finite velocity, or video/viewer cannot run; the log written so far is
            saved to ``out_dir`` first and attached to the exception as ``exc.log``.
    """
    from taskdsl.sim import video as video_mod  # rendering modules load only when used

    scene_spec = scene_of(spec)
    rate = float(controller.rate)
    period = 1.0 / rate
    scene = build_scene(spec, robot, control_rate=rate)
    q0 = initial_configuration(spec, robot)
    n = robot.nq
    if controller.n != n:
        raise SimulationError(f"the controller has {controller.n} joints, the robot {n}")
    stiffness = _per_joint(spec.controller.stiffness, n, 0.0)
    total = float(scene_spec.duration if duration is None else duration)
    if not (math.isfinite(total) and total > 0):
        raise SimulationError(f"the duration must be a positive number of seconds; got {duration!r}")
    steps = int(round(total * rate))
    out = Path(out_dir) if out_dir is not None else None
    if video and out is None:
        raise SimulationError("video=True needs an out_dir to write video.mp4 into")

    arm = ImpedanceArm(scene, stiffness, period, scene_spec.disturbances)
    arm.reset(q0)
    controller.reset(q0.copy())
    meta = {
        "spec": spec.name,
        "joint_names": list(robot.joint_names),
        "rate": rate,
        "timestep": scene.timestep,
        "duration": total,
        "stiffness": stiffness.tolist(),
        "limits": effective_limits(spec, robot),
        "tool_frame": scene.tool_frame,
        "initial": q0.tolist(),
    }
    buf = LogBuffer(steps, n, meta, getattr(controller, "manifest", None), getattr(controller, "output_layout", None))
    a = buf.arrays

    recorder = video_mod.VideoRecorder(scene, out / "video.mp4") if video else None
    live = video_mod.ViewerSession(arm) if viewer else None
    bar = Progress(total, enabled=progress)
    if recorder is not None:
        recorder.capture(arm.data, 0.0)
    # The loop writes q, qdot, q_v, the motor command and the tool's raw sensor readings
    # (tool frame) per step; the tool's pose, the world-axes wrench and the static
    # estimate follow from the logged q after the run.
    loop = ImpedanceLoop(arm, controller, steps, q0, record=buf.record_controller, raw=buf.raw)
    # Chunks end where a disturbance starts or stops, and every 0.05 simulated s for the
    # progress bar (every step when frames are rendered).
    chunk = 1 if (recorder is not None or live is not None) else max(1, int(rate / 20))
    ends = set(range(chunk, steps, chunk)) | {steps}
    active = [arm.active_disturbances(k * period) for k in range(steps)] if scene_spec.disturbances else None
    if active is not None:
        ends |= {k for k in range(1, steps) if active[k] != active[k - 1]}
    error: SimulationError | None = None
    start = time.perf_counter()
    try:
        k = 0
        for end in sorted(ends):
            if active is not None:
                arm.apply_disturbances(k * period)
            loop.run(k, end)
            k = end
            if recorder is not None:
                recorder.capture(arm.data, arm.time)
            if live is not None:
                live.sync(arm.time, start)
            bar.update(arm.time)
    except SimulationError as exc:
        error = exc
    finally:
        wall = time.perf_counter() - start
        buf.rows = loop.rows
        bar.close()
        if recorder is not None:
            recorder.close()
        if live is not None:
            live.close()

    rows, commanded, q_v = loop.rows, loop.commanded, loop.q_v
    a["t"][:rows] = np.arange(rows) * period
    for key in ("q", "qdot"):
        a[key][:rows] = getattr(loop, key)[:rows]
    a["q_v"][:rows] = q_v[:rows]
    a["tau"][:commanded] = arm.clip_to_motors(loop.tau[:commanded])
    a["tau_impedance"][:commanded] = stiffness * (q_v[1 : commanded + 1] - loop.q[:commanded])
    if scene.tool_site >= 0:
        sensor_log = loop.sensors
        q_rows = loop.q[:rows]
        position, rotation, jac = tool_kinematics(robot, scene.tool_frame, q_rows)
        a["tool_position"][:rows] = position
        a["wrench_measured"][:rows, :3] = np.einsum("kij,kj->ki", rotation, sensor_log[:rows, :3])
        a["wrench_measured"][:rows, 3:] = np.einsum("kij,kj->ki", rotation, sensor_log[:rows, 3:])
        # The estimate at the controller's inputs (q_v[k], q[k]): the value its wrench task sees.
        a["wrench_estimate"][:rows] = static_wrench_estimate(
            robot, scene.tool_frame, q_rows, stiffness * (q_v[:rows] - q_rows), jac=jac
        )
    log = buf.finish(rows, completed=error is None, error=str(error) if error else None)
    meta["wall_time"] = wall
    if out is not None:
        log.save(out)
        if scene.xml:
            (out / "scene.xml").write_text(scene.xml)
    if error is not None:
        where = f"; the log up to then is in {out}" if out is not None else ""
        failure = SimulationError(f"{error}{where}")
        failure.log = log  # type: ignore[attr-defined]
        raise failure from error
    return SimResult(
        log=log,
        scene=scene,
        wall_time=wall,
        out_dir=out,
        video_path=recorder.path if recorder is not None else None,
    )
