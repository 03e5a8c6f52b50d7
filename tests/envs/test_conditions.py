"""Appearance conditions: drawn from the seed, and each effect where the physics puts it."""

import numpy as np
import pytest

from envs.conditions import CONDITIONS, Conditions, ConditionsState, blur_kernel, conditions
from servo.errors import ConfigError


def _textured(h=60, w=80):
    rng = np.random.default_rng(0)
    return rng.integers(0, 255, (h, w, 3), dtype=np.uint8)


def test_presets_and_bad_values_are_named():
    assert conditions("clean") == Conditions() and not conditions("clean").touches_images
    assert set(CONDITIONS) == {"clean", "paper", "hard"}
    with pytest.raises(ConfigError, match="unknown conditions 'foggy'; conditions: clean"):
        conditions("foggy")
    with pytest.raises(ConfigError, match="out of range: sensor_noise"):
        Conditions(sensor_noise=-1.0)


def test_a_seed_gives_one_draw_and_another_seed_another():
    def frames(seed):
        state = ConditionsState(CONDITIONS["hard"], np.random.default_rng(seed))
        img = _textured()
        return [state.apply(img, t, 200.0, np.array([0, 0.5, 0, 0, 0, 0.0])) for t in (0, 1, 2)]

    a, b, c = frames(3), frames(3), frames(4)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not np.array_equal(a[1], c[1])


def test_clean_leaves_the_image_as_rendered():
    img = _textured()
    state = ConditionsState(CONDITIONS["clean"], np.random.default_rng(0))
    assert state.apply(img, 1.0, 200.0, np.ones(6)) is img and state.light_factor(10.0) == 1.0


def test_the_exposure_and_balance_drift_stay_in_their_bounds():
    c = Conditions(exposure_stops=0.5, white_balance=0.1)
    state = ConditionsState(c, np.random.default_rng(1))
    gains = np.array([state.gain(t) for t in np.linspace(0, 60, 400)])
    assert gains.min() >= 2**-0.5 * 0.9 - 1e-9 and gains.max() <= 2**0.5 * 1.1 + 1e-9
    assert gains.max() / gains.min() > 1.2  # it does drift
    # smooth: no jump between frames 40 ms apart
    steps = np.abs(np.diff([state.gain(t) for t in np.arange(0, 10, 0.04)], axis=0))
    assert steps.max() < 0.02


def test_motion_blur_smears_along_the_camera_motion_only():
    img = np.zeros((81, 81, 3), np.uint8)
    img[40, 40] = 255  # a point
    c = Conditions(exposure_s=0.02)
    state = ConditionsState(c, np.random.default_rng(0))
    # turning about the camera's y axis moves the image along u: a horizontal streak
    out = state.apply(img, 0.0, 500.0, np.array([0.0, 1.0, 0.0, 0.0, 0.0, 0.0]))
    lit = np.argwhere(out[..., 0] > 0)
    assert np.ptp(lit[:, 1]) >= 8 and np.ptp(lit[:, 0]) <= 1  # ~10 px long, 1 px high
    still = state.apply(img, 0.0, 500.0, np.zeros(6))
    assert np.array_equal(still, img)
    assert blur_kernel(0.5, 0.0) is None and np.isclose(blur_kernel(7, 1.0).sum(), 1.0)


def test_sensor_noise_has_its_standard_deviation():
    img = np.full((100, 100, 3), 128, np.uint8)
    state = ConditionsState(Conditions(sensor_noise=4.0), np.random.default_rng(0))
    out = state.apply(img, 0.0, 200.0, None).astype(float)
    assert abs(out.std() - 4.0) < 0.3 and abs(out.mean() - 128) < 0.3


def test_light_events_dim_the_lights_for_their_duration():
    c = Conditions(light_events=2, light_event_scale=0.3, light_event_s=(2.0, 3.0),
                   light_event_window_s=(5.0, 20.0))  # fmt: skip
    state = ConditionsState(c, np.random.default_rng(5))
    assert len(state.light_events) == 2
    for start, end in state.light_events:
        assert 5.0 <= start <= 20.0 and 2.0 <= end - start <= 3.0
        assert state.light_factor(0.5 * (start + end)) == 0.3
    assert state.light_factor(0.0) == 1.0


@pytest.mark.render
@pytest.mark.parametrize("name", ["clean", "paper", "hard"])
def test_in_the_simulation_a_seed_gives_the_same_images_under_every_condition(name):
    from envs.config import SceneConfig
    from envs.sim import Simulation
    from servo.interfaces import Command

    def images(seed):
        sim = Simulation(SceneConfig(conditions=CONDITIONS[name]), observe_cameras=("hand",))
        out = [sim.reset(seed).frames["hand"].image]
        turn = Command(base_twist=np.array([0.0, 0.0, 0.6]))  # the camera turns: blur
        out += [sim.step(turn).frames["hand"].image for _ in range(3)]
        sim.close()
        return out

    a, b = images(7), images(7)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    if name != "clean":
        clean = Simulation(SceneConfig(), observe_cameras=("hand",)).reset(7).frames["hand"].image
        assert np.abs(a[0].astype(int) - clean).mean() > 1.0  # the conditions show


def _dimming_sim(duration_s: float):
    """A living room whose lights dim to 20 % from t = 0.1 s for ``duration_s``, reset to
    seed 0; (simulation, mean of the first hand image)."""
    from envs.config import SceneConfig
    from envs.sim import Simulation

    dim = Conditions(
        name="dim",
        light_events=1,
        light_event_scale=0.2,
        light_event_s=(duration_s, duration_s),
        light_event_window_s=(0.1, 0.1),
    )
    sim = Simulation(SceneConfig(conditions=dim), observe_cameras=("hand",))
    return sim, sim.reset(0).frames["hand"].image.mean()


@pytest.mark.render
def test_a_light_event_dims_the_rendered_room_and_ends():
    from servo.interfaces import Command

    sim, before = _dimming_sim(0.2)
    means = [sim.step(Command()).frames["hand"].image.mean() for _ in range(12)]  # 0.48 s
    sim.close()
    assert min(means) < 0.7 * before  # dimmed during 0.1-0.3 s
    assert means[-1] == pytest.approx(before, rel=0.02)  # and back


@pytest.mark.render
def test_a_reset_in_the_middle_of_a_light_event_restores_the_lights():
    from servo.interfaces import Command

    sim, before = _dimming_sim(5.0)
    for _ in range(5):
        dimmed = sim.step(Command()).frames["hand"].image.mean()
    assert dimmed < 0.5 * before
    assert sim.reset(0).frames["hand"].image.mean() == pytest.approx(before, rel=1e-6)
    sim.close()
