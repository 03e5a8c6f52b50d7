"""Reader of ViSP ``.cao`` object models (format V1) into a :class:`Wireframe`."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from servo.errors import ModelError
from servo.geometry.se3 import so3_exp
from servo.pose.wireframe import Wireframe

# load("part.cao", t=[x; y; z], tu=[a; b; c]): a part placed in the model's frame [m, rad]
_LOAD = re.compile(r'^\s*load\(\s*"([^"]+)"\s*((?:,\s*\w+\s*=\s*\[[^\]]*\]\s*)*)\)')
_ARG = re.compile(r"(\w+)\s*=\s*\[([^\]]*)\]")


def _cao_numbers(path: Path):
    """Numbers of a ``.cao`` file in order, comments (#) and load() lines removed."""
    for line in path.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line and not _LOAD.match(line):
            yield from line.split()


def _vector(path: Path, name: str, text: str) -> np.ndarray:
    """A load() argument ``x; y; z`` (each maybe followed by ``deg`` or ``rad``) as (3,)."""
    values = []
    for item in text.split(";"):
        parts = item.split()
        try:
            value = float(parts[0])
        except (IndexError, ValueError) as exc:
            raise ModelError(f"{path}: malformed load() argument {name}=[{text}]") from exc
        unit = parts[1] if len(parts) > 1 else "rad"
        if unit not in ("deg", "rad") or len(parts) > 2:
            raise ModelError(f"{path}: unit {unit!r} in {name}=[{text}]; expected deg or rad")
        values.append(math.radians(value) if unit == "deg" else value)
    if len(values) != 3:
        raise ModelError(f"{path}: {name}=[{text}] needs 3 values, got {len(values)}")
    return np.array(values)


def _loaded_parts(path: Path, parts_dir: Path | None) -> list[tuple[Wireframe, np.ndarray]]:
    """The load() lines of ``path``: (part, (4, 4) pose of the part in the model frame)."""
    out = []
    for line in path.read_text().splitlines():
        match = _LOAD.match(line.split("#", 1)[0])
        if not match:
            continue
        name, args = match.group(1), dict(_ARG.findall(match.group(2)))
        unknown = set(args) - {"t", "tu"}
        if unknown:
            raise ModelError(f"{path}: load() arguments {sorted(unknown)} not supported (t, tu)")
        candidates = [path.parent / name] + ([Path(parts_dir) / name] if parts_dir else [])
        found = next((c for c in candidates if c.is_file()), None)
        if found is None:
            where = " or ".join(str(c) for c in candidates)
            raise ModelError(f"{path}: loaded part {name!r} not found at {where}")
        T = np.eye(4)
        if "tu" in args:
            T[:3, :3] = so3_exp(_vector(path, "tu", args["tu"]))
        if "t" in args:
            T[:3, 3] = _vector(path, "t", args["t"])
        out.append((load_cao(found, parts_dir), T))
    return out


def load_cao(path: str | Path, parts_dir: str | Path | None = None) -> Wireframe:
    """Read a ViSP ``.cao`` model (format V1): points, lines, faces from points, and parts
    placed with ``load("part.cao", t=[x; y; z], tu=[a; b; c])`` (found beside the model
    or in ``parts_dir``; tu an angle-axis vector, rad unless followed by deg).

    Faces given by lines, cylinders and circles are not supported and raise
    ModelError when present (a count other than 0).
    """
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"CAO model not found: {path}")
    tokens = list(_cao_numbers(path))
    parts = _loaded_parts(path, None if parts_dir is None else Path(parts_dir))
    if tokens[:1] == ["V1"] and len(tokens) == 1 and parts:  # only parts
        return _merged(parts, path.stem)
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
    own = Wireframe(vertices, faces, name=path.stem)
    return _merged([(own, np.eye(4)), *parts], path.stem) if parts else own


def _merged(parts: list[tuple[Wireframe, np.ndarray]], name: str) -> Wireframe:
    """One wire-frame of the parts, each (wire-frame, (4, 4) pose in the model frame)."""
    vertices, faces = [], []
    offset = 0
    for part, T in parts:
        vertices.append(part.vertices @ T[:3, :3].T + T[:3, 3])
        faces += [[offset + int(i) for i in face] for face in part.faces]
        offset += len(part.vertices)
    # each part's faces were checked outward about its own centre; the whole need not be
    # convex (four bricks in a ring)
    return Wireframe(np.vstack(vertices), faces, name=name, check_outward=False)
