"""Shared fixtures. Scenes compile in ~0.3 s; simulations are shared per module."""

from __future__ import annotations

import numpy as np
import pytest

import envs  # noqa: F401  (chooses the headless GL backend before mujoco loads)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
