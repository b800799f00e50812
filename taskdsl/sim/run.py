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

import contextlib
import math
import shutil
import signal
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import mujoco  # noqa: E402  (after _gl)
import numpy as np
import pinocchio as pin  # noqa: E402

from taskdsl.errors import Diagnostic, Interrupted, Location, SimulationError, SpecError
from taskdsl.levels.hierarchy import DEFAULT_ACCELERATION
from taskdsl.sim import _gl  # noqa: F401  (chooses the GL back end before mujoco loads)
from taskdsl.sim.log import (
    IN_MEMORY_LOG_BYTES,
    WINDOW_STEPS,
    LogFile,
    LogWindow,
    MemoryLog,
    SimLog,
    log_bytes,
    replaced_atomically,
)
from taskdsl.sim.loop import ImpedanceLoop
from taskdsl.sim.progress import Progress
from taskdsl.sim.scene import Scene, build_scene, initial_configuration, scene_of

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
        (rad/s^2; the controller's own default, ``DEFAULT_ACCELERATION``, when the spec gives
        none), ``torque`` (Nm, the static impedance torque bound)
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
        "acceleration": _per_joint(lim.acceleration, n, DEFAULT_ACCELERATION).tolist(),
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
            for body, d in zip(scene.disturbance_bodies, disturbances, strict=False)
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

    def disturbance_changes(self, period: float, steps: int) -> list[int]:
        """The steps k in 1 .. steps - 1 at which the active disturbances (at t = k period)
        differ from those of step k - 1, sorted; found from the disturbances' start and
        end times, not by testing every step."""
        candidates = set()
        for *_, start, end in self._disturbances:
            for edge in (start, end):
                if not (0.0 < edge <= steps * period):
                    continue
                k = math.ceil(edge / period)  # the first k with k period >= edge, up to rounding
                while k > 0 and (k - 1) * period >= edge:
                    k -= 1
                while k * period < edge:
                    k += 1
                candidates.add(k)
        return sorted(
            k
            for k in candidates
            if 0 < k < steps and self.active_disturbances(k * period) != self.active_disturbances((k - 1) * period)
        )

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


