"""Choose MuJoCo's OpenGL backend before MuJoCo or dm_control is imported: headless by default.

dm_control tries GLFW first, which on a machine without a display prints "The DISPLAY environment
variable is missing" on every import. When ``MUJOCO_GL`` is unset and there is no display, this
picks EGL (headless, as installed with Mesa), then OSMesa, and otherwise turns rendering off, so
that nothing is printed and nothing needs a display. A ``MUJOCO_GL`` the user set is never changed.
"""

from __future__ import annotations

import ctypes.util
import os


def choose_gl_backend(environ=None) -> str | None:
    """Set ``MUJOCO_GL`` (and ``PYOPENGL_PLATFORM``) in ``environ`` (default ``os.environ``) when it
    is unset and no display is available; returns the backend now in force (None: dm_control's
    own choice, with a display)."""
    env = os.environ if environ is None else environ
    if env.get("MUJOCO_GL"):
        return env["MUJOCO_GL"]
    if env.get("DISPLAY") or env.get("WAYLAND_DISPLAY"):
        return None
    for backend, library in (("egl", "EGL"), ("osmesa", "OSMesa")):
        if ctypes.util.find_library(library):
            env["MUJOCO_GL"] = backend
            env.setdefault("PYOPENGL_PLATFORM", backend)
            return backend
    env["MUJOCO_GL"] = "disable"  # no renderer: rendering raises, figures fall back to plots
    return "disable"
