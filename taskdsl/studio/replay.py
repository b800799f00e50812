"""``taskdsl studio --replay OUT_DIR``: a finished simulation's log on a timeline.

The log (``log.npz``) gives the plots; the scene it ran in (``scene.xml``, written beside
the log) gives the 3D view, posed at the logged joint positions of the scrubbed time.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from taskdsl.errors import TaskdslError
from taskdsl.sim import SimLog
from taskdsl.studio.geoms import GeomPoses, scene_geometry
from taskdsl.tasks.base import UNBOUNDED

#: Points per plotted series sent to the page (the log is subsampled evenly to this).
MAX_POINTS = 2000


def _series(a: np.ndarray, rows: np.ndarray) -> list[list[float | None]]:
    """Columns of ``a[rows]`` as JSON lists (unbounded and non-finite values as null)."""
    picked = np.asarray(a[rows], dtype=float).reshape(len(rows), -1)
    return [[float(v) if math.isfinite(v) and abs(v) < UNBOUNDED else None for v in col] for col in picked.T]


class Replay:
    """A simulation folder loaded for scrubbing.

    Raises:
        TaskdslError: the folder holds no ``log.npz`` or ``scene.xml`` (a ``taskdsl sim`` output).
    """

    def __init__(self, out_dir: str | Path) -> None:
        folder = Path(out_dir)
        log_path, scene_path = folder / "log.npz", folder / "scene.xml"
        for path in (log_path, scene_path):
            if not path.is_file():
                raise TaskdslError(
                    f"{folder}: not a simulation output folder (no {path.name}); run `taskdsl sim` first"
                )
        self.folder = folder
        self.log = SimLog.load(log_path, mmap=True)
        try:
            self.model = mujoco.MjModel.from_xml_path(str(scene_path))
        except ValueError as exc:
            raise TaskdslError(f"{scene_path}: MuJoCo cannot load it: {exc}") from None
        self.data = mujoco.MjData(self.model)
        names = self.log.meta["joint_names"]
        self.qpos_adr = np.array([self.model.joint(name).qposadr[0] for name in names], dtype=int)
        self.poses = GeomPoses(self.model, self.data)

    def describe(self) -> dict[str, Any]:
        log, meta = self.log, self.log.meta
        rows = np.unique(np.linspace(0, len(log) - 1, min(len(log), MAX_POINTS)).astype(int))
        tasks = {}
        for name in log.task_names:
            value, lower, upper = log.task(name)
            tasks[name] = {"value": _series(value, rows), "lower": _series(lower, rows), "upper": _series(upper, rows)}
        return {
            "spec": meta.get("spec", ""),
            "folder": str(self.folder),
            "duration": float(log.t[-1]) if len(log) else 0.0,
            "joints": list(meta["joint_names"]),
            "tasks": [
                {"name": name, "rows": meta.get("task_rows", {}).get(name, []), "priority": None}
                for name in log.task_names
            ],
            "levels": [{"index": i} for i in range(int(meta.get("levels", 0)))],
            "geometry": scene_geometry(self.model),
            "series": {
                "t": [float(v) for v in log.t[rows]],
                "tasks": tasks,
                "slacks": [_series(log.slack(i), rows) for i in range(int(meta.get("levels", 0)))],
                "q": _series(log["q"], rows),
                "q_lower": meta["limits"]["position_lower"],
                "q_upper": meta["limits"]["position_upper"],
            },
            "partial": log.partial,
        }

    def frame(self, t: float) -> dict[str, Any]:
        """The scene posed at the log's row nearest ``t`` (clamped to the log)."""
        log = self.log
        k = int(np.clip(np.searchsorted(log.t, t), 0, len(log) - 1))
        self.data.qpos[self.qpos_adr] = log["q"][k]
        mujoco.mj_kinematics(self.model, self.data)
        return {"t": float(log.t[k]), "row": k, "poses": self.poses.poses(), "q": log["q"][k].tolist()}
