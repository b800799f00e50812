"""The spec's MuJoCo arm as a stand-in robot over UDP, paced at real time (``taskdsl serve``).

Like a KUKA LWR behind FRI, the robot sends its measured state (q, tau) every control period
and applies the newest command (q_v) a controller sent back; the joint impedance
(:mod:`taskdsl.sim.arm`) holds the arm at q_v. The wire format is
:mod:`taskdsl.codegen.udp_protocol`, shared with the generated real-time client
(``rt_client.c`` in every compile output).

Rules of the robot:

- It binds to a loopback address unless told ``allow_remote`` (:func:`parse_udp_address`).
- One client per run: the first HELLO whose spec digest, joint and row counts match the
  robot's controller is welcomed; any other HELLO is refused with the reason (a client for
  another spec, or a second client while one runs).
- Every datagram is checked for its exact size, magic, version and kind before it is read;
  one that fails is counted (``malformed``) and dropped, one from another address than the
  client's is counted (``foreign``) and dropped, a command with non-finite q_v is counted
  (``rejected``) and not applied.
- No command for ``timeout`` seconds after the first: the arm holds position (q_v = its
  measured q) and the run ends (``end: client silent``).
- During the run it asks for ``SCHED_FIFO`` at :data:`SERVER_PRIORITY` (below the client's)
  and reports whether it got it; behind its deadlines it catches up period by period, so
  the simulated time keeps to real time.
"""

from __future__ import annotations

import contextlib
import ipaddress
import math
import os
import select
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np

from taskdsl.codegen import udp_protocol as wire
from taskdsl.errors import Location, SimulationError, SpecError
from taskdsl.sim import _gl  # noqa: F401  (chooses the GL back end before mujoco loads)
from taskdsl.sim.arm import ImpedanceArm
from taskdsl.sim.scene import Scene

#: Behind by less than this, the robot catches up period by period (physics keeps real
#: time); behind by more (a stalled process), it skips whole periods.
CATCH_UP_SECONDS = 0.05
#: Longest run that records its rows for an MCAP file (rows kept in memory until the end).
MAX_RECORDED_SECONDS = 600.0


def parse_udp_address(text: str, *, allow_remote: bool = False) -> tuple[str, int]:
    """``HOST:PORT`` (IPv4) as ``(host, port)``; port 0 lets the system choose one.

    Raises:
        SpecError: located at ``--udp``: not ``HOST:PORT``, a host that is not an IPv4
            address, a port outside 0..65535, or a non-loopback host without ``allow_remote``.
    """
    where = Location("--udp")
    host, sep, port_text = str(text).rpartition(":")
    if not sep or not host or not port_text.isdigit():
        raise SpecError(f"expected HOST:PORT such as 127.0.0.1:30200; got {text!r}", where)
    try:
        address = ipaddress.IPv4Address(host)
    except ValueError:
        raise SpecError(f"the host must be an IPv4 address such as 127.0.0.1; got {host!r}", where) from None
    port = int(port_text)
    if port > 65535:
        raise SpecError(f"the port must be in 0..65535 (0: any free port); got {port}", where)
    if not address.is_loopback and not allow_remote:
        raise SpecError(
            f"{host} is not a loopback address: the robot would be reachable from other machines "
            "without authentication; use 127.0.0.1, or add --allow-remote on a network you trust",
            where,
        )
    return str(address), port


