"""Argument types of the ``servo`` command line: each checks one option's value.

An argparse type raises ``argparse.ArgumentTypeError`` with what was expected;
argparse then names the option, and :class:`Parser` prints it as one line and
exits with status 2, before anything is built. :func:`check_args` then checks the
combinations of options (an option that does not apply to the mission or backend
is an error, not ignored) and ``--perception`` (plug-in factories included).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path

from envs.assets import prop_catalog
from envs.config import SCENES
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


def _file_of_type(suffix: str, what: str) -> Callable[[str], Path]:
    """An argparse type: a ``suffix`` file (``what``) to write."""

    def parse(text: str) -> Path:
        path = Path(text)
        if path.is_dir():
            raise argparse.ArgumentTypeError(f"'{text}' is a folder; expected {what} file path")
        if path.suffix.lower() != suffix:
            raise argparse.ArgumentTypeError(f"'{text}': expected {what} file path")
        _no_file_above(path, text)
        return path

    return parse


video_path = _file_of_type(".mp4", "an .mp4")  # the demo's video
rerun_path = _file_of_type(".rrd", "an .rrd")  # a Rerun recording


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


def check_args(args: argparse.Namespace) -> str | None:
    """What is wrong with a combination of options (one line), or None.

    Options that do not apply to the chosen mission or backend are errors, not
    ignored (their defaults are None, so that a given option can be told apart).
    """
    if getattr(args, "scene", None) is not None and args.scene not in SCENES:
        return f"argument --scene: unknown scene '{args.scene}'; valid scenes: {', '.join(SCENES)}"
    if args.command in ("demo", "eval"):
        problem = check_perception_option(args)
        if problem is not None:
            return problem
    if args.command == "scorecard" and args.ray_address is not None and args.backend != "ray":
        return "argument --ray-address: applies to --backend ray only"
    if args.command not in ("demo", "eval"):
        return None
    from envs.evaluate import read_baseline
    from envs.tasks.base import tasks

    missions = tuple(tasks())
    if args.mission not in missions:
        return (
            f"argument mission: unknown mission '{args.mission}'; missions: {', '.join(missions)}"
        )
    if args.servo is not None and not tasks()[args.mission].servo_laws:
        return f"argument --servo: the alignment law is fetch's; {args.mission} takes none"
    if getattr(args, "conditions", None) is not None and args.mission != "fetch":
        return f"argument --conditions: applies to fetch, not to {args.mission}"
    if args.scenario is not None and args.mission != "slip":
        return f"argument --scenario: applies to slip, not to {args.mission}"
    if args.command == "demo":
        return None
    if args.ray_address is not None and args.backend != "ray":
        return "argument --ray-address: applies to --backend ray only"
    if args.baseline is not None:
        base = read_baseline(args.baseline)
        if base.get("mission", args.mission) != args.mission:
            return (
                f"argument --baseline: '{args.baseline}' is a {base['mission']} run; "
                f"expected a {args.mission} one"
            )
    return None


def check_perception_option(args: argparse.Namespace) -> str | None:
    """What is wrong with --perception for the mission (one line), or None; each plug-in
    factory is imported and called once, and what it returns checked against its
    module's Protocol."""
    from envs.tasks.base import tasks
    from servo.perception import is_factory_reference, plugin_module

    task = tasks().get(getattr(args, "mission", "fetch"))
    if task is None:
        return None  # the mission's own check names it
    try:
        spec = task().check_perception(args.perception)
        for module, source in spec.items():
            if is_factory_reference(source):
                plugin_module(module, source)
    except ServoError as exc:
        return f"argument --perception: {exc}"
    return None
