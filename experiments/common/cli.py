"""The command line every experiment starts from: ``--out``, ``--seed`` and ``--quick``."""

from __future__ import annotations

import argparse
from pathlib import Path


def experiment_parser(
    name: str,
    doc: str | None,
    quick: str,
    *,
    seed: int | str = 0,
    seed_help: str = "the seed of the experiment's random draws",
    seed_aliases: tuple[str, ...] = (),
    out: str | None = None,
) -> argparse.ArgumentParser:
    """A parser with the options every experiment has; the script adds its own.

    Args:
        name: the script's module name; ``--out`` defaults to ``runs/<name>``.
        doc: the script's docstring (the ``--help`` text, kept as written).
        quick: what ``--quick`` shrinks the run to (a smoke run small enough for CI).
        seed: ``--seed``'s default; a string ("0,1,2") makes it a list of seeds, one run
            each, ``args.seeds`` (``--seeds`` is its other spelling).
        seed_help: what ``--seed`` seeds in this script.
        seed_aliases: older spellings of ``--seed`` the script still accepts.
        out: ``--out``'s default when it is not ``runs/<name>``.
    """
    ap = argparse.ArgumentParser(
        description=doc, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument(
        "--out",
        type=Path,
        default=Path(out or f"runs/{name}"),
        help="folder the tables and figures are written to",
    )
    if isinstance(seed, str):
        ap.add_argument(
            "--seed", "--seeds", *seed_aliases, dest="seeds", type=seed_list, default=seed,
            help=f"{seed_help}, comma-separated: one run each",
        )  # fmt: skip
    else:
        ap.add_argument("--seed", *seed_aliases, type=int, default=seed, help=seed_help)
    ap.add_argument("--quick", action="store_true", help=f"a smoke run (CI size): {quick}")
    return ap


def seed_list(text: str) -> list[int]:
    """Seeds written ``"0,1,2"`` -> [0, 1, 2]; SystemExit naming a part that is no integer."""
    try:
        return [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise SystemExit(f"seeds {text!r}: expected integers separated by commas") from None


def add_clip_options(
    ap: argparse.ArgumentParser, clips: str, frames: int, frames_help: str = "frames a clip"
) -> None:
    """The options of a script that plays motion clips in the capture studio: ``--clips``
    (comma-separated names or ``.amc`` paths, see :func:`experiments.common.data.clip_paths`),
    ``--frames``, ``--fps`` and ``--mocap`` (the clips' folder;
    resolve it with :func:`experiments.common.data.required_data`)."""
    ap.add_argument(
        "--clips",
        default=clips,
        help="motion clips, comma-separated: names in --mocap or .amc paths",
    )
    ap.add_argument("--frames", type=int, default=frames, help=frames_help)
    ap.add_argument("--fps", type=float, default=20.0, help="frames a second the clips play at")
    ap.add_argument(
        "--mocap", type=Path, default=None, help="the clips' folder (default: data's cmu_mocap)"
    )
