"""The simulation's inner loop in C (``sim/impedance_loop.c``), driven from Python.

Per control step the loop reads the arm's state, calls the controller, integrates q_v,
commands the joint impedance torque and steps the physics, writing the log rows as it
goes. A compiled :class:`~taskdsl.runtime.Controller` is called straight from C; any
other controller (a Python stand-in) through a ctypes callback.

The loop's library is compiled once per MuJoCo version and cached next to the other build
products (``$TASKDSL_CACHE``; its digest is checked before it is loaded), against the
headers and ``libmujoco`` of the installed ``mujoco`` wheel: the process already has that
library loaded, so C and Python share one MuJoCo.
"""

from __future__ import annotations

import ctypes
import enum
import hashlib
import math
from pathlib import Path

import mujoco  # noqa: E402  (the caller chose the GL back end first: taskdsl.sim._gl)
import numpy as np

from taskdsl.codegen.build import compiler, run_compiler
from taskdsl.errors import SimulationError, SimulationUnstable, ToolchainError
from taskdsl.resources import build_once, cache_dir, sim_dir
from taskdsl.runtime import Controller

SOURCE = "impedance_loop.c"
# -ffp-contract=off: no fused multiply-adds, so the C arithmetic matches numpy's bit for bit.
CFLAGS = ("-O2", "-fPIC", "-shared", "-std=c11", "-ffp-contract=off")
#: Joint speeds (Euclidean norm of qdot, rad/s) above this mean the simulation blew up;
#: the LWR's fastest joint is rated at 3.6 rad/s, so nothing sane comes near it.
MAX_JOINT_SPEED = 50.0


class LoopStatus(enum.IntEnum):
    """What ``impedance_loop_run`` returns: the C enum's ``LOOP_<name>`` (the same numbers;
    tests/sim/test_loop_layout.py compares the two)."""

    OK = 0
    CONTROLLER_NOT_FINITE = 1  # qdot_v had a NaN or inf; detail: the controller's status
    CONTROLLER_FAILED = 2  # the step set `abort` (a Python stand-in raised)
    MUJOCO_WARNING = 3  # detail: the mjtWarning; MuJoCo reset the state
    STATE_NOT_FINITE = 4
    TOO_FAST = 5  # detail: |qdot| reached


_P = ctypes.c_void_p
_STEP = ctypes.CFUNCTYPE(ctypes.c_int, _P, _P, _P, _P, _P, _P)


class _Loop(ctypes.Structure):
    """Mirror of ``ImpedanceLoop`` in ``sim/impedance_loop.c``: the same fields, in order, of the
    same C types (tests/sim/test_loop_layout.py parses the C struct and compares)."""

    _fields_ = [
        ("model", _P),
        ("data", _P),
        ("n", ctypes.c_int),
        ("substeps", ctypes.c_int),
        ("qpos_adr", _P),
        ("dof_adr", _P),
        ("actuator", _P),
        ("mass_diag", _P),
        ("stiffness", _P),
        ("damping_factor", _P),
        ("period", ctypes.c_double),
        ("max_speed", ctypes.c_double),
        ("sensor_adr", ctypes.c_int),
        ("step", _P),
        ("workspace", _P),
        ("qdot_prev", _P),
        ("params", _P),
        ("out", _P),
        ("out_doubles", ctypes.c_int),
        ("out_ints", ctypes.c_int),
        ("out_ints_offset", ctypes.c_int),
        ("log_q", _P),
        ("log_qdot", _P),
        ("log_q_v", _P),
        ("log_tau", _P),
        ("log_sensors", _P),
        ("log_out", _P),
        ("log_out_ints", _P),
        ("rows", ctypes.c_int),
        ("commanded", ctypes.c_int),
        ("failure_detail", ctypes.c_double),
        ("abort", ctypes.c_int),
        ("warning_counts", ctypes.c_int * 3),
    ]


def _mujoco_dirs() -> tuple[Path, Path]:
    """(folder of libmujoco, the wheel's include folder)."""
    package = Path(mujoco.__file__).resolve().parent
    return package, package / "include"


def library() -> Path:
    """The loop's shared library, compiled first if this environment has none yet.

    The cached library is used only while it matches the sha256 recorded when it was built
    (:func:`taskdsl.resources.build_once`); a damaged one is rebuilt.

    Raises:
        SimulationError: the mujoco wheel has no ``libmujoco.so``.
        ToolchainError: no C compiler, or the cache folder cannot be written.
        CompileError: the loop does not compile.
    """
    source = sim_dir() / SOURCE
    package, include = _mujoco_dirs()
    libmujoco = next(iter(sorted(package.glob("libmujoco.so*"))), None)
    if libmujoco is None:
        raise ToolchainError(
            f"the mujoco wheel in {package} has no libmujoco.so to link the simulation loop against; reinstall mujoco"
        )
    cc = compiler()
    key = hashlib.sha256(source.read_bytes())
    for part in (mujoco.__version__, str(libmujoco), cc, *CFLAGS):
        key.update(b"\0" + part.encode())
    final = cache_dir() / f"simloop-{key.hexdigest()[:16]}"

    def build(tmp: Path) -> None:
        run_compiler(
            [
                cc,
                *CFLAGS,
                f"-I{include}",
                str(source),
                "-o",
                str(tmp / "libimpedance_loop.so"),
                str(libmujoco),
                f"-Wl,-rpath,{package}",
                "-lm",
            ],
            tmp,
        )

    build_once(final, build)
    return final / "libimpedance_loop.so"


