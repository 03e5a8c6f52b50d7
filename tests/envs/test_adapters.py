"""dm_env and Gymnasium interfaces over the simulation."""

import numpy as np
import pytest

from envs.dm_env_adapter import ServoDmEnv
from envs.gym_env import ServoGymEnv

pytestmark = pytest.mark.render


def test_gymnasium_env_checker_passes():
    from gymnasium.utils.env_checker import check_env

    env = ServoGymEnv(time_limit=1.0)
    check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    obs2, *_ = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs2)
    env.close()


def test_gym_reset_seed_reproduces_the_episode():
    env = ServoGymEnv()
    a, info_a = env.reset(seed=11)
    b, info_b = env.reset(seed=11)
    assert info_a["seed"] == info_b["seed"]
    np.testing.assert_array_equal(a["image"], b["image"])


def test_dm_env_timesteps_follow_their_specs():
    env = ServoDmEnv(time_limit=0.2, seed=1)
    obs_spec, act_spec = env.observation_spec(), env.action_spec()
    ts = env.reset()
    assert ts.first()
    for key, spec in obs_spec.items():
        spec.validate(ts.observation[key])
    steps = 0
    while not ts.last():
        ts = env.step(act_spec.generate_value())
        for key, spec in obs_spec.items():
            spec.validate(ts.observation[key])
        steps += 1
    assert steps == 5 and ts.discount == 1.0  # truncation at the time limit
    assert env.step(act_spec.generate_value()).first()  # an episode ended: auto reset
