"""Where the shipped models live (``models_mjcf`` package data), and loading them."""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path

from dm_control import mjcf

import models_mjcf
from servo.errors import ModelError

MODELS_ROOT = Path(models_mjcf.__file__).resolve().parent


def model_path(relative: str) -> Path:
    """Absolute path of a file under models_mjcf/, checked to exist."""
    path = MODELS_ROOT / relative
    if not path.is_file():
        raise ModelError(f"model file '{relative}' not found under {MODELS_ROOT}")
    return path


@cache
def prop_catalog() -> dict[str, dict]:
    """The generated prop catalogue (models_mjcf/props/catalog.json)."""
    return json.loads(model_path("props/catalog.json").read_text())


def load_mjcf(path) -> mjcf.RootElement:
    """Parse an MJCF file, turning parse errors into a ModelError that names it."""
    try:
        return mjcf.from_path(str(path))
    except Exception as exc:  # dm_control raises several types for bad XML
        raise ModelError(f"malformed MJCF '{path}': {exc}") from exc