_lib: ctypes.CDLL | None = None


def _functions() -> ctypes.CDLL:
    global _lib
    if _lib is None:
        path = library()
        try:
            lib = ctypes.CDLL(str(path))
        except OSError as exc:
            raise ToolchainError(
                f"cannot load the simulation loop library {path} ({exc}); delete {path.parent} "
                "(taskdsl rebuilds it) or set TASKDSL_CACHE to another folder"
            ) from None
        lib.impedance_loop_run.argtypes = [ctypes.POINTER(_Loop), ctypes.c_int, ctypes.c_int]
        lib.impedance_loop_run.restype = ctypes.c_int
        lib.impedance_loop_arm.argtypes = [ctypes.POINTER(_Loop)]
        lib.impedance_loop_arm.restype = None
        _lib = lib
    return _lib


def _address(a: np.ndarray) -> int:
    if not a.flags.c_contiguous:
        raise ValueError("the simulation loop writes rows in place: it needs C-contiguous arrays")
    return a.ctypes.data


class ImpedanceLoop:
    """Control periods of ``controller`` driving ``arm``, logged into arrays of ``steps``
    rows: rows ``origin .. origin + steps - 1`` of the run (:meth:`shift` moves them on, so a
    run of any length streams through a window of fixed size).

    Args:
        arm: the :class:`~taskdsl.sim.arm.ImpedanceArm`, reset to its initial state.
        controller: a compiled :class:`~taskdsl.runtime.Controller` (called from C), or any
            object with ``n`` and ``step(q, q_v)`` returning ``qdot_v`` and ``status``.
        steps: how many control periods the arrays hold at a time.
        q_v0: the virtual set point at step 0.
        record: ``record(k, result)`` for a Python controller's results (the log's).
        raw: a compiled controller's output rows to fill, ``(doubles, ints)`` arrays of
            ``steps`` rows laid out as its ``output_layout``; ``None``: not kept.

    Attributes (row k = control step origin + k; filled up to :attr:`rows` - origin):
        q, qdot: the measured state the controller saw; q_v: ``steps + 1`` rows, the set
        point (row k + 1 is what step k commanded); tau: the motor command before MuJoCo
        clipped it; sensors: the tool's raw force/torque readings (NaN without a tool).
    """

    def __init__(self, arm, controller, steps: int, q_v0: np.ndarray, *, record=None, raw=None) -> None:
        self.arm, self.controller = arm, controller  # both own memory the C side points into
        n = len(q_v0)
        self.period = arm.period
        self.steps = steps
        #: The control step of row 0 of the arrays.
        self.origin = 0
        # NaN-filled, which also maps every page now: np.zeros would leave that to the loop's
        # first writes, and the process would grow while it runs.
        self.q, self.qdot, self.tau = (np.full((steps, n), math.nan) for _ in range(3))
        self.q_v = np.full((steps + 1, n), math.nan)
        self.q_v[0] = q_v0
        self.sensors = np.full((steps, 6), math.nan)
        self._keep: list[np.ndarray] = []  # what the C side points into lives as long as this object

        def ints(values) -> int:
            return self._kept(np.ascontiguousarray(values, dtype=np.intc))

        def doubles(values) -> int:
            return self._kept(np.ascontiguousarray(values, dtype=float))

        scene, model = arm.scene, arm.model
        s = self._s = _Loop()
        s.model, s.data = model._address, arm.data._address
        s.n, s.substeps = n, arm.substeps
        s.qpos_adr, s.dof_adr = ints(scene.qpos_adr), ints(scene.dof_adr)
        s.actuator = ints(scene.actuator_ids)
        s.mass_diag = ints((model.M_rowadr + model.M_rownnz - 1)[scene.dof_adr])
        s.stiffness, s.damping_factor = doubles(arm.K), doubles(arm.damping_factor)
        s.period, s.max_speed = self.period, MAX_JOINT_SPEED
        s.sensor_adr = scene.tool_sensor_adr if scene.tool_site >= 0 else -1
        s.log_q, s.log_qdot, s.log_q_v = _address(self.q), _address(self.qdot), _address(self.q_v)
        s.log_tau, s.log_sensors = _address(self.tau), _address(self.sensors)
        self._error: BaseException | None = None
        if isinstance(controller, Controller):
            native = controller.native
            s.step, s.workspace, s.qdot_prev, s.params, s.out = (
                native.function,
                native.workspace,
                native.qdot_prev,
                native.params,
                native.out,
            )
            if raw is not None:
                out_doubles, out_ints = raw
                if (
                    out_doubles.shape != (steps, native.doubles)
                    or out_ints.shape != (steps, native.ints)
                    or out_doubles.dtype != np.float64
                    or out_ints.dtype != np.intc
                ):
                    raise ValueError("raw output rows do not match the controller's output layout")
                s.out_doubles, s.out_ints, s.out_ints_offset = native.doubles, native.ints, native.ints_offset
                s.log_out, s.log_out_ints = self._kept(out_doubles), self._kept(out_ints)
        else:
            self._python_step(controller, n, record)
        _functions().impedance_loop_arm(ctypes.byref(s))

    def _kept(self, a: np.ndarray) -> int:
        self._keep.append(a)
        return _address(a)

    def _python_step(self, controller, n: int, record) -> None:
        """Route the C loop's controller call to ``controller.step`` through a callback."""
        out = np.zeros(n)
        row_bytes = 8 * n
        q_base = _address(self.q)
        s = self._s

        def step(_workspace, q, _q_v, _qdot_prev, _params, _out) -> int:
            k = (q - q_base) // row_bytes
            try:
                result = controller.step(self.q[k], self.q_v[k])
                if record is not None:
                    record(self.origin + k, result)
                out[:] = result.qdot_v
                return int(result.status)
            except BaseException as exc:  # ctypes would print and drop it: hand it over
                self._error = exc
                s.abort = 1
                return 0

        self._callback = _STEP(step)
        s.step = ctypes.cast(self._callback, _P).value
        s.out, s.qdot_prev = self._kept(out), self._kept(np.zeros(n))

    @property
    def rows(self) -> int:
        """Log rows written since the start of the run (control steps the controller answered)."""
        return self.origin + self._s.rows

    @property
    def commanded(self) -> int:
        """Control periods whose torque was sent to the arm since the start of the run."""
        return self.origin + self._s.commanded

    def shift(self) -> None:
        """Move the arrays on: row 0 becomes the next step (the rows so far are read).

        Only between whole steps (every answered step commanded); the next step's q_v,
        already in the row after the last, moves to row 0.
        """
        s = self._s
        if s.rows != s.commanded:
            raise ValueError("the loop stopped inside a step: nothing to shift to")
        self.q_v[0] = self.q_v[s.rows]
        self.origin += s.rows
        s.rows = s.commanded = 0

    def run(self, k0: int, k1: int) -> None:
        """Control steps ``k0 .. k1 - 1``.

        Raises:
            SimulationUnstable: the controller returned a non-finite qdot_v, or the
                simulation went unstable (MuJoCo's warnings, a non-finite state, a joint
                speed above :data:`MAX_JOINT_SPEED`).
            Exception: whatever a Python controller's ``step`` raised.
        """
        s = self._s
        if not (self.origin + s.rows == k0 <= k1 <= self.origin + self.steps):
            raise ValueError(f"steps {k0}..{k1} do not follow row {self.rows} within the arrays' {self.steps} rows")
        failure = _functions().impedance_loop_run(ctypes.byref(s), k0 - self.origin, k1 - self.origin)
        if failure == LoopStatus.OK:
            return
        if failure == LoopStatus.CONTROLLER_FAILED:
            error, self._error, s.abort = self._error, None, 0
            if error is None:  # only the Python stand-in's callback sets abort, with its error
                raise SimulationError("the controller stopped the simulation loop without an error")
            raise error
        if failure == LoopStatus.CONTROLLER_NOT_FINITE:
            raise SimulationUnstable(
                f"the controller returned a non-finite qdot_v at t = {(self.rows - 1) * self.period:.3f} s "
                f"(status {int(s.failure_detail)})"
            )
        t = self.commanded * self.arm.period_exact
        if failure == LoopStatus.MUJOCO_WARNING:
            name = mujoco.mjtWarning(int(s.failure_detail)).name
            raise SimulationUnstable(
                f"the simulation went unstable at t = {t:.3f} s: MuJoCo reported {name} (and reset the state)"
            )
        if failure == LoopStatus.STATE_NOT_FINITE:
            raise SimulationUnstable(f"the simulation went unstable at t = {t:.3f} s: the state is not finite")
        raise SimulationUnstable(
            f"the simulation went unstable at t = {t:.3f} s: the joint speed |qdot| reached "
            f"{s.failure_detail:.1f} rad/s (> {MAX_JOINT_SPEED:g} rad/s; the arm's joints are rated below 4 rad/s)"
        )
