"""Oracle perception: the truth, or the truth degraded as configured."""

import numpy as np
import pytest

from envs.config import SceneConfig
from envs.oracles import (
    Degradation,
    OracleDetector,
    OracleModelTracker,
    OraclePoseInitializer,
    OracleTracker2D,
    OracleWindowRefiner,
)
from envs.sim import Simulation
from servo.errors import ConfigError
from servo.geometry.se3 import invert, se3_log
from servo.interfaces import Command, TrackStatus


@pytest.fixture(scope="module")
def sim():
    return Simulation(SceneConfig(scene="pedestal"), observe_cameras=())


def true_pose(sim):
    return invert(sim.T_world_camera("hand")) @ sim.T_world_prop("rice_package")


def test_exact_oracles_return_the_truth(sim):
    sim.reset(0)
    frame = None
    det = OracleDetector(sim).detect(frame, "rice_package")
    assert det is not None and det.confidence > 1
    uv = sim.camera_model("hand").project(true_pose(sim)[:3, 3][None])[0]
    u0, v0, w, h = det.window
    assert u0 < uv[0] < u0 + w and v0 < uv[1] < v0 + h
    np.testing.assert_allclose(OraclePoseInitializer(sim).initialize(frame, det), true_pose(sim))
    tracker = OracleTracker2D(sim)
    track = tracker.start(frame, det)
    assert track.status is TrackStatus.OK
    np.testing.assert_allclose(track.position, uv)
    assert OracleDetector(sim).detect(frame, "teapot") is None  # not in the scene


def test_the_window_refiner_oracle_gives_the_whole_objects_box(sim):
    from servo.interfaces import Detection

    sim.reset(0)
    full = OracleDetector(sim).detect(None, "rice_package")
    u0, v0, w, h = full.window
    part = Detection("rice_package", (u0 + w / 3, v0 + h / 3, w / 3, h / 3), 0.7)
    refined = OracleWindowRefiner(sim).refine(None, part)
    np.testing.assert_allclose(refined.window, full.window)
    assert refined.confidence == 0.7 and refined.label == "rice_package"


def test_noise_has_the_configured_spread(sim):
    sim.reset(0)
    oracle = OraclePoseInitializer(
        sim, degradation=Degradation(noise=0.01, rotation_noise=0.02), rng=np.random.default_rng(1)
    )
    T = true_pose(sim)
    errs = np.array([se3_log(invert(T) @ oracle.initialize(None, _det())) for _ in range(2000)])
    np.testing.assert_allclose(errs[:, 3:].std(axis=0), 0.02, rtol=0.1)
    assert np.linalg.norm(errs[:, :3], axis=1).mean() == pytest.approx(
        0.01 * np.sqrt(8 / np.pi), rel=0.1
    )  # mean of a 3-D Gaussian's norm


def _det():
    from servo.interfaces import Detection

    return Detection("rice_package", (0, 0, 1, 1), 2.0)


def test_dropout_rate_and_latency(sim):
    sim.reset(0)
    tracker = OracleModelTracker(
        sim, degradation=Degradation(dropout=0.3, latency=5), rng=np.random.default_rng(2)
    )
    tracker.start(None, "rice_package", np.eye(4))
    lost = [tracker.update(None).status is TrackStatus.LOST for _ in range(2000)]
    assert np.mean(lost) == pytest.approx(0.3, abs=0.04)
    # Latency: after the arm moves, the oracle still reports the pose of 5 calls ago.
    exact = OracleModelTracker(sim, degradation=Degradation(latency=5))
    exact.start(None, "rice_package", np.eye(4))
    poses = []
    for _ in range(8):
        poses.append(true_pose(sim))
        reported = exact.update(None).T_cam_obj
        sim.step(Command(arm_twist=np.array([0, 0, 0.05, 0, 0, 0])))
    np.testing.assert_allclose(reported, poses[-6])


def test_bad_degradation_is_rejected():
    with pytest.raises(ConfigError, match="dropout"):
        Degradation(dropout=1.0)
