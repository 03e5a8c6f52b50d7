"""dm_env and Gymnasium interfaces over the simulation."""

import numpy as np
import pytest

from envs.dm_env_adapter import ServoDmEnv
from envs.gym_env import ServoGymEnv

pytestmark = pytest.mark.render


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


@pytest.mark.parametrize(
    "env_id", ["servo/Scene-v0", "servo/Fetch-v0", "servo/AlignTrack-v0", "servo/Slip-v0"]
)
def test_registered_ids_make_and_pass_the_env_checker_without_warnings(env_id):
    import warnings

    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    import envs  # noqa: F401  (registers the ids)

    env = gym.make(env_id, render_mode="rgb_array")
    assert env.spec.id == env_id and env.unwrapped.render_mode == "rgb_array"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any checker warning fails the test
        check_env(env.unwrapped, skip_render_check=True)
    assert env.action_space.low.min() == -1.0 and env.action_space.high.max() == 1.0
    for key in ("arm_q", "arm_qd", "gripper_opening", "base_pose"):
        box = env.observation_space[key]
        assert np.all(np.isfinite(box.low)) and np.all(np.isfinite(box.high)), key
    obs, _ = env.reset(seed=0)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.std() > 5
    assert env.observation_space.contains(obs)
    env.close()


def test_fetch_reward_and_termination_come_from_the_judge():
    from envs.gym_env import FetchEnv

    env = FetchEnv(reward="shaped")
    obs, _ = env.reset(seed=5)
    sim, target = env.sim, env.task.target
    forward = np.zeros(10, np.float32)
    forward[0] = 0.5  # drive the base forward, towards the table it faces
    before = np.linalg.norm(sim.T_world_tcp()[:3, 3] - sim.T_world_prop(target)[:3, 3])
    rewards = [env.step(forward)[1] for _ in range(25)]
    after = np.linalg.norm(sim.T_world_tcp()[:3, 3] - sim.T_world_prop(target)[:3, 3])
    assert after < before - 0.1
    # the shaped rewards add up to the potential's change: the distance covered
    assert sum(rewards) == pytest.approx(before - after, abs=1e-6)
    other = next(n for n in sim.prop_names if n != target)
    T = sim.T_world_prop(other)
    T[2, 3] = 0.1  # on the floor: knocked off the table
    sim.place_prop(other, T)
    _, reward, terminated, truncated, info = env.step(np.zeros(10, np.float32))
    assert terminated and not info["success"] and not truncated
    env.close()


def test_a_normalised_action_maps_onto_the_twist_limits():
    from envs.dm_env_adapter import ARM_TWIST_LIMIT, BASE_TWIST_LIMIT
    from envs.gym_env import command_from_normalised

    c = command_from_normalised(np.array([1, -1, 0.5, 1, 0, 0, 0, 0, -1, -1.0]))
    assert np.allclose(c.base_twist, [BASE_TWIST_LIMIT[0], -BASE_TWIST_LIMIT[1],
                                      0.5 * BASE_TWIST_LIMIT[2]])  # fmt: skip
    assert np.allclose(c.arm_twist[[0, 5]], [ARM_TWIST_LIMIT[0], -ARM_TWIST_LIMIT[5]])
    assert c.gripper_closure == 0.0
    assert command_from_normalised(np.full(10, 7.0)).gripper_closure == 1.0  # clipped


def test_slip_succeeds_when_the_object_is_put_down_at_its_place_and_fails_when_it_falls():
    from envs.gym_env import SlipEnv

    env = SlipEnv(scenario="stable", reward="shaped")
    env.reset(seed=0)
    sim, prop = env.sim, env.task.prop
    assert env.action_space.shape == (8,)
    open_hand = np.zeros(8, np.float32)
    open_hand[6] = -1.0
    _, _, terminated, _, info = env.step(open_hand)
    assert not terminated and not info["success"]  # on its start, 15 cm from its place
    T = sim.T_world_prop(prop)
    T[:2, 3] = env.stage.place[:2]
    sim.place_prop(prop, T)
    results = [env.step(open_hand) for _ in range(3)]
    assert results[-1][2] and results[-1][4]["success"] and results[-1][1] >= 1.0
    env.reset(seed=0)
    T = sim.T_world_prop(prop)
    T[2, 3] = 0.1  # on the floor
    sim.place_prop(prop, T)
    _, _, terminated, _, info = env.step(open_hand)
    assert terminated and not info["success"]
    env.close()


def test_the_slip_action_bounds_the_grip_force():
    from envs.gym_env import MIN_GRIP_FORCE_N, command_from_normalised
    from envs.robot import GRIPPER_MAX_FORCE

    strong = command_from_normalised(np.r_[np.zeros(7), 1.0], mobile=False, grip_force=True)
    weak = command_from_normalised(np.r_[np.zeros(7), -1.0], mobile=False, grip_force=True)
    assert strong.grip_force == GRIPPER_MAX_FORCE and weak.grip_force == MIN_GRIP_FORCE_N
    assert command_from_normalised(np.zeros(7), mobile=False).grip_force is None
