"""An episode is fully determined by (config, seed)."""

import numpy as np
import pytest

from envs.config import Randomization, SceneConfig
from envs.sim import Simulation
from servo.interfaces import Command

RANDOM = Randomization(prop_xy=0.03, prop_yaw=0.4, light=0.3, texture_hue=20.0, camera_noise=3.0)


def rollout(sim: Simulation, seed: int, render: bool):
    sim.reset(seed)
    states, images = [], []
    for k in range(15):
        obs = sim.step(
            Command(
                base_twist=np.array([0.2, 0.0, 0.1 * np.sin(k)]),
                arm_twist=np.array([0.0, 0.01, 0.0, 0.05, 0.0, 0.0]),
                gripper_closure=0.5,
            )
        )
        states.append(np.concatenate([sim.data.qpos, sim.data.qvel]))
        if render:
            images.append(obs.frames["hand"].image)
    return np.array(states), images


@pytest.mark.render
def test_same_seed_same_trajectory_and_images():
    cfg = SceneConfig(randomization=RANDOM)
    a = Simulation(cfg)
    b = Simulation(cfg)
    states_a, images_a = rollout(a, 7, True)
    rollout(a, 3, True)  # another episode in between must not leak into the next
    states_b, images_b = rollout(b, 7, True)
    states_a2, images_a2 = rollout(a, 7, True)
    np.testing.assert_array_equal(states_a, states_b)
    np.testing.assert_array_equal(states_a, states_a2)
    for x, y, z in zip(images_a, images_b, images_a2, strict=True):
        np.testing.assert_array_equal(x, y)
        np.testing.assert_array_equal(x, z)


def test_different_seeds_place_props_differently():
    sim = Simulation(SceneConfig(randomization=RANDOM), observe_cameras=())
    poses = []
    for seed in (0, 1):
        sim.reset(seed)
        poses.append(np.array([sim.T_world_prop(n) for n in sim.prop_names]))
    shifts = np.linalg.norm(poses[0][:, :3, 3] - poses[1][:, :3, 3], axis=1)
    assert np.all(shifts > 1e-3)
    assert np.all(shifts < 2 * np.sqrt(2) * RANDOM.prop_xy + 1e-3)


def test_without_randomisation_the_layout_is_the_configured_one():
    cfg = SceneConfig()
    sim = Simulation(cfg, observe_cameras=())
    table = sim.physics.named.data.site_xpos["table_top"]
    for p in cfg.props:
        t = sim.T_world_prop(p.name)[:3, 3]
        np.testing.assert_allclose(t[:2], table[:2] + [p.x, p.y], atol=1e-3)


@pytest.mark.render
def test_randomised_hue_and_light_change_the_image_but_not_the_geometry():
    sim = Simulation(
        SceneConfig(randomization=Randomization(texture_hue=60.0, light=0.5)), observe_cameras=()
    )
    sim.reset(0)
    img0, seg0 = sim.render("standalone"), sim.segmentation("standalone")
    sim.reset(1)
    img1, seg1 = sim.render("standalone"), sim.segmentation("standalone")
    np.testing.assert_array_equal(seg0, seg1)
    assert np.abs(img0.astype(int) - img1.astype(int))[seg0 >= 0].mean() > 5.0
