"""Per-label models loaded on first use (a detector's templates, an initialiser's models)."""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

from servo.errors import ModelError, ServoError

M = TypeVar("M")


def model_for(
    models: dict[str, M],
    label: str,
    loader: Callable[[str], M] | None,
    what: str,
    listed: str = "models",
    error: type[ServoError] = ModelError,
) -> M:
    """``models[label]``, loaded with ``loader(label)`` and kept in ``models`` on first use.

    Without a loader an unknown label raises ``error``: "no {what} for '{label}';
    {listed}: {the labels in models}".
    """
    if label not in models:
        if loader is None:
            raise error(f"no {what} for '{label}'; {listed}: {', '.join(models)}")
        models[label] = loader(label)
    return models[label]
