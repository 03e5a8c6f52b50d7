"""Argument types of the ``servo`` command line: each checks one option's value.

An argparse type raises ``argparse.ArgumentTypeError`` with what was expected;
argparse then names the option, and :class:`Parser` prints it as one line and
exits with status 2, before anything is built.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path

from envs.assets import prop_catalog
from servo.errors import ServoError

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")  # cv2.imwrite's
MAX_IMAGE_SIZE = (1280, 960)  # the arenas' offscreen framebuffer (<global offwidth offheight>)


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line: ``servo eval: error: ...`` (exit 2)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _integer(low: int, high: int | None, what: str) -> Callable[[str], int]:
    """An argparse type: an integer in [low, high] (high None: no upper bound)."""
    bounds = f">= {low}" if high is None else f"from {low} to {high}"
    expected = f"{what}, an integer {bounds}"

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {expected}, got '{text}'") from None
        if value < low or (high is not None and value > high):
            raise argparse.ArgumentTypeError(f"expected {expected}, got '{text}'")
        return value

    parse.__name__ = what
    return parse


SEED = _integer(0, None, "a seed")
COUNT = _integer(1, None, "a count")
WIDTH = _integer(1, MAX_IMAGE_SIZE[0], "a width in pixels")
HEIGHT = _integer(1, MAX_IMAGE_SIZE[1], "a height in pixels")


def _no_file_above(path: Path, text: str) -> None:
    """A path whose nearest existing ancestor is a folder (else nothing can be made there)."""
    for parent in path.absolute().parents:
        if parent.exists():
            if not parent.is_dir():
                raise argparse.ArgumentTypeError(f"'{text}': '{parent}' is a file, not a folder")
            return


def image_path(text: str) -> Path:
    """An argparse type: an image file to write, named with one of IMAGE_SUFFIXES."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"'{text}' is a folder; expected an image file path")
    if path.suffix.lower() not in IMAGE_SUFFIXES:
        raise argparse.ArgumentTypeError(
            f"'{text}': unknown image type '{path.suffix}'; expected {', '.join(IMAGE_SUFFIXES)}"
        )
    _no_file_above(path, text)
    return path


def video_path(text: str) -> Path:
    """An argparse type: an MP4 file to write."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"'{text}' is a folder; expected an .mp4 file path")
    if path.suffix.lower() != ".mp4":
        raise argparse.ArgumentTypeError(f"'{text}': expected an .mp4 file path")
    _no_file_above(path, text)
    return path


def run_folder(text: str) -> Path:
    """An argparse type: a folder of an eval run (made if missing, resumed if there)."""
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"'{text}' is a file; expected a run folder")
    _no_file_above(path, text)
    return path


def baseline_summary(text: str) -> Path:
    """An argparse type: an earlier run's summary.json, read and checked now."""
    from envs.evaluate import read_baseline

    try:
        read_baseline(text)
    except ServoError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return Path(text)


def target_prop(text: str) -> str:
    """An argparse type: a prop whose catalogue role is 'target'.

    The distractor is refused: it is on the table to be confused with the rice
    package (the same red), ``servo train eigenspace`` trains the target props
    only, and the missions are defined and measured over the target props.
    """
    catalog = prop_catalog()
    targets = ", ".join(n for n, s in catalog.items() if s["role"] == "target")
    if text not in catalog:
        raise argparse.ArgumentTypeError(f"unknown prop '{text}'; target props: {targets}")
    if catalog[text]["role"] != "target":
        raise argparse.ArgumentTypeError(
            f"'{text}' is a {catalog[text]['role']}, not a target; target props: {targets}"
        )
    return text


def robot_start(text: str) -> tuple[float, float, float]:
    """An argparse type: 'x,y,yaw' of the mobile base [m, m, rad]."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected 'x,y,yaw' in metres and radians, got '{text}'")
    return values
