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

``meta`` (JSON) holds the names, the limits, the rates and whether the run completed; a
run stopped early (unstable, interrupted with Ctrl-C, a controller that raised) has
``completed: false``, ``partial: true``, ``stopped_at`` (the time of its last row, s) and
``error``; one stopped by Ctrl-C also ``interrupted: true``.

Writing is crash-safe and streamed: :class:`LogFile` appends each chunk of rows to
temporary files in the output folder (``.log.npz.<pid>.parts/``, ``.log.csv.<pid>.tmp``)
and renames the finished files over ``log.npz`` / ``log.csv`` only when the run ends, so a
killed process leaves the previous log whole (and its temporary files, named after its
pid), never a truncated one. The npz members are stored uncompressed, so a long log is
read back memory-mapped (:meth:`SimLog.load` with ``mmap=True``) instead of into memory.
The wrench rows are ``fx, fy, fz, tx, ty, tz``; ``wrench_measured`` is zero without
contact; both wrench arrays are NaN when the scene has no tool frame.
"""

from __future__ import annotations

import contextlib
import json
import math
import mmap
import os
import shutil
import struct
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from taskdsl.runtime.controller import OutputLayout

LOG_NPZ = "log.npz"
LOG_CSV = "log.csv"
WRENCH_ROWS = ("fx", "fy", "fz", "tx", "ty", "tz")

# Per-step arrays over joints (their CSV columns are named after the joints).
JOINT_KEYS = ("q", "qdot", "q_v", "qdot_v", "qdot_v_lower", "qdot_v_upper", "tau", "tau_impedance")

#: Rows held in memory while a run streams its log to disk (about 2 MB for the LWR specs).
WINDOW_STEPS = 2048
#: Largest log kept in memory when no output folder is given (longer runs need one).
IN_MEMORY_LOG_BYTES = 1 << 30
#: Bytes of one CSV cell at most: ``%.9g`` (up to 16 characters) and its separator.
CSV_CELL_BYTES = 17


@contextlib.contextmanager
def replaced_atomically(final: Path, suffix: str = ".tmp") -> Iterator[Path]:
    """A temporary path beside ``final`` to write to; renamed over ``final`` on success.

    A process killed mid-write leaves ``final`` as it was (and ``.NAME.<pid><suffix>``);
    an exception removes the temporary file. ``suffix`` keeps a writer that picks its
    format from the extension (imageio, matplotlib) happy.
    """
    tmp = final.with_name(f".{final.name}.{os.getpid()}{suffix}")
    try:
        yield tmp
        os.replace(tmp, final)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


@dataclass
class SimLog:
    """Arrays of a simulation run (first axis: control step) plus JSON-able metadata.

    Attributes:
        arrays: key -> array, see the module docstring for the keys.
        meta: ``spec``, ``joint_names``, ``task_names``, ``levels``, ``rate`` (Hz),
            ``timestep`` (s), ``duration`` (s, requested), ``stiffness`` (Nm/rad), ``limits``
            (``position_lower/upper``, ``velocity``, ``acceleration``, ``torque`` lists, and the
            motors' ``motor_torque``), ``completed`` (bool), ``partial`` (bool),
            ``stopped_at`` (s or None), ``interrupted`` (bool), ``error`` (str or None).
    """

    arrays: dict[str, np.ndarray]
    meta: dict[str, Any] = field(default_factory=dict)
    #: The file mapping the arrays live in, for a log loaded with ``mmap=True``.
    mapping: mmap.mmap | None = field(default=None, repr=False, compare=False)

    def __len__(self) -> int:
        return int(self.arrays["t"].shape[0])

    def __getitem__(self, key: str) -> np.ndarray:
        return self.arrays[key]

    @property
    def t(self) -> np.ndarray:
        """Time of each row, s."""
        return self.arrays["t"]

    @property
    def qdot_prev(self) -> np.ndarray:
        """The controller's previous command at each row (zero at the first, as after a reset):
        the ``qdot_prev`` input of the step that produced the row."""
        qdot_v = self.arrays["qdot_v"]
        return np.vstack([np.zeros((1, qdot_v.shape[1])), qdot_v[:-1]])

    @property
    def task_names(self) -> tuple[str, ...]:
        return tuple(self.meta.get("task_names", ()))

    @property
    def partial(self) -> bool:
        """The run stopped before its duration (see ``meta['error']``)."""
        return bool(self.meta.get("partial"))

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

    def release_pages(self) -> None:
        """Drop the pages of a memory-mapped log read so far from this process's resident
        memory (they stay in the file, and in the page cache); nothing for a log in memory.
        A pass over a long log calls this between blocks of rows to stay flat."""
        if self.mapping is not None and hasattr(mmap, "MADV_DONTNEED"):
            self.mapping.madvise(mmap.MADV_DONTNEED)

    def truncated(self, rows: int) -> SimLog:
        """The first ``rows`` rows (what an interrupted run got to)."""
        return SimLog({k: v[:rows] for k, v in self.arrays.items()}, dict(self.meta), self.mapping)

    # --- files ----------------------------------------------------------------------------

    def save(self, out_dir: str | Path) -> tuple[Path, Path]:
        """Write ``log.npz`` and ``log.csv`` into ``out_dir`` (created if needed), each
        through a temporary file renamed at the end (see :class:`LogFile`).

        Returns:
            The paths of the npz and the CSV file.
        """
        writer = LogFile(out_dir)
        try:
            writer.append(self.arrays, self.meta)
            return writer.commit(self.meta)
        finally:
            writer.discard()

    @classmethod
    def load(cls, path: str | Path, *, mmap: bool = False) -> SimLog:
        """Read a ``log.npz`` written by :meth:`save` (``path`` may be its folder).

        Args:
            mmap: map the (uncompressed) arrays read-only instead of reading them: a long
                log then costs no memory until its rows are touched.
        """
        p = Path(path)
        if p.is_dir():
            p = p / LOG_NPZ
        if mmap:
            mapped = _mapped_npz(p)
            if mapped is not None:
                arrays, mapping = mapped
                meta = json.loads(str(arrays.pop("__meta__")))
                return cls(arrays, meta, mapping)
        with np.load(p, allow_pickle=False) as data:
            meta = json.loads(str(data["__meta__"]))
            arrays = {k: data[k] for k in data.files if k != "__meta__"}
        return cls(arrays, meta)


def _mapped_npz(path: Path) -> tuple[dict[str, np.ndarray], mmap.mmap] | None:
    """The members of an uncompressed npz as read-only arrays in one mapping of the file,
    and the mapping; ``None`` if a member is compressed."""
    out: dict[str, np.ndarray] = {}
    with zipfile.ZipFile(path) as archive, open(path, "rb") as f:
        mapping = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
        for info in archive.infolist():
            if info.compress_type != zipfile.ZIP_STORED or not info.filename.endswith(".npy"):
                return None
            # The local header's name and extra field lengths (they can differ from the
            # central directory's) say where the member's bytes start.
            f.seek(info.header_offset)
            name_len, extra_len = struct.unpack("<26xHH", f.read(30))
            f.seek(info.header_offset + 30 + name_len + extra_len)
            version = np.lib.format.read_magic(f)
            read_header = (
                np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
            )
            shape, fortran, dtype = read_header(f)
            key = info.filename[: -len(".npy")]
            if dtype.hasobject:
                return None
            flat = np.frombuffer(mapping, dtype=dtype, count=math.prod(shape), offset=f.tell())
            out[key] = flat.reshape(shape, order="F" if fortran else "C")
    return out, mapping


def csv_columns(arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> tuple[list[str], list[np.ndarray]]:
    """The CSV header names and the float columns (one 2-D block per array) of ``arrays``."""
    joints = list(meta.get("joint_names", ()))
    task_rows = meta.get("task_rows", {})
    header: list[str] = []
    columns: list[np.ndarray] = []
    for key, array in arrays.items():
        value = array.reshape(array.shape[0], -1)
        if value.shape[1] == 1 and array.ndim == 1:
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


def log_bytes(row_shapes: dict[str, tuple[tuple[int, ...], np.dtype]], rows: int) -> tuple[int, int]:
    """Bytes of ``rows`` log rows in memory (and in log.npz), and at most in log.csv."""
    per_row = sum(math.prod(shape) * np.dtype(dtype).itemsize for shape, dtype in row_shapes.values())
    cells = sum(math.prod(shape) for shape, _ in row_shapes.values())
    return per_row * rows, cells * CSV_CELL_BYTES * rows


class LogFile:
    """``log.npz`` and ``log.csv`` in ``out_dir``, written a chunk of rows at a time.

    Rows go to temporary files (each array's raw bytes to its own file in
    ``.log.npz.<pid>.parts/``, the CSV to ``.log.csv.<pid>.tmp``); :meth:`commit` assembles
    the npz (stored, not compressed) and renames both over the final names. Until then the
    folder's previous log is untouched; :meth:`discard` removes the temporary files.
    """

    def __init__(self, out_dir: str | Path):
        self.out = Path(out_dir)
        self.out.mkdir(parents=True, exist_ok=True)
        pid = os.getpid()
        self._parts = self.out / f".{LOG_NPZ}.{pid}.parts"
        self._csv_tmp = self.out / f".{LOG_CSV}.{pid}.tmp"
        self._npz_tmp = self.out / f".{LOG_NPZ}.{pid}.tmp"
        self._keys: list[str] | None = None
        self._row_shapes: dict[str, tuple[tuple[int, ...], np.dtype]] = {}
        self._files: dict[str, Any] = {}
        self._csv: Any = None
        self.rows = 0

    def append(self, arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> None:
        """Append the rows of ``arrays`` (the same keys and row shapes at every call)."""
        if self._keys is None:
            self._open(arrays, meta)
        elif list(arrays) != self._keys:
            raise ValueError(f"log chunk keys changed: {list(arrays)} after {self._keys}")
        rows = int(arrays["t"].shape[0])
        for key, array in arrays.items():
            if array.shape[1:] != self._row_shapes[key][0] or array.dtype != self._row_shapes[key][1]:
                raise ValueError(
                    f"log chunk '{key}' has rows {array.shape[1:]} {array.dtype}, the log {self._row_shapes[key]}"
                )
            self._files[key].write(np.ascontiguousarray(array).tobytes())
        if rows:
            _, columns = csv_columns(arrays, meta)
            np.savetxt(self._csv, np.column_stack(columns), delimiter=",", fmt="%.9g")
        self.rows += rows

    def _open(self, arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> None:
        self._keys = list(arrays)
        self._parts.mkdir(exist_ok=True)
        for i, (key, array) in enumerate(arrays.items()):
            self._row_shapes[key] = (array.shape[1:], array.dtype)
            self._files[key] = open(self._parts / f"{i:04d}.bin", "wb")
        header, _ = csv_columns(arrays, meta)
        self._csv = open(self._csv_tmp, "w")
        # Comments off: a spreadsheet reads the first line as the header.
        self._csv.write(",".join(header) + "\n")

    def _close_files(self) -> None:
        for f in self._files.values():
            f.close()
        if self._csv is not None:
            self._csv.close()

    def commit(self, meta: dict[str, Any]) -> tuple[Path, Path]:
        """Finish both files with ``meta`` and rename them over ``log.npz`` and ``log.csv``."""
        if self._keys is None:
            raise ValueError("no rows were appended to the log")
        self._close_files()
        with zipfile.ZipFile(self._npz_tmp, "w", compression=zipfile.ZIP_STORED, allowZip64=True) as archive:
            with archive.open("__meta__.npy", "w") as member:
                np.lib.format.write_array(member, np.array(json.dumps(meta)), allow_pickle=False)
            for i, key in enumerate(self._keys):
                shape, dtype = self._row_shapes[key]
                part = self._parts / f"{i:04d}.bin"
                size = part.stat().st_size
                header = {
                    "descr": np.lib.format.dtype_to_descr(dtype),
                    "fortran_order": False,
                    "shape": (self.rows, *shape),
                }
                with (
                    archive.open(f"{key}.npy", "w", force_zip64=size > (1 << 31) - 4096) as member,
                    open(part, "rb") as body,
                ):
                    np.lib.format.write_array_header_1_0(member, header)
                    shutil.copyfileobj(body, member, 1 << 20)
        npz, csv = self.out / LOG_NPZ, self.out / LOG_CSV
        # The CSV first: the npz is the log's primary copy, and what a reader opens.
        os.replace(self._csv_tmp, csv)
        os.replace(self._npz_tmp, npz)
        return npz, csv

    def discard(self) -> None:
        """Remove the temporary files (after :meth:`commit` or instead of it)."""
        self._close_files()
        shutil.rmtree(self._parts, ignore_errors=True)
        for tmp in (self._csv_tmp, self._npz_tmp):
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()


class MemoryLog:
    """The whole log in memory: arrays of ``steps`` rows, filled a chunk at a time.

    :meth:`reserve` allocates (and maps, with ``np.full``) the arrays before the run, so
    the process does not grow while it runs.
    """

    def __init__(self, steps: int):
        self.steps = steps
        self.rows = 0
        self.arrays: dict[str, np.ndarray] = {}
        self._keys: list[str] | None = None

    def reserve(self, row_shapes: dict[str, tuple[tuple[int, ...], np.dtype]]) -> None:
        """Allocate the arrays of ``key -> (row shape, dtype)`` not allocated yet."""
        for key, (shape, dtype) in row_shapes.items():
            if key not in self.arrays:
                fill = 0 if np.issubdtype(dtype, np.integer) else math.nan
                self.arrays[key] = np.full((self.steps, *shape), fill, dtype=dtype)

    def append(self, arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> None:
        if self._keys is None:
            self._keys = list(arrays)
            self.reserve({k: (v.shape[1:], v.dtype) for k, v in arrays.items()})
        rows = int(arrays["t"].shape[0])
        for key, array in arrays.items():
            self.arrays[key][self.rows : self.rows + rows] = array
        self.rows += rows

    def log(self, meta: dict[str, Any]) -> SimLog:
        keys = self._keys if self._keys is not None else list(self.arrays)
        return SimLog({k: self.arrays[k][: self.rows] for k in keys}, meta)


class LogWindow:
    """The per-step storage of :data:`WINDOW_STEPS` rows that :func:`taskdsl.sim.run.simulate`
    fills: rows ``origin .. origin + capacity - 1`` of the run.

    With a compiled controller's ``manifest`` (task and level offsets into its flat output
    rows) the task values, bounds and slacks are stored as flat rows per step and split into
    ``task/NAME/...`` and ``slack/I`` by :meth:`chunk`; that keeps the per-step cost to a
    few array copies. Without one, they are read from ``result.tasks`` / ``result.slacks``
    and the arrays are allocated at the first :meth:`record_controller` call.
    :meth:`advance` hands the window on to the next rows.
    """

    def __init__(
        self, capacity: int, n: int, meta: dict[str, Any], manifest: dict[str, Any] | None = None, output_layout=None
    ):
        self.capacity = capacity
        self.origin = 0
        self.meta = meta
        z = lambda *shape: np.full((capacity, *shape), math.nan)  # noqa: E731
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
            "status": np.zeros(capacity, dtype=np.int32),
        }
        self._layout: tuple[list[tuple[str, int, int]], list[tuple[int, int]]] | None = None
        self._level_status: np.ndarray | None = None
        if manifest is not None and "tasks" in manifest and "levels" in manifest and "rows" in manifest:
            rows = int(manifest["rows"])
            self._layout = (
                [(t["name"], int(t["offset"]), int(t["dim"])) for t in manifest["tasks"]],
                [(int(lv["offset"]), int(lv["dim"])) for lv in manifest["levels"]],
            )
            self._flat = {key: z(rows) for key in ("sigma", "sigma_lower", "sigma_upper", "slack")}
            self._level_status = np.zeros((capacity, len(manifest["levels"])), dtype=np.int32)
            self.meta["task_names"] = [name for name, _, _ in self._layout[0]]
            self.meta["task_rows"] = {t["name"]: list(t.get("rows", ())) for t in manifest["tasks"]}
            self.meta["levels"] = len(manifest["levels"])
        # A compiled controller's whole output row per step (one copy each), decoded per chunk.
        self._output_layout: OutputLayout | None = output_layout if self._layout is not None else None
        if self._output_layout is not None:
            self._raw_doubles = np.full((capacity, output_layout.doubles), math.nan)
            self._raw_ints = np.full((capacity, output_layout.ints), 0, dtype=np.intc)
        self._task_keys: list[tuple[str, np.ndarray, np.ndarray, np.ndarray]] = []
        self._slacks: list[np.ndarray] = []
        self._status: list[int] = []
        self._level_statuses: list[tuple[int, ...]] = []

    @property
    def complete(self) -> bool:
        """Every key of the log is known (else tasks are added at the first answer)."""
        return self._level_status is not None

    def row_shapes(self) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
        """Key -> (shape of one row, dtype) of the keys known so far."""
        shapes = {k: (v.shape[1:], v.dtype) for k, v in self.arrays.items()}
        if self._level_status is not None:
            shapes["level_status"] = (self._level_status.shape[1:], self._level_status.dtype)
        if self._layout is not None:
            for name, _, dim in self._layout[0]:
                for part in ("value", "lower", "upper"):
                    shapes[f"task/{name}/{part}"] = ((dim,), np.dtype(float))
            for i, (_, dim) in enumerate(self._layout[1]):
                shapes[f"slack/{i}"] = ((dim,), np.dtype(float))
        return shapes

    def _allocate(self, result) -> None:
        names = tuple(result.tasks)
        self.meta["task_names"] = list(names)
        self.meta["levels"] = len(result.slacks)
        for name in names:
            value = np.asarray(result.tasks[name][0], dtype=float).reshape(-1)
            arrays = []
            for part in ("value", "lower", "upper"):
                a = np.full((self.capacity, value.size), math.nan)
                self.arrays[f"task/{name}/{part}"] = a
                arrays.append(a)
            self._task_keys.append((name, *arrays))
        for i, s in enumerate(result.slacks):
            a = np.full((self.capacity, np.asarray(s).size), math.nan)
            self.arrays[f"slack/{i}"] = a
            self._slacks.append(a)
        self._level_status = np.zeros((self.capacity, len(result.level_status)), dtype=np.int32)

    @property
    def raw(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The compiled controller's output rows ``(doubles, ints)`` to fill, or ``None``."""
        return (self._raw_doubles, self._raw_ints) if self._output_layout is not None else None

    def record_controller(self, k: int, result) -> None:
        """Store the controller's answer of step ``k`` (a ``StepResult``; k counts from the
        start of the run)."""
        k -= self.origin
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
        # more than the controller's whole output copy; they become arrays in chunk().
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
        for store, s in zip(self._slacks, result.slacks, strict=False):
            store[k] = s

    def _decode_raw(self, layout: OutputLayout, rows: int) -> None:
        doubles, ints = self._raw_doubles[:rows], self._raw_ints[:rows]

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

    def chunk(self, rows: int) -> dict[str, np.ndarray]:
        """The window's first ``rows`` rows by log key (views into the window)."""
        if self._output_layout is not None:
            self._decode_raw(self._output_layout, rows)
        arrays = {k: v[:rows] for k, v in self.arrays.items()}
        arrays["status"][: len(self._status[:rows])] = self._status[:rows]
        if self._level_status is not None:
            recorded = self._level_statuses[:rows]
            if recorded:
                self._level_status[: len(recorded)] = recorded
            arrays["level_status"] = self._level_status[:rows]
        if self._layout is not None:
            tasks, levels = self._layout
            flat = self._flat
            for name, offset, dim in tasks:
                cols = slice(offset, offset + dim)
                arrays[f"task/{name}/value"] = flat["sigma"][:rows, cols]
                arrays[f"task/{name}/lower"] = flat["sigma_lower"][:rows, cols]
                arrays[f"task/{name}/upper"] = flat["sigma_upper"][:rows, cols]
            for i, (offset, dim) in enumerate(levels):
                arrays[f"slack/{i}"] = flat["slack"][:rows, offset : offset + dim]
        return arrays

    def advance(self, rows: int) -> None:
        """Start the window at row ``origin + rows``, every row cleared (NaN, status 0)."""
        self.origin += rows
        stores = [*self.arrays.values()]
        if self._layout is not None:
            stores += self._flat.values()
        if self._output_layout is not None:
            stores += [self._raw_doubles, self._raw_ints]
        if self._level_status is not None:
            stores.append(self._level_status)
        for a in stores:
            a.fill(0 if np.issubdtype(a.dtype, np.integer) else math.nan)
        self._status, self._level_statuses = [], []
