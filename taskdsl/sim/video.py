"""Offscreen MP4 rendering and MuJoCo's interactive viewer.

Rendering runs headless on the CPU through EGL (or OSMesa) with MuJoCo's classic
``mujoco.Renderer``; :mod:`taskdsl.sim._gl` sets ``MUJOCO_GL`` before ``mujoco`` is imported.
If something imported ``mujoco`` earlier with the default back end on a machine without a
display, :func:`make_renderer` switches the renderer's GL context class to EGL (or OSMesa)
before creating it, which works as long as no GLFW context was attempted yet.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

import mujoco  # noqa: E402  (after _gl)

from taskdsl.errors import SimulationError
from taskdsl.sim import _gl

#: Frames per second of the MP4 and its size in pixels (multiples of 16 for H.264). Kept
#: small: rendering on the CPU (llvmpipe) costs some 20-70 ms per frame at this size.
FPS = 30
WIDTH, HEIGHT = 640, 368
CAMERA = "overview"


def _headless_context_class():
    """An EGL or OSMesa GL context class, whichever loads (``None`` if neither does)."""
    preferred = os.environ.get("MUJOCO_GL", "").lower()
    order = ("osmesa", "egl") if preferred == "osmesa" else ("egl", "osmesa")
    for backend in order:
        try:
            if backend == "egl":
                from mujoco.egl import GLContext
            else:
                from mujoco.osmesa import GLContext
        except (ImportError, OSError, RuntimeError):
            continue
        return GLContext
    return None


def make_renderer(model: mujoco.MjModel, height: int = HEIGHT, width: int = WIDTH) -> mujoco.Renderer:
    """A ``mujoco.Renderer`` that works without a display.

    Raises:
        SimulationError: no GL back end can render here; the message says what to install.
    """
    from mujoco.rendering.classic import gl_context

    current = getattr(gl_context, "GLContext", None)
    if not _gl.has_display() and current is not None and current.__module__.startswith("mujoco.glfw"):
        headless = _headless_context_class()
        if headless is not None:
            gl_context.GLContext = headless
    try:
        return mujoco.Renderer(model, height, width)
    except (mujoco.FatalError, ImportError, RuntimeError, ValueError) as exc:
        raise SimulationError(
            f"cannot render offscreen ({exc}); on Debian/Ubuntu install the packages "
            "libegl1 libegl-mesa0 libgl1-mesa-dri libosmesa6 and set MUJOCO_GL=egl (or osmesa)"
        ) from exc


class VideoRecorder:
    """Streams frames of a running simulation into an MP4 file.

    Args:
        scene: the compiled :class:`~taskdsl.sim.scene.Scene`.
        path: the MP4 file to write (its folder is created).
        fps: frames per second of simulated time.
        camera: a camera of ``sim/scene.xml`` (``overview`` or ``side``).
    """

    def __init__(self, scene, path: str | Path, *, fps: int = FPS, camera: str = CAMERA):
        import imageio.v2 as imageio  # heavy; only needed for video

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.fps = fps
        self.camera = camera
        self._renderer: mujoco.Renderer | None = make_renderer(scene.model)
        self._options = mujoco.MjvOption()
        self._next = 0.0
        self.frames = 0
        self._writer: Any = None  # an imageio Writer while the file is open
        try:
            self._writer = imageio.get_writer(
                str(self.path), fps=fps, codec="libx264", quality=7, macro_block_size=16, ffmpeg_log_level="error"
            )
        except (ImportError, OSError, RuntimeError, ValueError) as exc:
            self._renderer.close()
            self._renderer = None
            raise SimulationError(f"cannot write {self.path} ({exc}); pip install imageio imageio-ffmpeg") from exc

    def capture(self, data: mujoco.MjData, t: float) -> None:
        """Add a frame if ``t`` (simulated seconds) reached the next frame time."""
        if t + 1e-12 < self._next:
            return
        self._next += 1.0 / self.fps
        if self._renderer is None or self._writer is None:
            raise SimulationError(f"{self.path}: the recorder is closed")
        self._renderer.update_scene(data, camera=self.camera, scene_option=self._options)
        self._writer.append_data(self._renderer.render())
        self.frames += 1

    def close(self) -> None:
        """Finish the file (safe to call twice)."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class ViewerSession:
    """MuJoCo's passive interactive viewer on a running simulation, paced to real time.

    Raises:
        SimulationError: there is no display to open a window on.
    """

    def __init__(self, arm):
        if not _gl.has_display():
            raise SimulationError(
                "--viewer needs a display (neither DISPLAY nor WAYLAND_DISPLAY is set); "
                "use --video to render an MP4 headless instead"
            )
        import mujoco.viewer

        try:
            self._viewer = mujoco.viewer.launch_passive(arm.model, arm.data)
        except (RuntimeError, mujoco.FatalError) as exc:
            raise SimulationError(f"cannot open MuJoCo's viewer: {exc}") from exc
        self._last = -1.0

    def sync(self, t: float, wall_start: float) -> None:
        """Redraw (about 60 Hz of simulated time) and wait so that the run keeps real time."""
        if self._viewer is None or t - self._last < 1.0 / 60.0:
            return
        self._last = t
        if not self._viewer.is_running():  # the user closed the window: keep simulating
            self._viewer = None
            return
        self._viewer.sync()
        ahead = t - (time.perf_counter() - wall_start)
        if ahead > 0:
            time.sleep(ahead)

    def close(self) -> None:
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
