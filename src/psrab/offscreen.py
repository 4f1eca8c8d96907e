"""Offscreen OpenGL for MuJoCo's renderer on machines without a display.

MuJoCo picks its OpenGL backend from ``MUJOCO_GL`` once, when ``mujoco`` is imported (and PyOpenGL from
``PYOPENGL_PLATFORM``); its default on Linux, GLFW, needs a display. :func:`choose_offscreen_backend` runs before
psrab imports ``mujoco``: on Linux without ``DISPLAY`` or ``WAYLAND_DISPLAY`` and with ``MUJOCO_GL`` unset it
sets both to EGL when ``libEGL`` is installed, else to OSMesa when ``libOSMesa`` is, as robot-learning libraries
do. A choice the user made (``MUJOCO_GL`` set) is never changed.
"""

from __future__ import annotations

import ctypes.util
import os
import platform

BACKEND_LIBRARIES = (("egl", "EGL"), ("osmesa", "OSMesa"))
"""Offscreen backends in order of preference: (MUJOCO_GL value, the shared library it needs)."""
INSTALL_HINT = "install EGL (Debian: libegl1) or OSMesa (libosmesa6) and set MUJOCO_GL=egl or MUJOCO_GL=osmesa"
"""What to do when no offscreen backend works."""


def choose_offscreen_backend() -> str | None:
    """Set ``MUJOCO_GL`` and ``PYOPENGL_PLATFORM`` to an offscreen backend where there is no display and the user
    chose none; return the backend set (None: nothing changed)."""
    if platform.system() != "Linux" or os.environ.get("MUJOCO_GL"):
        return None
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return None
    for backend, library in BACKEND_LIBRARIES:
        if ctypes.util.find_library(library):
            os.environ["MUJOCO_GL"] = backend
            os.environ.setdefault("PYOPENGL_PLATFORM", backend)
            return backend
    return None
