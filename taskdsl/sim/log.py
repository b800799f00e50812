"""The simulation log: one row per control step, saved as ``log.npz`` and ``log.csv``.

Row ``k`` describes the control step at ``t[k] = k T``:

======================  ==========  =====================================================
key                     shape       meaning
======================  ==========  =====================================================
``t``                   (N,)        time, s
``q``, ``qdot``         (N, n)      measured joint positions (rad) and velocities (rad/s)
``q_v``                 (N, n)      virtual set point fed to the controller, rad
``qdot_v``              (N, n)      the controller's answer, rad/s; ``q_v[k+1] = q_v[k] + T qdot_v[k]``
``qdot_v_lower/upper``  (N, n)      the hard bounds on ``qdot_v`` the controller used
``tau``                 (N, n)      commanded motor torque held over [t, t + T], Nm
                                    (impedance + damping + bias compensation, clipped to
                                    the motors' range)
``tau_impedance``       (N, n)      its static part ``K (q_v[k+1] - q[k])``, Nm: the torque
                                    that the spec's torque limit bounds
``wrench_measured``     (N, 6)      contact wrench the tool exerts on the environment,
                                    from MuJoCo force/torque sensors at the tool frame
                                    (the tool's contacts only): force (N) and moment about
                                    the tool frame origin (Nm), world axes
``wrench_estimate``     (N, 6)      the static estimate ``h = (J^T)^+ K (q_v - q)`` at the
                                    measured q, same frame (Pinocchio, LOCAL_WORLD_ALIGNED)
``tool_position``       (N, 3)      measured tool frame origin (world), m
``status``              (N,)        the controller's status (0: ok)
``level_status``        (N, L)      per QP level status
``task/NAME/value``     (N, m)      task value sigma (in the task's subspace) and its
``task/NAME/lower|upper``           bounds sigma_min, sigma_max
``slack/I``             (N, m_I)    slacks of level I (0-based)
======================  ==========  =====================================================

``meta`` (JSON) holds the names, the limits, the rates and whether the run completed.
The wrench rows are ``fx, fy, fz, tx, ty, tz``; ``wrench_measured`` is zero without
contact; both wrench arrays are NaN when the scene has no tool frame.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

LOG_NPZ = "log.npz"
LOG_CSV = "log.csv"
WRENCH_ROWS = ("fx", "fy", "fz", "tx", "ty", "tz")

# Per-step arrays over joints (their CSV columns are named after the joints).
JOINT_KEYS = ("q", "qdot", "q_v", "qdot_v", "qdot_v_lower", "qdot_v_upper", "tau", "tau_impedance")


@dataclass
class SimLog:
    """Arrays of a simulation run (first axis: control step) plus JSON-able metadata.

    Attributes:
        arrays: key -> array, see the module docstring for the keys.
        meta: ``spec``, ``joint_names``, ``task_names``, ``levels``, ``rate`` (Hz),
            ``timestep`` (s), ``duration`` (s, requested), ``stiffness`` (Nm/rad), ``limits``
            (``position_lower/upper``, ``velocity``, ``acceleration``, ``torque`` lists, and the
            motors' ``motor_torque``), ``completed`` (bool), ``error`` (str or None).
    """

    arrays: dict[str, np.ndarray]
    meta: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.arrays["t"].shape[0])

    def __getitem__(self, key: str) -> np.ndarray:
        return self.arrays[key]

    @property
    def t(self) -> np.ndarray:
        """Time of each row, s."""
        return self.arrays["t"]

    @property
    def task_names(self) -> tuple[str, ...]:
        return tuple(self.meta.get("task_names", ()))

    def task(self, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(value, lower, upper)`` of one task over time, each of shape (N, m).

        Raises:
            KeyError: unknown task; the message lists the logged ones.
        """
        key = f"task/{name}/value"
        if key not in self.arrays:
            raise KeyError(f"no task '{name}' in the log; logged: {', '.join(self.task_names)}")
        return self.arrays[key], self.arrays[f"task/{name}/lower"], self.arrays[f"task/{name}/upper"]

    def slack(self, level: int) -> np.ndarray:
        """Slacks of QP level ``level`` (0-based) over time, shape (N, m_level)."""
        return self.arrays[f"slack/{level}"]

    def limit(self, name: str) -> np.ndarray:
        """One of the effective joint limits of ``meta['limits']`` as an array."""
        return np.asarray(self.meta["limits"][name], dtype=float)

    def truncated(self, rows: int) -> SimLog:
        """The first ``rows`` rows (what an interrupted run got to)."""
        return SimLog({k: v[:rows] for k, v in self.arrays.items()}, dict(self.meta))

    # --- files ----------------------------------------------------------------------------

    def save(self, out_dir: str | Path) -> tuple[Path, Path]:
        """Write ``log.npz`` and ``log.csv`` into ``out_dir`` (created if needed).

        Returns:
            The paths of the npz and the CSV file.
        """
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        npz_path, csv_path = out / LOG_NPZ, out / LOG_CSV
        np.savez_compressed(npz_path, __meta__=np.array(json.dumps(self.meta)), **self.arrays)
        header, columns = self._csv_columns()
        table = np.column_stack(columns) if columns else np.zeros((len(self), 0))
        # Comments off: a spreadsheet reads the first line as the header.
        np.savetxt(csv_path, table, delimiter=",", header=",".join(header), comments="", fmt="%.9g")
        return npz_path, csv_path

    @classmethod
    def load(cls, path: str | Path) -> SimLog:
        """Read a ``log.npz`` written by :meth:`save` (``path`` may be its folder)."""
        p = Path(path)
        if p.is_dir():
            p = p / LOG_NPZ
        with np.load(p, allow_pickle=False) as data:
            meta = json.loads(str(data["__meta__"]))
            arrays = {k: data[k] for k in data.files if k != "__meta__"}
        return cls(arrays, meta)

    def _csv_columns(self) -> tuple[list[str], list[np.ndarray]]:
        joints = list(self.meta.get("joint_names", ()))
        task_rows = self.meta.get("task_rows", {})
        header: list[str] = []
        columns: list[np.ndarray] = []
        for key, value in self.arrays.items():
            value = value.reshape(value.shape[0], -1)
            if value.shape[1] == 1 and self.arrays[key].ndim == 1:
                names = [key]
            elif key in JOINT_KEYS and len(joints) == value.shape[1]:
                names = [f"{key}[{j}]" for j in joints]
            elif key.startswith("wrench_"):
                names = [f"{key}[{r}]" for r in WRENCH_ROWS]
            elif key == "tool_position":
                names = [f"{key}[{r}]" for r in ("x", "y", "z")]
            elif key.startswith("task/") and len(task_rows.get(key.split("/")[1], ())) == value.shape[1]:
                names = [f"{key}[{r}]" for r in task_rows[key.split("/")[1]]]
            else:
                names = [f"{key}[{i}]" for i in range(value.shape[1])]
            header += names
            columns.append(value.astype(float))
        return header, columns


class LogBuffer:
    """Preallocated per-step storage that :func:`taskdsl.sim.run.simulate` fills.

    With a compiled controller's ``manifest`` (task and level offsets into its flat output
    rows) the task values, bounds and slacks are stored as flat rows per step and split into
    ``task/NAME/...`` and ``slack/I`` at :meth:`finish`; that keeps the per-step cost to a
    few array copies. Without one, they are read from ``result.tasks`` / ``result.slacks``
    and the arrays are allocated at the first :meth:`record_controller` call.
    """

    def __init__(self, steps: int, n: int, meta: dict[str, Any], manifest: dict[str, Any] | None = None, output_layout=None):
        self.steps = steps
        self.rows = 0
        self.meta = meta
        z = lambda *shape: np.full((steps, *shape), math.nan)  # noqa: E731
        self.arrays: dict[str, np.ndarray] = {
            "t": z(),
            "q": z(n),
            "qdot": z(n),
            "q_v": z(n),
            "qdot_v": z(n),
            "qdot_v_lower": z(n),
            "qdot_v_upper": z(n),
            "tau": z(n),
            "tau_impedance": z(n),
            "wrench_measured": z(6),
            "wrench_estimate": z(6),
            "tool_position": z(3),
            "status": np.zeros(steps, dtype=np.int32),
        }
        self._layout = None
        if manifest is not None and "tasks" in manifest and "levels" in manifest and "rows" in manifest:
            rows = int(manifest["rows"])
            self._layout = (
                [(t["name"], int(t["offset"]), int(t["dim"])) for t in manifest["tasks"]],
                [(int(lv["offset"]), int(lv["dim"])) for lv in manifest["levels"]],
            )
            self._flat = {key: z(rows) for key in ("sigma", "sigma_lower", "sigma_upper", "slack")}
            self._level_status = np.zeros((steps, len(manifest["levels"])), dtype=np.int32)
            self.meta["task_names"] = [name for name, _, _ in self._layout[0]]
            self.meta["task_rows"] = {t["name"]: list(t.get("rows", ())) for t in manifest["tasks"]}
            self.meta["levels"] = len(manifest["levels"])
        else:
            self._level_status = None
        # A compiled controller's whole output row per step (one copy each), decoded at finish.
        self._output_layout = output_layout if self._layout is not None else None
        if self._output_layout is not None:
            self._raw_doubles = np.full((steps, output_layout.doubles), math.nan)
            # np.full, not np.zeros: the pages are mapped now, not as the loop writes rows.
            self._raw_ints = np.full((steps, output_layout.levels_alloc + 2), 0, dtype=np.intc)
        self._task_keys: list[tuple[str, np.ndarray, np.ndarray, np.ndarray]] = []
        self._slacks: list[np.ndarray] = []
        self._status: list[int] = []
        self._level_statuses: list[tuple[int, ...]] = []

    def _allocate(self, result) -> None:
        names = tuple(result.tasks)
        self.meta["task_names"] = list(names)
        self.meta["levels"] = len(result.slacks)
        for name in names:
            value = np.asarray(result.tasks[name][0], dtype=float).reshape(-1)
            arrays = []
            for part in ("value", "lower", "upper"):
                a = np.full((self.steps, value.size), math.nan)
                self.arrays[f"task/{name}/{part}"] = a
                arrays.append(a)
            self._task_keys.append((name, *arrays))
        for i, s in enumerate(result.slacks):
            a = np.full((self.steps, np.asarray(s).size), math.nan)
            self.arrays[f"slack/{i}"] = a
            self._slacks.append(a)
        self._level_status = np.zeros((self.steps, len(result.level_status)), dtype=np.int32)

    @property
    def raw(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The compiled controller's output rows ``(doubles, ints)`` to fill, or ``None``."""
        return (self._raw_doubles, self._raw_ints) if self._output_layout is not None else None

    def record_controller(self, k: int, result) -> None:
        """Store the controller's answer of step ``k`` (a ``StepResult``)."""
        if self._output_layout is not None:
            doubles, ints = result.raw
            self._raw_doubles[k] = doubles
            self._raw_ints[k] = ints
            return
        a = self.arrays
        a["qdot_v"][k] = result.qdot_v
        a["qdot_v_lower"][k] = result.joint_velocity_lower
        a["qdot_v_upper"][k] = result.joint_velocity_upper
        # Python ints and tuples go to lists: turning a small tuple into an array row costs
        # more than the controller's whole output copy; they become arrays in finish().
        self._status.append(result.status)
        self._level_statuses.append(result.level_status)
        if self._layout is not None:
            flat = self._flat
            flat["sigma"][k] = result.sigma
            flat["sigma_lower"][k] = result.sigma_lower
            flat["sigma_upper"][k] = result.sigma_upper
            flat["slack"][k] = result.slack
            return
        if self._level_status is None:
            self._allocate(result)
        tasks = result.tasks
        for name, value, lower, upper in self._task_keys:
            v, lo, hi = tasks[name]
            value[k] = v
            lower[k] = lo
            upper[k] = hi
        for store, s in zip(self._slacks, result.slacks):
            store[k] = s

    def _decode_raw(self, rows: int) -> None:
        layout, doubles, ints = self._output_layout, self._raw_doubles[:rows], self._raw_ints[:rows]

        def field(name: str) -> np.ndarray:
            start, stop = layout.slices[name]
            return doubles[:, start:stop]

        a = self.arrays
        a["qdot_v"][:rows] = field("qdot_v")
        a["qdot_v_lower"][:rows] = field("qdot_lower")
        a["qdot_v_upper"][:rows] = field("qdot_upper")
        for key in ("sigma", "sigma_lower", "sigma_upper", "slack"):
            self._flat[key][:rows] = field(key)
        self._status = ints[:, layout.levels_alloc].tolist()
        self._level_statuses = [tuple(row) for row in ints[:, : layout.levels]]

    def finish(self, rows: int, *, completed: bool, error: str | None = None) -> SimLog:
        """The log of the first ``rows`` steps, with ``completed`` / ``error`` in the metadata."""
        self.meta["completed"] = completed
        self.meta["error"] = error
        if self._output_layout is not None:
            self._decode_raw(rows)
        arrays = {k: v[:rows].copy() for k, v in self.arrays.items()}
        arrays["status"][: len(self._status[:rows])] = self._status[:rows]
        if self._level_status is not None:
            recorded = self._level_statuses[:rows]
            if recorded:
                self._level_status[: len(recorded)] = recorded
            arrays["level_status"] = self._level_status[:rows].copy()
        if self._layout is not None:
            tasks, levels = self._layout
            flat = self._flat
            for name, offset, dim in tasks:
                cols = slice(offset, offset + dim)
                arrays[f"task/{name}/value"] = flat["sigma"][:rows, cols].copy()
                arrays[f"task/{name}/lower"] = flat["sigma_lower"][:rows, cols].copy()
                arrays[f"task/{name}/upper"] = flat["sigma_upper"][:rows, cols].copy()
            for i, (offset, dim) in enumerate(levels):
                arrays[f"slack/{i}"] = flat["slack"][:rows, offset : offset + dim].copy()
        return SimLog(arrays, self.meta)
