"""PNG figures of a simulation log in the style of the paper's Fig. 4.

``tasks.png``: one panel per task, each row of the task value a solid line and its bounds
dotted lines of the same colour. ``joints.png``: the normalized joint positions
``q_norm = 2 (q_v - q_min) / (q_max - q_min) - 1`` in [-1, 1], the joint velocities
``qdot_v`` against their dotted limits, and the static joint torques ``K (q_v - q)`` against
theirs. ``wrench.png``: the measured contact force beside the controller's estimate.

An open bound side (stored as +-1e30 by one-sided tasks, or inf) is not drawn, so each axis
scales to the data and the finite bounds. A long log is drawn as the minimum and maximum
of each of at most :data:`MAX_POINTS` / 2 buckets of rows (its peaks stay visible). Each
PNG is written to a temporary name and renamed.

Matplotlib is used through its object API on an Agg canvas, so no GUI back end is touched.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from taskdsl.sim.log import WRENCH_ROWS, SimLog, replaced_atomically
from taskdsl.sim.summary import open_sides

#: Points per curve at most; longer logs are drawn as a min/max envelope.
MAX_POINTS = 20000

_COLORS = (
    "tab:blue",
    "tab:orange",
    "tab:green",
    "tab:red",
    "tab:purple",
    "tab:brown",
    "tab:pink",
    "tab:gray",
    "tab:olive",
    "tab:cyan",
)


def _figure(rows: int, height_per_row: float = 2.2):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, max(2.5, height_per_row * rows)), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, 1, sharex=True, squeeze=False)[:, 0]
    return fig, axes


def envelope(t: np.ndarray, y: np.ndarray, max_points: int = MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)`` for one curve, or for more than ``max_points`` rows its minimum and
    maximum per bucket of rows (two points a bucket, at the bucket's start and middle)."""
    rows = len(t)
    if rows <= max_points:
        return t, y
    stride = math.ceil(rows / (max_points // 2))
    buckets = math.ceil(rows / stride)
    padded = np.full(buckets * stride, np.nan)
    padded[:rows] = y
    padded = padded.reshape(buckets, stride)
    starts = np.arange(buckets) * stride
    with np.errstate(invalid="ignore"):
        lows, highs = np.fmin.reduce(padded, axis=1), np.fmax.reduce(padded, axis=1)
    times = np.empty(2 * buckets)
    times[0::2] = t[starts]
    times[1::2] = t[np.minimum(starts + stride // 2, rows - 1)]
    values = np.empty(2 * buckets)
    values[0::2], values[1::2] = lows, highs
    return times, values


def _bounded(ax, t, value, lower, upper, labels, title, unit):
    for i in range(value.shape[1]):
        color = _COLORS[i % len(_COLORS)]
        ax.plot(*envelope(t, value[:, i]), color=color, lw=1.2, label=labels[i] if labels else None)
        for bound in (lower, upper):
            if bound is None:
                continue
            drawn = open_sides(bound[:, i])
            if np.any(np.isfinite(drawn)):
                ax.plot(*envelope(t, drawn), color=color, lw=1.0, ls=":")
    ax.set_title(title, fontsize=10, loc="left")
    ax.set_ylabel(unit)
    ax.grid(True, alpha=0.3)
    if labels and value.shape[1] > 1:
        ax.legend(fontsize=7, ncol=min(7, value.shape[1]), loc="upper right")


def figures(log: SimLog) -> dict[str, object]:
    """The figures of ``log`` by file name: ``tasks.png`` (when it has tasks),
    ``joints.png`` and ``wrench.png`` (when it has a tool frame); matplotlib ``Figure``s."""
    t = log.t
    joints = list(log.meta["joint_names"])
    out: dict[str, object] = {}

    names = log.task_names
    if names:
        fig, axes = _figure(len(names))
        for ax, name in zip(axes, names, strict=False):
            value, lower, upper = log.task(name)
            labels = list(log.meta.get("task_rows", {}).get(name, ()))
            if len(labels) != value.shape[1]:
                labels = joints if value.shape[1] == len(joints) else [str(i) for i in range(value.shape[1])]
            _bounded(ax, t, value, lower, upper, labels, f"task {name} (dotted: bounds)", "")
        axes[-1].set_xlabel("t [s]")
        fig.suptitle(f"{log.meta.get('spec', '')}: tasks", fontsize=11)
        out["tasks.png"] = fig

    fig, axes = _figure(3)
    lo, hi = log.limit("position_lower"), log.limit("position_upper")
    q_norm = 2.0 * (log["q_v"] - lo) / (hi - lo) - 1.0
    ones = np.ones_like(q_norm)
    _bounded(
        axes[0], t, q_norm, -ones, ones, joints, "normalized joint positions q_norm of q_v (dotted: limits)", "[-1, 1]"
    )
    vel = log.limit("velocity") * np.ones_like(log["qdot_v"])
    _bounded(axes[1], t, log["qdot_v"], -vel, vel, joints, "joint velocities qdot_v (dotted: limits)", "rad/s")
    tau = log.limit("torque") * np.ones_like(log["tau_impedance"])
    _bounded(
        axes[2], t, log["tau_impedance"], -tau, tau, joints, "static joint torques K (q_v - q) (dotted: limits)", "Nm"
    )
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(f"{log.meta.get('spec', '')}: joints", fontsize=11)
    out["joints.png"] = fig

    if log.meta.get("tool_frame"):
        fig, axes = _figure(2)
        for ax, (key, title) in zip(
            axes,
            (
                ("wrench_measured", "contact force measured at the tool"),
                ("wrench_estimate", "static estimate (J^T)^+ K (q_v - q)"),
            ), strict=False,
        ):
            _bounded(ax, t, log[key][:, :3], None, None, list(WRENCH_ROWS[:3]), f"{title}, world axes", "N")
        axes[-1].set_xlabel("t [s]")
        fig.suptitle(f"{log.meta.get('spec', '')}: contact force (frame {log.meta['tool_frame']})", fontsize=11)
        out["wrench.png"] = fig
    return out


def plot_log(log: SimLog, out_dir: str | Path) -> list[Path]:
    """Write ``tasks.png``, ``joints.png`` and ``wrench.png`` into ``out_dir`` (see :func:`figures`).

    Returns:
        The paths written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, fig in figures(log).items():
        with replaced_atomically(out / name, ".tmp.png") as tmp:
            fig.savefig(tmp, dpi=110, format="png")
        written.append(out / name)
    return written
