import math

import pytest

from envs.config import PropPlacement, Randomization, SceneConfig
from servo.errors import ConfigError


def test_unknown_scene_lists_valid_names():
    with pytest.raises(ConfigError, match="unknown scene 'kitchen'.*living_room, pedestal"):
        SceneConfig(scene="kitchen")


def test_unknown_prop_lists_valid_names():
    with pytest.raises(ConfigError, match="unknown prop 'teapot'.*rice_package"):
        PropPlacement("teapot")


@pytest.mark.parametrize("field", ["x", "y", "yaw"])
def test_nan_pose_is_rejected_by_name(field):
    with pytest.raises(ConfigError, match=f"{field} must be finite"):
        PropPlacement("soda_can", **{field: math.nan})


def test_prop_off_the_table_is_rejected():
    with pytest.raises(ConfigError, match=r"PropPlacement\(rice_package\).x must be in"):
        PropPlacement("rice_package", x=0.5)


def test_duplicate_props_and_bad_periods():
    with pytest.raises(ConfigError, match="once"):
        SceneConfig(props=(PropPlacement("cup"), PropPlacement("cup", 0.1, 0.2)))
    with pytest.raises(ConfigError, match="whole multiple"):
        SceneConfig(control_period=0.041)
    with pytest.raises(ConfigError, match="robot_start"):
        SceneConfig(robot_start=(0.0, math.inf, 0.0))
    with pytest.raises(ConfigError, match="Randomization.light"):
        Randomization(light=2.0)


def test_default_config_is_the_living_room_with_all_props():
    cfg = SceneConfig()
    names = {p.name for p in cfg.props}
    assert cfg.scene == "living_room" and cfg.n_substeps == 20
    assert {
        "rice_package",
        "raisin_box",
        "soda_can",
        "cup",
        "cleaner_bottle",
        "soup_can",
        "fruit_can",
    } <= names
