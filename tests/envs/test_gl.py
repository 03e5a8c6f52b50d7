"""Headless GL backend choice."""

import pytest

from envs import _gl
from envs.rendering import RendererPool
from servo.errors import RenderError


@pytest.fixture
def clean_env(monkeypatch):
    for var in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY", "PYOPENGL_PLATFORM"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setattr(_gl, "_patch_imported_mujoco", lambda backend: None)
    return monkeypatch


def test_prefers_egl_then_osmesa(clean_env):
    clean_env.setattr(_gl, "_has_library", lambda name: True)
    assert _gl.choose_backend() == "egl"
    clean_env.delenv("MUJOCO_GL")
    clean_env.setattr(_gl, "_has_library", lambda name: name == "OSMesa")
    assert _gl.choose_backend() == "osmesa"


def test_user_choice_and_display_are_respected(clean_env):
    clean_env.setenv("MUJOCO_GL", "osmesa")
    assert _gl.choose_backend() == "osmesa"
    clean_env.delenv("MUJOCO_GL")
    clean_env.setenv("DISPLAY", ":0")
    assert _gl.choose_backend() is None


def test_no_backend_gives_one_clear_error(clean_env):
    clean_env.setattr(_gl, "_has_library", lambda name: False)
    assert _gl.choose_backend() is None

    class Failing:
        def __init__(self, *a, **k):
            raise RuntimeError("no GL")

    clean_env.setattr("mujoco.Renderer", Failing)
    with pytest.raises(RenderError, match="EGL or OSMesa.*libegl1.*libosmesa6"):
        RendererPool(model=None).get(320, 240)