@dataclass
class ServeReport:
    """What a run of :class:`UdpRobot` did (printed by ``taskdsl serve``).

    Latencies are in seconds: ``round_trip`` from a STATE sent to the COMMAND answering it
    received; ``tick_late`` how late each period started after its deadline.
    """

    end: str = ""
    client: str = ""
    scheduling: str = ""
    steps: int = 0
    commands: int = 0
    periods_without_command: int = 0
    malformed: int = 0
    foreign: int = 0
    rejected: int = 0
    refused: int = 0
    held: bool = False
    round_trip: list[float] = field(default_factory=list)
    tick_late: list[float] = field(default_factory=list)
    statuses: dict[int, int] = field(default_factory=dict)
    final_wrench: np.ndarray = field(default_factory=lambda: np.full(6, math.nan))
    final_q: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def completed(self) -> bool:
        return self.end in ("duration reached", "the client said bye")

    def lines(self) -> list[str]:
        def figures(values: list[float]) -> str:
            if not values:
                return "none"
            us = np.asarray(values) * 1e6
            return (
                f"max {us.max():.0f} median {np.median(us):.0f} p99 {np.percentile(us, 99):.0f} "
                f"p999 {np.percentile(us, 99.9):.0f}"
            )

        statuses = " ".join(f"{code}={count}" for code, count in sorted(self.statuses.items())) or "none"
        return [
            f"end: {self.end}",
            f"client: {self.client or 'none'}",
            f"scheduling: {self.scheduling or 'none'}",
            f"steps: {self.steps}",
            f"commands: {self.commands}",
            f"periods without a new command: {self.periods_without_command}",
            f"round trip us: {figures(self.round_trip)}",
            f"tick lateness us: {figures(self.tick_late)}",
            f"malformed datagrams dropped: {self.malformed}",
            f"foreign datagrams dropped: {self.foreign}",
            f"non-finite commands rejected: {self.rejected}",
            f"clients refused: {self.refused}",
            f"held position: {'yes' if self.held else 'no'}",
            f"controller statuses: {statuses}",
            "final wrench (N, Nm): " + " ".join(f"{v:.3f}" for v in self.final_wrench),
        ]


@dataclass
class ServeRecord:
    """The rows of a run (one per period) for :func:`taskdsl.sim.mcap_log.write_serve_mcap`."""

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    tau: np.ndarray
    q_v: np.ndarray
    wrench: np.ndarray
    sigma: np.ndarray
    rows: int = 0

    @classmethod
    def allocate(cls, steps: int, n: int, task_rows: int) -> ServeRecord:
        z = np.zeros
        return cls(
            z(steps), z((steps, n)), z((steps, n)), z((steps, n)), z((steps, n)), z((steps, 6)), z((steps, task_rows))
        )

    def truncated(self) -> ServeRecord:
        k = self.rows
        return ServeRecord(
            self.t[:k], self.q[:k], self.qdot[:k], self.tau[:k], self.q_v[:k], self.wrench[:k], self.sigma[:k], k
        )


