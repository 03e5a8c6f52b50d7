"""The data folder: $SERVO_DATA first, a clear error naming what is missing."""

from __future__ import annotations

import pytest

from servo.datasets import DATA_ENV, DataNotFoundError, data_path, data_root


def test_env_variable_names_the_data_folder(tmp_path, monkeypatch):
    (tmp_path / "otb" / "Deer").mkdir(parents=True)
    monkeypatch.setenv(DATA_ENV, str(tmp_path))
    assert data_root() == tmp_path
    assert data_path("otb", "Deer") == tmp_path / "otb" / "Deer"


def test_missing_path_names_it_and_the_variable(tmp_path, monkeypatch):
    monkeypatch.setenv(DATA_ENV, str(tmp_path))
    with pytest.raises(DataNotFoundError, match="cmu_mocap/14_24.amc.*SERVO_DATA"):
        data_path("cmu_mocap", "14_24.amc")
    assert data_path("cmu_mocap", must_exist=False) == tmp_path / "cmu_mocap"


def test_env_variable_that_is_no_folder_is_an_error(tmp_path, monkeypatch):
    monkeypatch.setenv(DATA_ENV, str(tmp_path / "nowhere"))
    with pytest.raises(DataNotFoundError, match="SERVO_DATA=.*not a folder"):
        data_root()
