"""The MuJoCo arm under joint impedance: its model and data, its state, its disturbances.

A joint impedance controller holds the physical arm at the virtual set point ``q_v``:
``tau = K (q_v - q) - D qdot + bias(q, qdot)`` with ``D_i = 2 * 0.7 * sqrt(K_i M_ii(q))``,
the torque held over the control period (FACTS.md). The bias term (gravity, Coriolis) is
MuJoCo's ``qfrc_bias``: the impedance then acts as a pure spring-damper about ``q_v``, as a
real LWR's gravity-compensated joint impedance does. The stepping itself runs in C
(:mod:`taskdsl.sim.loop`); this object owns what it steps and the measurements of the
current state (the tool's position and contact wrench).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco  # noqa: E402  (after _gl)
import numpy as np

from taskdsl.sim import _gl  # noqa: F401  (chooses the GL back end before mujoco loads)
from taskdsl.sim.scene import Scene
from taskdsl.spec.types import DisturbanceSpec

#: Damping ratio of the joint impedance (FACTS.md: D_i = 2 * 0.7 * sqrt(K_i M_ii)).
DAMPING_RATIO = 0.7


class ImpedanceArm:
    """The MuJoCo arm under joint impedance (stepped by :class:`taskdsl.sim.loop.ImpedanceLoop`).

    Args:
        scene: the compiled scene (:func:`taskdsl.sim.scene.build_scene`).
        stiffness: K per joint, Nm/rad.
        control_period: T, s; a whole number of the scene's physics steps.
        disturbances: the scene's :class:`DisturbanceSpec` objects (same order as
            ``scene.disturbance_bodies``).
    """

    def __init__(
        self,
        scene: Scene,
        stiffness: np.ndarray,
        control_period: float,
        disturbances: Sequence[DisturbanceSpec] = (),
    ) -> None:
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

    def set_stiffness(self, stiffness: np.ndarray) -> None:
        """K per joint (Nm/rad) changed in place, with the damping that follows from it: the
        C loop reads these arrays, so the next control period uses them."""
        self.K[:] = np.asarray(stiffness, dtype=float).reshape(-1)
        self.damping_factor[:] = 2.0 * DAMPING_RATIO * np.sqrt(self.K)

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
