"""Where real data lives: ``$SERVO_DATA``, else ``../shared/data`` beside the checkout.

Every script and test that reads recorded data (motion capture, tracking video,
ViSP sequences) resolves its paths here, so a user points the whole testbed at
another copy of the data with one variable::

    SERVO_DATA=/data/servo python experiments/model_tracking.py
"""

from __future__ import annotations

import os
from pathlib import Path

from servo.errors import ServoError

DATA_ENV = "SERVO_DATA"
"""Environment variable naming the data folder (it holds ``cmu_mocap/``, ``otb/``, ...)."""

_CHECKOUT = Path(__file__).resolve().parents[2]


class DataNotFoundError(ServoError, FileNotFoundError):
    """Recorded data a caller asked for is not where the data folder says."""


def _default_roots() -> list[Path]:
    """Candidate data folders when ``$SERVO_DATA`` is unset, most specific first."""
    return [_CHECKOUT.parent / "shared" / "data", Path.cwd().parent / "shared" / "data"]


def data_root() -> Path:
    """The data folder: ``$SERVO_DATA`` if set, else ``../shared/data`` beside the checkout.

    Raises:
        DataNotFoundError: ``$SERVO_DATA`` names no folder, or it is unset and no
            default folder exists.
    """
    configured = os.environ.get(DATA_ENV)
    if configured:
        root = Path(configured).expanduser()
        if not root.is_dir():
            raise DataNotFoundError(f"{DATA_ENV}={configured!r} is not a folder")
        return root
    for root in _default_roots():
        if root.is_dir():
            return root
    tried = ", ".join(str(p) for p in _default_roots())
    raise DataNotFoundError(f"no data folder: set {DATA_ENV} (tried {tried})")


def data_path(*parts: str, must_exist: bool = True) -> Path:
    """A path inside the data folder, e.g. ``data_path("visp_teabox", "teabox.cao")``.

    Args:
        parts: path components below the data folder.
        must_exist: raise when the path does not exist (the default).

    Raises:
        DataNotFoundError: naming the missing path and how to point at the data.
    """
    path = data_root().joinpath(*parts)
    if must_exist and not path.exists():
        raise DataNotFoundError(
            f"{'/'.join(parts)} is not in the data folder {path.parents[len(parts) - 1]} "
            f"(set {DATA_ENV} to a folder that holds it)"
        )
    return path
