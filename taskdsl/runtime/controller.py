"""Stage 6: a compiled controller folder loaded into Python through ctypes."""

from __future__ import annotations

import ctypes
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from taskdsl.errors import TaskdslError

_DOUBLE_P = ctypes.POINTER(ctypes.c_double)


def _output_struct(n: int, rows: int, levels: int) -> type[ctypes.Structure]:
    rows, levels = max(rows, 1), max(levels, 1)
    fields = [("qdot_v", ctypes.c_double * n)]
    fields += [(name, ctypes.c_double * rows) for name in ("slack", "sigma", "sigma_lower", "sigma_upper", "velocity_lower", "velocity_upper")]
    fields += [("qdot_lower", ctypes.c_double * n), ("qdot_upper", ctypes.c_double * n)]
    fields += [("level_status", ctypes.c_int * levels), ("status", ctypes.c_int), ("iterations", ctypes.c_int)]
    return type("Output", (ctypes.Structure,), {"_fields_": fields})


@dataclass(frozen=True)
class TaskValue:
    value: np.ndarray  # sigma in the task's subspace
    lower: np.ndarray  # sigma_min
    upper: np.ndarray  # sigma_max


class StepResult:
    """What one step returned. Arrays are copies (safe to keep)."""

    __slots__ = ("_controller", "qdot_v", "status", "level_status", "slack", "sigma", "sigma_lower", "sigma_upper",
                 "velocity_lower", "velocity_upper", "joint_velocity_lower", "joint_velocity_upper", "iterations")

    def __init__(self, controller: Controller, out) -> None:
        self._controller = controller
        rows = controller.rows
        self.qdot_v = np.array(out.qdot_v)
        self.status = int(out.status)
        self.level_status = tuple(out.level_status[: controller.level_count])
        self.slack = np.array(out.slack)[:rows]
        self.sigma = np.array(out.sigma)[:rows]
        self.sigma_lower = np.array(out.sigma_lower)[:rows]
        self.sigma_upper = np.array(out.sigma_upper)[:rows]
        self.velocity_lower = np.array(out.velocity_lower)[:rows]
        self.velocity_upper = np.array(out.velocity_upper)[:rows]
        self.joint_velocity_lower = np.array(out.qdot_lower)
        self.joint_velocity_upper = np.array(out.qdot_upper)
        self.iterations = int(out.iterations)

    @property
    def ok(self) -> bool:
        return self.status == 0

    @property
    def slacks(self) -> tuple[np.ndarray, ...]:
        """The slack of each level's own rows."""
        return tuple(self.slack[lv["offset"]: lv["offset"] + lv["dim"]] for lv in self._controller.manifest["levels"])

    @property
    def tasks(self) -> dict[str, TaskValue]:
        out = {}
        for task in self._controller.manifest["tasks"]:
            rows = slice(task["offset"], task["offset"] + task["dim"])
            out[task["name"]] = TaskValue(self.sigma[rows], self.sigma_lower[rows], self.sigma_upper[rows])
        return out


