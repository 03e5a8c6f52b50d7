"""Scenes compile; bad models fail loudly, naming what is wrong."""

import shutil

import pytest

from envs import props as props_mod
from envs.assets import MODELS_ROOT, load_mjcf
from envs.config import PropPlacement, SceneConfig
from envs.props import load_prop
from envs.scene import build_scene
from servo.errors import ModelError


@pytest.mark.parametrize("scene", ["living_room", "pedestal"])
def test_scenes_compile_with_robot_and_props(scene):
    s = build_scene(SceneConfig(scene=scene))
    m = s.physics.model
    names = {m.camera(i).name for i in range(m.ncam)}
    assert {"standalone", "external", s.robot.names.hand_camera} <= names
    assert len(s.props) == 8
    # Arm: 6 joints; mobile base adds x, y, yaw; two finger joints; 8 free props.
    assert m.njnt == 6 + (3 if scene == "living_room" else 0) + 2 + 8


def test_lights_cast_no_shadows_unless_asked():
    assert not build_scene(SceneConfig()).physics.model.light_castshadow.any()
    assert build_scene(SceneConfig(shadows=True)).physics.model.light_castshadow.all()


def test_unknown_prop_name_is_a_model_error():
    with pytest.raises(ModelError, match="unknown prop 'vase'.*soda_can"):
        load_prop("vase")


def test_missing_texture_is_named(tmp_path, monkeypatch):
    shutil.copytree(MODELS_ROOT, tmp_path / "models_mjcf")
    (tmp_path / "models_mjcf" / "props" / "cup" / "cup.png").unlink()
    monkeypatch.setattr("envs.assets.MODELS_ROOT", tmp_path / "models_mjcf")
    with pytest.raises(ModelError, match="cup.png"):
        load_prop("cup")


def test_malformed_mjcf_is_named(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><geom type='box' size='0.1 0.1'></worldbody>")
    with pytest.raises(ModelError, match="malformed MJCF.*bad.xml"):
        load_mjcf(bad)


def test_scene_that_does_not_compile_is_a_model_error(monkeypatch):
    real = props_mod.load_prop

    def broken(name):
        root = real(name)
        root.find("geom", "collision").size = [-1.0, 0.1, 0.1]  # negative size
        return root

    monkeypatch.setattr(props_mod, "load_prop", broken)
    with pytest.raises(ModelError, match="does not compile"):
        build_scene(SceneConfig(props=(PropPlacement("rice_package"),)))
