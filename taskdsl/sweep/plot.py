"""The sweep's summary figure: each metric against the swept key, or a heatmap for two keys."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np


def _number(value: Any) -> float | None:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    return None


def summary_figure(
    path: Path, rows: list[dict[str, Any]], keys: list[str], task_names: list[str], metric: str | None = None
) -> Path:
    """Write the figure: with two numeric keys a heatmap of ``metric`` (mean over seeds; default:
    the first task's final error); otherwise per task the final error, then the broken-limit
    count and the jerk, against the first numeric key (the run index without one). Failed runs
    are drawn as red crosses at their partial-log values."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    numeric_keys = [k for k in keys if rows and all(_number(r.get(k)) is not None for r in rows)]
    metric = metric or (f"{task_names[0]}.final_error" if task_names else "jerk")
    if len(numeric_keys) >= 2 and len({r.get(numeric_keys[0]) for r in rows}) * len(
        {r.get(numeric_keys[1]) for r in rows}
    ) <= len(rows):
        fig = Figure(figsize=(6.5, 5.0), layout="constrained")
        FigureCanvasAgg(fig)
        ax = fig.subplots()
        kx, ky = numeric_keys[:2]
        xs = sorted({float(r[kx]) for r in rows})
        ys = sorted({float(r[ky]) for r in rows})
        grid = np.full((len(ys), len(xs)), np.nan)
        for j, y in enumerate(ys):
            for i, x in enumerate(xs):
                cell = [float(r.get(metric, math.nan)) for r in rows if float(r[kx]) == x and float(r[ky]) == y]
                if cell:
                    grid[j, i] = float(np.nanmean(cell)) if np.isfinite(cell).any() else np.nan
        image = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
        for j, y in enumerate(ys):
            for i, x in enumerate(xs):
                bad = sum(1 for r in rows if float(r[kx]) == x and float(r[ky]) == y and r.get("status") != "ok")
                if bad:  # a failed run's value comes from its partial log: say so on the cell
                    ax.text(i, j, f"{bad} failed", ha="center", va="center", color="tab:red", fontsize=8)
        ax.set_xticks(range(len(xs)), [f"{x:.3g}" for x in xs])
        ax.set_yticks(range(len(ys)), [f"{y:.3g}" for y in ys])
        ax.set_xlabel(kx)
        ax.set_ylabel(ky)
        fig.colorbar(image, ax=ax, label=metric)
        ax.set_title(f"{metric} (mean over seeds; blank: no value)", fontsize=10)
    else:
        metrics = [f"{t}.final_error" for t in task_names] + ["violations", "jerk"]
        fig = Figure(figsize=(7.0, 1.9 * len(metrics) + 0.6), layout="constrained")
        FigureCanvasAgg(fig)
        axes = fig.subplots(len(metrics), 1, sharex=True, squeeze=False)[:, 0]
        xkey = numeric_keys[0] if numeric_keys else None
        xvalues = np.array([float(r[xkey]) if xkey else float(r["run"]) for r in rows])
        ok = np.array([r.get("status") == "ok" for r in rows], dtype=bool)
        for ax, name in zip(axes, metrics, strict=True):
            yvalues = np.array([float(r.get(name, math.nan)) for r in rows])
            ax.plot(xvalues[ok], yvalues[ok], "o", ms=4, color="tab:blue", label="ok")
            if (~ok).any():
                ax.plot(xvalues[~ok], yvalues[~ok], "x", ms=6, color="tab:red", label="failed / error")
                ax.legend(fontsize=7)
            ax.set_ylabel(name, fontsize=8)
            ax.grid(True, alpha=0.3)
        axes[-1].set_xlabel(xkey or "run")
        fig.suptitle(f"{len(rows)} runs", fontsize=10)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90, format="png")
    return path
