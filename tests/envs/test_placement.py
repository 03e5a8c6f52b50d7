"""Scripted placement of cameras and props for evaluation sequences."""

from __future__ import annotations

import numpy as np
import pytest

from envs.config import PropPlacement, SceneConfig
from envs.sim import Simulation
from servo.errors import ConfigError
from servo.geometry.se3 import look_at, so3_exp

pytestmark = pytest.mark.render


@pytest.fixture(scope="module")
def sim():
    s = Simulation(SceneConfig(props=(PropPlacement("soda_can", 0.0, 0.0, 0.0),)))
    yield s
    s.close()


def test_placed_camera_has_the_asked_pose_and_sees_the_prop(sim):
    target = sim.T_world_prop("soda_can")[:3, 3]
    T = look_at(target + np.array([0.3, -0.4, 0.3]), target)
    sim.place_camera("standalone", T, fovy_deg=60.0)
    np.testing.assert_allclose(sim.T_world_camera("standalone"), T, atol=1e-9)
    seg = sim.segmentation("standalone")
    h, w = seg.shape[:2]
    assert seg[h // 2, w // 2] == sim.prop_names.index("soda_can")  # the prop at the centre


def test_placed_prop_has_the_asked_pose(sim):
    T = np.eye(4)
    T[:3, :3] = so3_exp(np.array([0.4, -0.2, 1.0]))
    T[:3, 3] = sim.T_world_prop("soda_can")[:3, 3] + [0.05, 0.0, 0.2]
    sim.place_prop("soda_can", T)
    np.testing.assert_allclose(sim.T_world_prop("soda_can"), T, atol=1e-9)


def test_placement_rejects_bad_input(sim):
    with pytest.raises(ConfigError, match="carried by a body"):
        sim.place_camera("hand", np.eye(4))
    with pytest.raises(ConfigError, match="finite"):
        sim.place_prop("soda_can", np.full((4, 4), np.nan))
    with pytest.raises(ConfigError, match="unknown prop"):
        sim.place_prop("teapot", np.eye(4))
    with pytest.raises(ConfigError, match="factor"):
        sim.scale_lights(-1.0)