class UdpRobot:
    """The arm of ``scene`` served over UDP at ``address``.

    Args:
        scene: the compiled scene (:func:`taskdsl.sim.scene.build_scene`).
        stiffness: K per joint, Nm/rad.
        rate: the control rate, Hz (the spec's).
        q0: the initial configuration.
        digest: the spec digest a client must greet with (the manifest's ``spec_digest``).
        task_rows: the controller's task rows (the manifest's ``rows``).
        address: ``(host, port)`` from :func:`parse_udp_address`.
        timeout: seconds without a command after which the arm holds position.
    """

    def __init__(
        self,
        scene: Scene,
        stiffness: np.ndarray,
        rate: float,
        q0: np.ndarray,
        digest: str,
        task_rows: int,
        address: tuple[str, int],
        *,
        timeout: float = 0.1,
    ) -> None:
        self.period = 1.0 / float(rate)
        self.arm = ImpedanceArm(scene, stiffness, self.period, ())
        self.q0 = np.asarray(q0, dtype=float)
        self.n = self.q0.size
        self.digest = digest
        self.task_rows = int(task_rows)
        self.timeout = float(timeout)
        self.state_size = wire.state_size(self.n)
        self.command_size = wire.command_size(self.n, self.task_rows)
        if self.command_size > wire.MAX_DATAGRAM:
            raise SimulationError(
                f"a command of this controller ({self.n} joints, {self.task_rows} task rows) takes "
                f"{self.command_size} bytes, more than a UDP datagram holds ({wire.MAX_DATAGRAM})"
            )
        self.socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.socket.bind(address)
        self.socket.setblocking(False)
        self.address: tuple[str, int] = self.socket.getsockname()
        model = scene.model
        self._mass_diag = (model.M_rowadr + model.M_rownnz - 1)[scene.dof_adr]

    def close(self) -> None:
        self.socket.close()

    def __enter__(self) -> UdpRobot:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- datagrams ----------------------------------------------------------------------

    def _kind(self, data: bytes) -> tuple[int, int] | None:
        """(kind, seq) of a datagram whose header and size are valid for its kind; else None."""
        if len(data) < wire.HEADER.size:
            return None
        magic, version, kind, seq = wire.HEADER.unpack_from(data)
        sizes = {
            wire.HELLO: wire.HEADER.size + wire.HELLO_BODY.size,
            wire.COMMAND: self.command_size,
            wire.BYE: wire.HEADER.size,
        }
        if magic != wire.MAGIC or version != wire.VERSION or sizes.get(kind) != len(data):
            return None
        return kind, seq

    def _answer_hello(self, data: bytes, sender: tuple[str, int], client: tuple[str, int] | None) -> bool:
        """Welcome or refuse a HELLO; True if ``sender`` is (now) the client."""
        digest, n, rows = wire.HELLO_BODY.unpack_from(data, wire.HEADER.size)
        reason = ""
        if client is not None and sender != client:
            reason = f"busy: the robot serves {client[0]}:{client[1]}"
        elif digest != self.digest.encode("ascii"):
            shown = digest.decode("ascii", "replace")[:16]
            reason = f"spec digest {shown}... is not the robot's {self.digest[:16]}...: a client for another spec"
        elif n != self.n or rows != self.task_rows:
            reason = f"{n} joints and {rows} task rows; the robot has {self.n} and {self.task_rows}"
        if reason:
            body = wire.REFUSE_BODY.pack(reason.encode("ascii", "replace")[: wire.REASON_BYTES])
            self.socket.sendto(wire.header(wire.REFUSE, 0) + body, sender)
            return False
        body = wire.WELCOME_BODY.pack(self.n, self.task_rows, self.period)
        self.socket.sendto(wire.header(wire.WELCOME, 0) + body, sender)
        return True

    def wait_for_client(self, wait: float, report: ServeReport) -> tuple[str, int] | None:
        """Answers HELLOs for up to ``wait`` seconds; the address of the welcomed client, or None."""
        until = time.monotonic() + wait
        while (left := until - time.monotonic()) > 0:
            readable, _, _ = select.select([self.socket], [], [], left)
            if not readable:
                continue
            data, sender = self._receive()
            if data is None:
                continue
            kind = self._kind(data)
            if kind is None or kind[0] != wire.HELLO:
                report.malformed += 1
                continue
            if self._answer_hello(data, sender, None):
                return sender
            report.refused += 1
        return None

    def _receive(self) -> tuple[bytes | None, tuple[str, int]]:
        try:
            data, sender = self.socket.recvfrom(wire.MAX_DATAGRAM)
        except (BlockingIOError, ConnectionRefusedError):  # nothing waiting; an ICMP error of the client's port
            return None, ("", 0)
        return data, sender

    # --- the run ------------------------------------------------------------------------

    def run(
        self, client: tuple[str, int], duration: float, report: ServeReport, record: ServeRecord | None = None
    ) -> ServeReport:
        """Serves the arm to ``client`` for ``duration`` seconds of real time; fills ``report``."""
        report.client = f"{client[0]}:{client[1]}"
        report.scheduling, restore = _real_time_scheduling()
        try:
            return self._run(client, duration, report, record)
        finally:
            restore()

    def _run(
        self, client: tuple[str, int], duration: float, report: ServeReport, record: ServeRecord | None
    ) -> ServeReport:
        arm, period = self.arm, self.period
        arm.reset(self.q0)
        q_v = self.q0.copy()
        sigma = np.zeros(self.task_rows)
        sent = np.zeros(1024)  # monotonic send time of each STATE, by seq % 1024
        steps = int(round(duration / period))
        last_command = time.monotonic() + 1.0  # a grace second for the client's first answer
        got_command = False
        deadline = time.monotonic()
        k = 0
        report.end = "duration reached"
        while k < steps:
            # Until the deadline: read what comes (the newest command wins at the deadline).
            fresh = False
            while True:
                now = time.monotonic()
                if now >= deadline:
                    break
                readable, _, _ = select.select([self.socket], [], [], deadline - now)
                if not readable:
                    continue
                while True:
                    data, sender = self._receive()
                    if data is None:
                        break
                    received = time.monotonic()
                    outcome = self._handle(data, sender, client, q_v, sigma, report)
                    if outcome == wire.COMMAND:
                        seq = int(wire.HEADER.unpack_from(data)[3])
                        if 0 <= k - 1 - seq < len(sent):  # the answer to a state of the last 1024
                            report.round_trip.append(received - sent[seq % len(sent)])
                        fresh = got_command = True
                        last_command = received
                    elif outcome == wire.BYE:
                        report.end = "the client said bye"
                        steps = k
            if k >= steps:
                break
            now = time.monotonic()
            report.tick_late.append(now - deadline)
            if not fresh and got_command:
                report.periods_without_command += 1
            if now - last_command > self.timeout:
                q_v[:] = arm.q  # hold position where the arm is
                report.held = True
                report.end = f"client silent for {self.timeout * 1e3:.0f} ms at t = {k * period:.3f} s: position held"
                self._step_physics(q_v)
                break
            tau = self._step_physics(q_v)
            state = wire.header(wire.STATE, k) + np.concatenate(([k * period], arm.q, tau)).astype("<f8").tobytes()
            self.socket.sendto(state, client)
            sent[k % len(sent)] = time.monotonic()
            if record is not None:
                i = record.rows
                record.t[i] = arm.time
                record.q[i], record.qdot[i], record.tau[i], record.q_v[i] = arm.q, arm.qdot, tau, q_v
                record.wrench[i] = arm.contact_wrench()
                record.sigma[i] = sigma
                record.rows += 1
            k += 1
            report.steps = k
            deadline += period
            behind = time.monotonic() - deadline
            if behind > CATCH_UP_SECONDS:  # a long stall: skip whole periods (the client's phase stays)
                deadline += period * math.ceil(behind / period)
        for _ in range(3):  # END, repeated against loss
            self.socket.sendto(wire.header(wire.END, k), client)
        report.final_wrench = arm.contact_wrench()
        report.final_q = arm.q.copy()
        return report

    def _handle(
        self,
        data: bytes,
        sender: tuple[str, int],
        client: tuple[str, int],
        q_v: np.ndarray,
        sigma: np.ndarray,
        report: ServeReport,
    ) -> int:
        """Checks one datagram during the run; applies a valid command to ``q_v``. Returns its kind (0: dropped)."""
        kind_seq = self._kind(data)
        if kind_seq is None:
            report.malformed += 1
            return 0
        kind = kind_seq[0]
        if kind == wire.HELLO:
            if not self._answer_hello(data, sender, client):
                report.refused += 1
            return 0
        if sender != client:
            report.foreign += 1
            return 0
        if kind == wire.COMMAND:
            status = int.from_bytes(data[wire.HEADER.size : wire.HEADER.size + 4], "little", signed=True)
            values = np.frombuffer(data, dtype="<f8", offset=wire.HEADER.size + 8)
            if not np.all(np.isfinite(values[: self.n])):
                report.rejected += 1
                return 0
            q_v[:] = values[: self.n]
            sigma[:] = np.nan_to_num(values[self.n :])
            report.commands += 1
            report.statuses[status] = report.statuses.get(status, 0) + 1
        return kind

    def _step_physics(self, q_v: np.ndarray) -> np.ndarray:
        """One control period of the joint impedance about ``q_v`` (as ``sim/impedance_loop.c``);
        returns the motor torque applied."""
        arm = self.arm
        d = arm.data
        damping = arm.damping_factor * np.sqrt(d.M[self._mass_diag])
        tau = arm.K * (q_v - arm.q) - damping * arm.qdot + d.qfrc_bias[arm.scene.dof_adr]
        tau = arm.clip_to_motors(tau)
        d.ctrl[arm.scene.actuator_ids] = tau
        for _ in range(arm.substeps):
            mujoco.mj_step(arm.model, d)
        return tau


#: The robot's real-time priority: below the generated client's 80, so a client on the same
#: machine is not delayed by the stand-in robot.
SERVER_PRIORITY = 70


def _real_time_scheduling() -> tuple[str, Callable[[], None]]:
    """Asks for SCHED_FIFO for the run; (what was got, how to restore the previous policy)."""
    try:
        previous = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(SERVER_PRIORITY))
    except (AttributeError, OSError) as exc:  # not Linux, or not permitted
        reason = exc.strerror if isinstance(exc, OSError) else "not available here"
        return f"SCHED_OTHER (SCHED_FIFO not permitted: {reason})", lambda: None

    def restore() -> None:
        with contextlib.suppress(OSError):
            os.sched_setscheduler(0, previous[0], previous[1])

    return f"SCHED_FIFO priority {SERVER_PRIORITY}", restore
