"""Real data for the experiments: a path given on the command line, else the data folder.

The data folder is :func:`servo.datasets.data_path`'s (``$SERVO_DATA``, else
``../shared/data``); a script that cannot run without its data stops naming what is
missing, one that can (a real-data table beside simulated ones) skips that part.
"""

from __future__ import annotations

from pathlib import Path

from servo.datasets import DataNotFoundError, data_path


def required_data(given: Path | None, *parts: str) -> Path:
    """``given`` if set, else ``data_path(*parts)``; SystemExit naming what is missing."""
    if given is not None:
        if not Path(given).exists():
            raise SystemExit(f"{given} not found")
        return Path(given)
    try:
        return data_path(*parts)
    except DataNotFoundError as err:
        raise SystemExit(str(err)) from None


def optional_data(given: Path | None, *parts: str) -> Path | None:
    """``given`` if it exists, else ``data_path(*parts)`` if that exists, else None."""
    if given is not None:
        return Path(given) if Path(given).exists() else None
    try:
        return data_path(*parts)
    except DataNotFoundError:
        return None


def clip_paths(mocap: Path, names: list[str]) -> list[Path]:
    """The ``.amc`` files of the motion clips ``names``: a name is the file ``NAME.amc`` in
    the folder ``mocap``, a path ending in ``.amc`` any such file (its skeleton's joints
    the CMU ones); SystemExit naming the clips that are not there."""
    paths = [Path(c) if c.endswith(".amc") else Path(mocap) / f"{c}.amc" for c in names]
    missing = [str(p) for p in paths if not p.is_file()]
    if missing:
        raise SystemExit(f"clips not found: {missing} (names in {mocap}, or .amc paths)")
    return paths