class Controller:
    """A compiled controller: ``step(q, q_v)`` calls the generated C ``step`` function.

    The controller keeps the previous qdot_v (for the acceleration limit) and the current
    runtime parameter vector ``params`` (defaults from the spec; ``reset`` fills the
    ``target: initial`` entries).
    """

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        manifest_path = self.folder / "manifest.json"
        if not manifest_path.exists():
            raise TaskdslError(f"{self.folder}: not a compiled taskdsl controller (no manifest.json)")
        self.manifest = json.loads(manifest_path.read_text())
        m = self.manifest
        self.n = int(m["n"])
        self.rows = int(m["rows"])
        self.level_count = len(m["levels"])
        self.rate = float(m["rate"])
        self.period = float(m["period"])
        self.joint_names = tuple(m["joint_names"])
        self.task_names = tuple(t["name"] for t in m["tasks"])
        self._lib = ctypes.CDLL(str(self.folder / m["library"]))
        prefix = m["prefix"]
        self._output_type = _output_struct(self.n, self.rows, self.level_count)
        self._create = getattr(self._lib, f"{prefix}_create")
        self._create.restype = ctypes.c_void_p
        self._destroy = getattr(self._lib, f"{prefix}_destroy")
        self._destroy.argtypes = [ctypes.c_void_p]
        self._step = getattr(self._lib, f"{prefix}_step")
        self._step.argtypes = [ctypes.c_void_p, _DOUBLE_P, _DOUBLE_P, _DOUBLE_P, _DOUBLE_P, ctypes.POINTER(self._output_type)]
        self._step.restype = ctypes.c_int
        self._defaults = getattr(self._lib, f"{prefix}_default_parameters")
        self._defaults.argtypes = [_DOUBLE_P]
        self._initial = getattr(self._lib, f"{prefix}_initial_parameters")
        self._initial.argtypes = [_DOUBLE_P, _DOUBLE_P]
        self._workspace = self._create()
        if not self._workspace:
            raise TaskdslError("controller workspace allocation failed")
        self._out = self._output_type()
        self._out_p = ctypes.pointer(self._out)
        self.params = np.zeros(int(m["parameter_count"]))
        self._defaults(self.params.ctypes.data_as(_DOUBLE_P))
        self.qdot_prev = np.zeros(self.n)
        self._params_by_name = {p["name"]: p for p in m["parameters"]}

    def __del__(self) -> None:
        workspace = getattr(self, "_workspace", None)
        if workspace:
            self._destroy(workspace)
            self._workspace = None

    # -- parameters -----------------------------------------------------------------
    @property
    def parameter_names(self) -> tuple[str, ...]:
        return tuple(self._params_by_name)

    def default_parameters(self) -> np.ndarray:
        params = np.zeros_like(self.params)
        self._defaults(params.ctypes.data_as(_DOUBLE_P))
        return params

    def initial_parameters(self, q0, params=None) -> np.ndarray:
        """``params`` (default: the spec's) with the ``target: initial`` entries taken at q0."""
        out = np.array(self.default_parameters() if params is None else params, dtype=float)
        q0 = np.ascontiguousarray(q0, dtype=float)
        self._initial(q0.ctypes.data_as(_DOUBLE_P), out.ctypes.data_as(_DOUBLE_P))
        return out

    def parameter(self, name: str) -> np.ndarray:
        p = self._params_by_name[name]
        block = self.params[p["offset"]: p["offset"] + p["shape"][0] * p["shape"][1]]
        return block.reshape(p["shape"], order="F")

    def set_parameter(self, name: str, value) -> None:
        if name not in self._params_by_name:
            raise KeyError(f"unknown parameter '{name}'; available: {', '.join(self._params_by_name)}")
        p = self._params_by_name[name]
        size = p["shape"][0] * p["shape"][1]
        block = np.broadcast_to(np.asarray(value, dtype=float), tuple(p["shape"])).reshape(-1, order="F")
        self.params[p["offset"]: p["offset"] + size] = block

    def reset(self, q0) -> None:
        """Starts a run at q = q_v = q0: initial targets resolved, previous velocity zero."""
        self.params = self.initial_parameters(q0, self.params)
        self.qdot_prev = np.zeros(self.n)

    # -- the step ---------------------------------------------------------------------
    def step(self, q, q_v, params=None) -> StepResult:
        q = np.ascontiguousarray(q, dtype=float)
        q_v = np.ascontiguousarray(q_v, dtype=float)
        p = self.params if params is None else np.ascontiguousarray(params, dtype=float)
        if q.shape != (self.n,) or q_v.shape != (self.n,) or p.shape != self.params.shape:
            raise ValueError(f"step expects q and q_v of size {self.n} and params of size {self.params.size}")
        self._step(self._workspace, q.ctypes.data_as(_DOUBLE_P), q_v.ctypes.data_as(_DOUBLE_P),
                   self.qdot_prev.ctypes.data_as(_DOUBLE_P), p.ctypes.data_as(_DOUBLE_P), self._out_p)
        result = StepResult(self, self._out)
        self.qdot_prev = result.qdot_v.copy()
        return result
