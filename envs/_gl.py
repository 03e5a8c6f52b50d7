"""Choose a headless OpenGL backend for MuJoCo's offscreen renderer.

When ``MUJOCO_GL`` is unset and there is no display, use EGL if its library is
present, else OSMesa. A user's explicit ``MUJOCO_GL`` is always respected. If
MuJoCo was imported before ``envs`` (so it fell back to GLFW, which needs a
display), its renderer's context class is switched to the chosen backend.
"""

from __future__ import annotations

import ctypes.util
import importlib
import os
import sys

INSTALL_HINT = (
    "Offscreen rendering needs EGL or OSMesa. Install one (Debian/Ubuntu: "
    "`apt-get install libegl1 libgl1-mesa-dri` for MUJOCO_GL=egl, or "
    "`apt-get install libosmesa6` for MUJOCO_GL=osmesa) or run with a display."
)


def _has_library(name: str) -> bool:
    return ctypes.util.find_library(name) is not None


def _patch_imported_mujoco(backend: str) -> None:
    """MuJoCo is already imported with the GLFW default: swap its context class."""
    try:
        module = importlib.import_module(f"mujoco.{backend}")
        gl_context = importlib.import_module("mujoco.rendering.classic.gl_context")
        gl_context.GLContext = module.GLContext
    except Exception:  # noqa: BLE001 - RendererPool reports a clear RenderError later
        pass


def choose_backend() -> str | None:
    """Set and return ``MUJOCO_GL`` for a headless machine; None leaves it alone."""
    if os.environ.get("MUJOCO_GL"):
        return os.environ["MUJOCO_GL"]
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return None
    for backend, lib in (("egl", "EGL"), ("osmesa", "OSMesa")):
        if _has_library(lib):
            os.environ["MUJOCO_GL"] = backend
            os.environ.setdefault("PYOPENGL_PLATFORM", backend)
            if "mujoco" in sys.modules:
                _patch_imported_mujoco(backend)
            return backend
    return None


BACKEND = choose_backend()