def static_wrench_estimate(
    robot, frame: str | None, q: np.ndarray, tau_static: np.ndarray, jac: np.ndarray | None = None
) -> np.ndarray:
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

    With ``out_dir`` the log streams to disk as the run goes (:class:`~taskdsl.sim.log.LogFile`:
    memory stays flat however long the run) and the returned log is that file, memory-mapped;
    without it the whole log is kept in memory, which limits it to
    :data:`~taskdsl.sim.log.IN_MEMORY_LOG_BYTES`.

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
        SpecError: bad scene input (located), or a duration whose log does not fit (on the
            disk of ``out_dir``, or in memory without one), located at the duration.
        SimulationUnstable: the simulation went unstable or the controller returned a
            non-finite velocity; the log written so far is saved to ``out_dir`` first
            (marked partial) and attached to the exception as ``exc.log``.
        SimulationError: video/viewer cannot run, or the controller does not fit the robot.
        Interrupted: Ctrl-C (a ``KeyboardInterrupt``); the log so far is saved the same way,
            marked ``interrupted``, and attached as ``exc.log``.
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
    duration_at = scene_spec.where("duration") if duration is None else Location("--duration")
    if not (math.isfinite(total) and total > 0):
        raise SpecError(f"the duration must be a positive number of seconds; got {total!r}", duration_at)
    steps = int(round(total * rate))
    out = Path(out_dir) if out_dir is not None else None
    if video and out is None:
        raise SimulationError("video=True needs an out_dir to write video.mp4 into")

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
    window = LogWindow(
        max(1, min(steps, WINDOW_STEPS)),
        n,
        meta,
        getattr(controller, "manifest", None),
        getattr(controller, "output_layout", None),
    )
    _check_log_fits(window, steps, total, out, duration_at)
    arm = ImpedanceArm(scene, stiffness, period, scene_spec.disturbances)
    arm.reset(q0)
    controller.reset(q0.copy())
    memory = MemoryLog(steps) if out is None else None
    if memory is not None and window.complete:
        memory.reserve(window.row_shapes())  # mapped now: the process does not grow during the run
    log_file = LogFile(out) if out is not None else None
    sinks = [sink for sink in (memory, log_file) if sink is not None]

    with contextlib.ExitStack() as cleanup:
        stop = cleanup.enter_context(_DeferredInterrupt())
        if log_file is not None:
            cleanup.callback(log_file.discard)  # the temporary files, whatever happens
        video_path = cleanup.enter_context(replaced_atomically(out / "video.mp4", ".tmp.mp4")) if video else None
        recorder = video_mod.VideoRecorder(scene, video_path) if video else None
        live = video_mod.ViewerSession(arm) if viewer else None
        bar = Progress(total, enabled=progress)
        if recorder is not None:
            recorder.capture(arm.data, 0.0)
        # The loop writes q, qdot, q_v, the motor command and the tool's raw sensor readings
        # (tool frame) per step into a window of rows; the tool's pose, the world-axes wrench
        # and the static estimate follow from the logged q when the window is full.
        loop = ImpedanceLoop(arm, controller, window.capacity, q0, record=window.record_controller, raw=window.raw)

        writing = [0.0]  # s spent in flush(): not the loop's time

        def flush() -> None:
            """Complete the window's rows, hand them to the log's sinks."""
            began = time.perf_counter()
            origin = window.origin
            rows, commanded = loop.rows - origin, loop.commanded - origin
            a = window.arrays
            a["t"][:rows] = np.arange(origin, origin + rows) * period
            for key in ("q", "qdot"):
                a[key][:rows] = getattr(loop, key)[:rows]
            a["q_v"][:rows] = loop.q_v[:rows]
            a["tau"][:commanded] = arm.clip_to_motors(loop.tau[:commanded])
            a["tau_impedance"][:commanded] = stiffness * (loop.q_v[1 : commanded + 1] - loop.q[:commanded])
            if scene.tool_site >= 0 and rows:
                sensor_log = loop.sensors
                q_rows = loop.q[:rows]
                position, rotation, jac = tool_kinematics(robot, scene.tool_frame, q_rows)
                a["tool_position"][:rows] = position
                a["wrench_measured"][:rows, :3] = np.einsum("kij,kj->ki", rotation, sensor_log[:rows, :3])
                a["wrench_measured"][:rows, 3:] = np.einsum("kij,kj->ki", rotation, sensor_log[:rows, 3:])
                # The estimate at the controller's inputs (q_v[k], q[k]): the value its wrench task sees.
                a["wrench_estimate"][:rows] = static_wrench_estimate(
                    robot, scene.tool_frame, q_rows, stiffness * (loop.q_v[:rows] - q_rows), jac=jac
                )
            chunk_rows = window.chunk(rows)
            for sink in sinks:
                sink.append(chunk_rows, meta)
            writing[0] += time.perf_counter() - began

        # Chunks end where a disturbance starts or stops, where the window is full, and every
        # 0.05 simulated s for the progress bar (every step when frames are rendered).
        chunk = 1 if (recorder is not None or live is not None) else max(1, int(rate / 20))
        changes = arm.disturbance_changes(period, steps) if scene_spec.disturbances else []
        error: BaseException | None = None
        start = time.perf_counter()
        try:
            k = 0
            for end in _chunk_ends(steps, chunk, window.capacity, changes):
                if scene_spec.disturbances:
                    arm.apply_disturbances(k * period)
                loop.run(k, end)
                k = end
                if recorder is not None:
                    recorder.capture(arm.data, arm.time)
                if live is not None:
                    live.sync(arm.time, start)
                bar.update(arm.time)
                if stop.requested:
                    raise KeyboardInterrupt
                if k - window.origin == window.capacity and k < steps:
                    flush()
                    window.advance(window.capacity)
                    loop.shift()
        except BaseException as exc:  # noqa: BLE001  (Ctrl-C and a stand-in's errors too: the log is kept, then it is raised again)
            error = exc
        finally:
            wall = time.perf_counter() - start - writing[0]
            bar.close()
            if recorder is not None:
                recorder.close()
            if live is not None:
                live.close()

        rows = loop.rows
        flush()
        meta.update(_outcome(error, rows, period))
        meta["wall_time"] = wall
        if log_file is not None:
            log_file.commit(meta)
            log = SimLog.load(out, mmap=True)
            if scene.xml:
                with replaced_atomically(out / "scene.xml") as tmp:
                    tmp.write_text(scene.xml)
        else:
            log = memory.log(meta)

    if error is not None:
        where = f"; the log up to then is in {out}" if out is not None else ""
        if isinstance(error, SimulationError):
            failure: BaseException = type(error)(f"{error}{where}")
        elif isinstance(error, KeyboardInterrupt):
            failure = Interrupted(f"{meta['error']}{where}")
        else:
            with contextlib.suppress(AttributeError):
                error.log = log  # type: ignore[attr-defined]
            raise error
        failure.log = log  # type: ignore[attr-defined]
        raise failure from error
    return SimResult(
        log=log,
        scene=scene,
        wall_time=wall,
        out_dir=out,
        video_path=out / "video.mp4" if video else None,
    )


