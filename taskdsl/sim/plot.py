"""PNG figures of a simulation log in the style of the paper's Fig. 4.

``tasks.png``: one panel per task, each row of the task value a solid line and its bounds
dotted lines of the same colour. ``joints.png``: the normalized joint positions
``q_norm = 2 (q_v - q_min) / (q_max - q_min) - 1`` in [-1, 1], the joint velocities
``qdot_v`` against their dotted limits, and the static joint torques ``K (q_v - q)`` against
theirs. ``wrench.png``: the measured contact force beside the controller's estimate.
:func:`plot_comparison` draws ``taskdsl compare``'s figure of several runs of one spec.

An open bound side (stored as +-1e30 by one-sided tasks, or inf) is not drawn, so each axis
scales to the data and the finite bounds. A long log is drawn as the minimum and maximum
of each of at most :data:`MAX_POINTS` / 2 buckets of rows (its peaks stay visible). Each
PNG is written to a temporary name and renamed.

Matplotlib is used through its object API on an Agg canvas, so no GUI back end is touched.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from taskdsl.sim.log import WRENCH_ROWS, SimLog, replaced_atomically
from taskdsl.sim.metrics import cumulative_jerk, open_sides, task_error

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


def _figure(rows: int, height_per_row: float = 2.2, columns: int = 1, width: float = 8.0, min_height: float = 2.5):
    """A figure on an Agg canvas and its axes, shape (rows, columns), sharing the time axis."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, max(min_height, height_per_row * rows)), layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.subplots(rows, columns, sharex=True, squeeze=False)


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
    by_bucket = padded.reshape(buckets, stride)
    starts = np.arange(buckets) * stride
    with np.errstate(invalid="ignore"):
        lows, highs = np.fmin.reduce(by_bucket, axis=1), np.fmax.reduce(by_bucket, axis=1)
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


def figures(log: SimLog) -> dict[str, Any]:
    """The figures of ``log`` by file name: ``tasks.png`` (when it has tasks),
    ``joints.png`` and ``wrench.png`` (when it has a tool frame); matplotlib ``Figure``s."""
    t = log.t
    joints = list(log.meta["joint_names"])
    out: dict[str, Any] = {}

    names = log.task_names
    if names:
        fig, grid = _figure(len(names))
        axes = grid[:, 0]
        for ax, name in zip(axes, names, strict=False):
            value, lower, upper = log.task(name)
            labels = list(log.meta.get("task_rows", {}).get(name, ()))
            if len(labels) != value.shape[1]:
                labels = joints if value.shape[1] == len(joints) else [str(i) for i in range(value.shape[1])]
            _bounded(ax, t, value, lower, upper, labels, f"task {name} (dotted: bounds)", "")
        axes[-1].set_xlabel("t [s]")
        fig.suptitle(f"{log.meta.get('spec', '')}: tasks", fontsize=11)
        out["tasks.png"] = fig

    fig, grid = _figure(3)
    axes = grid[:, 0]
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
        fig, grid = _figure(2)
        axes = grid[:, 0]
        for ax, (key, title) in zip(
            axes,
            (
                ("wrench_measured", "contact force measured at the tool"),
                ("wrench_estimate", "static estimate (J^T)^+ K (q_v - q)"),
            ),
            strict=False,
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


def plot_comparison(
    path: str | Path,
    logs: Mapping[str, SimLog],
    *,
    strategies: Sequence[str],
    task_names: Sequence[str],
    units: Mapping[str, str],
    title: str,
) -> Path:
    """Write ``taskdsl compare``'s figure: left, per task its error over time (one line per
    strategy) and the cumulative joint jerk; right, per strategy the joint velocities
    ``qdot_v`` against their limits.

    Args:
        path: the PNG to write (through a temporary file).
        logs: strategy -> its log, for the strategies that ran.
        strategies: every strategy compared, in table order (a strategy keeps its colour
            whether it ran or not).
        task_names: the tasks, one panel each.
        units: task -> the unit of its error ('' when its rows mix units).
        title: the figure's title.

    Returns:
        The path written.
    """
    ran = [s for s in strategies if s in logs]
    colors = {s: _COLORS[i % len(_COLORS)] for i, s in enumerate(strategies)}
    rows = max(len(task_names) + 1, len(ran), 1)
    fig, axes = _figure(rows, 2.1, columns=2, width=13.0, min_height=3.0)
    left, right = axes[:, 0], axes[:, 1]
    for ax, name in zip(left, task_names, strict=False):
        for s in ran:
            log = logs[s]
            if name in log.task_names:
                ax.plot(log.t, task_error(*log.task(name)), color=colors[s], lw=1.2, label=s)
        ax.set_title(f"task {name}: distance to [min, max]", fontsize=10, loc="left")
        ax.set_ylabel(units.get(name, ""))
        ax.grid(True, alpha=0.3)
        if ran:
            ax.legend(fontsize=7, loc="upper right")
    jerk_ax = left[len(task_names)]
    for s in ran:
        jerk_ax.plot(logs[s].t, cumulative_jerk(logs[s]), color=colors[s], lw=1.2, label=s)
    jerk_ax.set_title("integrated joint jerk: sum_i of the integral of |d^3 q_v,i/dt^3|", fontsize=10, loc="left")
    jerk_ax.set_ylabel("rad/s^2 (log)")
    if ran:
        jerk_ax.set_yscale("log")
    jerk_ax.grid(True, alpha=0.3)
    if ran:
        jerk_ax.legend(fontsize=7, loc="upper left")
    for ax in left[len(task_names) + 1 :]:
        ax.set_axis_off()
    for ax, s in zip(right, ran, strict=False):
        log = logs[s]
        joints = list(log.meta["joint_names"])
        limit = log.limit("velocity")
        for i, joint in enumerate(joints):
            color = _COLORS[i % len(_COLORS)]
            ax.plot(log.t, log["qdot_v"][:, i], color=color, lw=1.0, label=joint)
            for sign in (-1.0, 1.0):
                ax.axhline(sign * limit[i], color=color, lw=0.8, ls=":")
        ax.set_title(f"{s}: joint velocities qdot_v (dotted: limits)", fontsize=10, loc="left")
        ax.set_ylabel("rad/s")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=6, ncol=len(joints), loc="upper right")
    for ax in right[len(ran) :]:
        ax.set_axis_off()
    # The last panel in use of each column carries the time axis (sharex hides the others').
    for column, used in ((left, len(task_names) + 1), (right, max(len(ran), 1))):
        column[used - 1].set_xlabel("t [s]")
        column[used - 1].tick_params(labelbottom=True)
    fig.suptitle(title, fontsize=11)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    with replaced_atomically(out, ".tmp.png") as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    return out
