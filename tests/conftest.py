"""Shared fixtures. Scenes compile in ~0.3 s; simulations are shared per module."""

from __future__ import annotations

import numpy as np
import pytest

import envs  # noqa: F401  (chooses the headless GL backend before mujoco loads)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture
def shared_data():
    """shared_data("visp_teabox", "teabox.cao") -> the path, or skip naming what is missing."""
    from servo.datasets import DataNotFoundError, data_path

    def resolve(*parts: str):
        try:
            return data_path(*parts)
        except DataNotFoundError as err:
            pytest.skip(f"real data not available: {err}")

    return resolve
