"""Object models the robot knows: shape and size of each prop (no simulator).

Read from the prop catalogue shipped with the models (models_mjcf), the way a
real robot would load its object database.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cache
from importlib import resources

import numpy as np

from servo.errors import ModelError


@dataclass(frozen=True)
class ObjectModel:
    """A prop's geometry in its object frame (origin at the centre, z up).

    Attributes:
        name: prop name.
        shape: ``box`` (size = width x, depth y, height z) or ``cylinder``
            (size = radius, height) [m].
    """

    name: str
    shape: str
    size: tuple[float, ...]

    @property
    def height(self) -> float:
        return self.size[2] if self.shape == "box" else self.size[1]

    @property
    def half_extents(self) -> np.ndarray:
        """(3,) [m] half the size of the object's bounding box in its frame."""
        if self.shape == "box":
            return np.asarray(self.size, dtype=float) / 2
        r, h = self.size
        return np.array([r, r, h / 2])

    def outline_points(self, n: int = 32) -> np.ndarray:
        """Points (N, 3) [m] whose convex hull is the object: corners or rim samples."""
        if self.shape == "box":
            half = np.asarray(self.size) / 2
            signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
            return signs * half
        r, h = self.size
        a = np.linspace(0, 2 * np.pi, n, endpoint=False)
        ring = np.column_stack([r * np.cos(a), r * np.sin(a)])
        return np.vstack([np.column_stack([ring, np.full(n, z)]) for z in (-h / 2, h / 2)])


@cache
def object_models() -> dict[str, ObjectModel]:
    """All known object models, by name."""
    try:
        text = resources.files("models_mjcf").joinpath("props/catalog.json").read_text()
    except (FileNotFoundError, ModuleNotFoundError) as exc:
        raise ModelError(f"object catalogue not found: {exc}") from exc
    return {
        name: ObjectModel(name, spec["shape"], tuple(spec["size_m"]))
        for name, spec in json.loads(text).items()
    }


def object_model(name: str) -> ObjectModel:
    models = object_models()
    if name not in models:
        raise ModelError(f"unknown object '{name}'; known objects: {', '.join(models)}")
    return models[name]