class _DeferredInterrupt:
    """Ctrl-C during a run: the first asks the loop to stop after its chunk, so the log so
    far is written whole (and marked); a second one interrupts at once. Only where Python's
    own SIGINT handler is installed (the main thread, no handler of the caller's)."""

    def __init__(self) -> None:
        self.requested = False
        self._installed = False

    def __enter__(self) -> _DeferredInterrupt:
        if (
            threading.current_thread() is threading.main_thread()
            and signal.getsignal(signal.SIGINT) is signal.default_int_handler
        ):
            signal.signal(signal.SIGINT, self._handle)
            self._installed = True
        return self

    def _handle(self, signum, frame) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

    def __exit__(self, *exc) -> None:
        if self._installed:
            signal.signal(signal.SIGINT, signal.default_int_handler)


def _outcome(error: BaseException | None, rows: int, period: float) -> dict[str, Any]:
    """The log's ``completed``, ``partial``, ``interrupted``, ``stopped_at`` and ``error``."""
    if error is None:
        return {"completed": True, "partial": False, "interrupted": False, "stopped_at": None, "error": None}
    stopped_at = max(rows - 1, 0) * period
    if isinstance(error, KeyboardInterrupt):
        message = f"interrupted (Ctrl-C) at t = {stopped_at:.3f} s"
    elif isinstance(error, SimulationError):
        message = str(error)
    else:
        message = f"{type(error).__name__}: {error}"
    return {
        "completed": False,
        "partial": True,
        "interrupted": isinstance(error, KeyboardInterrupt),
        "stopped_at": stopped_at,
        "error": message,
    }


def _chunk_ends(steps: int, every: int, window: int, changes: Sequence[int]):
    """The steps at which the loop's chunks end, in order: every ``every`` steps, at each
    multiple of ``window``, at each of ``changes`` and at ``steps``."""
    pending = iter(changes)
    change = next(pending, steps)
    k = 0
    while k < steps:
        end = min((k // every + 1) * every, (k // window + 1) * window, change, steps)
        while change <= end and change < steps:
            change = next(pending, steps)
        yield end
        k = end


def _check_log_fits(window: LogWindow, steps: int, total: float, out: Path | None, where: Location | None) -> None:
    """Refuse a duration whose log cannot be kept: on ``out``'s disk, or in memory without ``out``.

    Raises:
        SpecError: located at the duration, with the longest duration that fits.
    """
    npz_bytes, csv_bytes = log_bytes(window.row_shapes(), steps)
    per_second = (npz_bytes + 1) / total
    if out is None:
        if npz_bytes > IN_MEMORY_LOG_BYTES:
            raise SpecError(
                Diagnostic(
                    where,
                    (
                        f"a {total:g} s run logs {npz_bytes / 1e9:.3g} GB, more than the {IN_MEMORY_LOG_BYTES / 1e9:.3g} GB "
                        f"a log kept in memory may take (about {IN_MEMORY_LOG_BYTES / per_second:.0f} s here); "
                        "give an output folder to stream the log to disk, or a shorter duration"
                    ),
                )
            )
        return
    # The npz's parts, the npz assembled from them, and the CSV, at once (the parts go after).
    need = 2 * npz_bytes + csv_bytes
    probe = out
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    free = shutil.disk_usage(probe).free
    if need > free:
        raise SpecError(
            Diagnostic(
                where,
                (
                    f"a {total:g} s run needs up to {need / 1e9:.3g} GB of disk for its log in {out} "
                    f"(log.npz {npz_bytes / 1e9:.3g} GB, log.csv up to {csv_bytes / 1e9:.3g} GB, and the npz "
                    f"once more while it is assembled); {free / 1e9:.3g} GB are free, enough for about "
                    f"{total * free / need:.0f} s: give a shorter duration or free some space"
                ),
            )
        )
