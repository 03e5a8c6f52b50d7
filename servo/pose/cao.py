"""Reader of ViSP ``.cao`` object models (format V1) into a :class:`Wireframe`."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from servo.errors import ModelError
from servo.pose.wireframe import Wireframe


def _cao_numbers(path: Path):
    """Numbers of a ``.cao`` file in order, comments (#) removed."""
    for line in path.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            yield from line.split()


def load_cao(path: str | Path) -> Wireframe:
    """Read a ViSP ``.cao`` model (format V1): points, lines and faces from points.

    Faces given by lines, cylinders and circles are not supported and raise
    ModelError when present (a count other than 0).
    """
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"CAO model not found: {path}")
    tokens = list(_cao_numbers(path))
    if not tokens or tokens[0] != "V1":
        raise ModelError(f"{path}: not a ViSP .cao V1 file (first token {tokens[:1]})")
    pos = 1

    def take(n: int, what: str) -> list[float]:
        nonlocal pos
        if pos + n > len(tokens):
            raise ModelError(f"{path}: file ends inside {what}")
        try:
            values = [float(x) for x in tokens[pos : pos + n]]
        except ValueError as exc:
            raise ModelError(f"{path}: malformed {what}: {exc}") from exc
        pos += n
        return values

    n_points = int(take(1, "point count")[0])
    vertices = np.array(take(3 * n_points, "points")).reshape(-1, 3)
    n_lines = int(take(1, "line count")[0])
    take(2 * n_lines, "lines")
    n_line_faces = int(take(1, "line-face count")[0])
    if n_line_faces:
        raise ModelError(f"{path}: faces from lines are not supported")
    n_faces = int(take(1, "face count")[0])
    faces = []
    for _ in range(n_faces):
        k = int(take(1, "face size")[0])
        faces.append([int(i) for i in take(k, "face vertex indices")])
    for what in ("cylinder", "circle"):
        if pos < len(tokens) and int(take(1, f"{what} count")[0]) != 0:
            raise ModelError(f"{path}: {what}s are not supported")
    return Wireframe(vertices, faces, name=path.stem)
