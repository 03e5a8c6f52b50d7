"""Trained-model cache: reuse, rebuild on a changed model file, rebuild on a truncated file."""

from __future__ import annotations

import numpy as np
import pytest

from envs import training

pytestmark = pytest.mark.render


def test_cache_is_reused_then_rebuilt_when_stale_or_corrupt(tmp_path, monkeypatch):
    monkeypatch.setenv("SERVO_CACHE", str(tmp_path))
    log: list[str] = []
    first = training.load_or_train_eigenspace("soup_can", "baseline", log=log.append)
    files = list(tmp_path.glob("eigenspace-soup_can-baseline-*.npz"))
    assert len(files) == 1 and any("trained in" in m for m in log)

    log.clear()
    again = training.load_or_train_eigenspace("soup_can", "baseline", log=log.append)
    assert log == []  # read from the cache, not trained
    np.testing.assert_array_equal(again.points, first.points)
    np.testing.assert_array_equal(again.poses, first.poses)

    # a truncated file is reported and rebuilt
    data = files[0].read_bytes()
    files[0].write_bytes(data[: len(data) // 3])
    training.load_or_train_eigenspace("soup_can", "baseline", log=log.append)
    assert any("unreadable" in m and "rebuilding" in m for m in log)
    assert len(np.load(files[0])["points"]) == 96

    # a changed model file gives a new key: the stale file is removed, a new one trained
    log.clear()
    real = training.model_files_digest
    monkeypatch.setattr(training, "model_files_digest", lambda prop: real(prop) + "edited")
    training.load_or_train_eigenspace("soup_can", "baseline", log=log.append)
    assert any("stale" in m for m in log) and any("trained in" in m for m in log)
    now = list(tmp_path.glob("eigenspace-soup_can-baseline-*.npz"))
    assert len(now) == 1 and now[0] != files[0]


def test_a_changed_grid_is_trained_again_and_an_unknown_one_named(tmp_path, monkeypatch):
    from envs.tasks import views
    from servo.errors import ConfigError

    monkeypatch.setenv("SERVO_CACHE", str(tmp_path))
    monkeypatch.setitem(views.GRIDS, "tiny", (4, (30.0,), (0.6,)))
    log: list[str] = []
    assert len(training.load_or_train_eigenspace("soup_can", "tiny", log=log.append).points) == 4
    monkeypatch.setitem(views.GRIDS, "tiny", (4, (30.0, 50.0), (0.6,)))  # same name, more views
    log.clear()
    assert len(training.load_or_train_eigenspace("soup_can", "tiny", log=log.append).points) == 8
    assert any("stale" in m for m in log)
    with pytest.raises(ConfigError, match="unknown grid 'sparse'; grids: baseline, dense"):
        training.load_or_train_eigenspace("soup_can", "sparse", log=log.append)


def test_the_mission_grid_holds_the_views_the_mission_initialises_from():
    from envs.tasks.views import GRIDS, MISSION_INIT_DISTANCE_M, MISSION_INIT_ELEVATION_DEG

    _, elevations, distances = GRIDS["mission"]
    # every elevation and distance of that range within half a grid step of a training view
    for elevation in np.linspace(*MISSION_INIT_ELEVATION_DEG, 20):
        assert np.min(np.abs(np.array(elevations) - elevation)) <= 6.0
    for distance in np.linspace(*MISSION_INIT_DISTANCE_M, 20):
        assert np.min(np.abs(np.array(distances) - distance)) <= 0.05 + 1e-9
    # and the dense grid's views with them
    assert set(GRIDS["dense"][1]) <= set(elevations) and set(GRIDS["dense"][2]) <= set(distances)


def test_model_digest_names_an_unknown_prop():
    from servo.errors import ModelError

    with pytest.raises(ModelError, match="unknown prop 'teapot'"):
        training.model_files_digest("teapot")


def test_recognition_training_names_a_bad_worker_count_before_rendering(tmp_path, monkeypatch):
    from servo.errors import ConfigError

    monkeypatch.setenv("SERVO_CACHE", str(tmp_path))
    with pytest.raises(ConfigError, match="workers must be >= 1, got 0"):
        training.load_or_train_recognition(["soda_can"], workers=0, log=lambda m: None)
    assert list(tmp_path.iterdir()) == []
    assert 1 <= training.default_workers() <= 8


def test_recognition_cache_is_reused_then_rebuilt_when_stale_or_corrupt(tmp_path, monkeypatch):
    monkeypatch.setenv("SERVO_CACHE", str(tmp_path))
    data = training.RecognitionTraining(scenes=30, seed=3)
    log: list[str] = []
    first = training.load_or_train_recognition(["soda_can"], data=data, log=log.append)
    files = list(tmp_path.glob("recognition-soda_can-*.npz"))
    assert len(files) == 1 and any("trained in" in m for m in log)

    log.clear()
    again = training.load_or_train_recognition(["soda_can"], data=data, log=log.append)
    assert log == []  # read from the cache
    np.testing.assert_array_equal(again["soda_can"].weights, first["soda_can"].weights)
    assert again["soda_can"].verifier is not None

    data_bytes = files[0].read_bytes()
    files[0].write_bytes(data_bytes[: len(data_bytes) // 2])
    training.load_or_train_recognition(["soda_can"], data=data, log=log.append)
    assert any("unreadable" in m and "rebuilding" in m for m in log)

    # any prop's model file changing changes every classifier (they are each other's negatives)
    log.clear()
    real = training.model_files_digest
    monkeypatch.setattr(
        training, "model_files_digest", lambda p: real(p) + ("x" if p == "cup" else "")
    )
    training.load_or_train_recognition(["soda_can"], data=data, log=log.append)
    assert any("stale" in m for m in log) and any("trained in" in m for m in log)
    now = list(tmp_path.glob("recognition-soda_can-*.npz"))
    assert len(now) == 1 and now[0] != files[0]
