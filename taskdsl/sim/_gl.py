"""Pick MuJoCo's OpenGL back end before ``mujoco`` is first imported.

MuJoCo reads ``MUJOCO_GL`` once, when ``mujoco`` is imported, to choose how offscreen
rendering gets a GL context. Without a display its default (GLFW) cannot create one, so on a
headless machine this module sets ``MUJOCO_GL=egl`` (CPU rendering through Mesa works with
it) unless the user already chose a back end. Every module of :mod:`taskdsl.sim` that
imports ``mujoco`` imports this one first; :func:`taskdsl.sim.video.renderer` repairs the
choice if ``mujoco`` was imported by someone else earlier.
"""

from __future__ import annotations

import os
import sys


def has_display() -> bool:
    """Whether a window system is reachable (X11 or Wayland on Linux; always elsewhere)."""
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def choose_backend() -> None:
    """Set ``MUJOCO_GL`` for headless machines if nobody has set it and mujoco is not loaded."""
    if "mujoco" in sys.modules or os.environ.get("MUJOCO_GL"):
        return
    if not has_display():
        os.environ["MUJOCO_GL"] = "egl"


choose_backend()
