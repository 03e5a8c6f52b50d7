"""Motion clips for the capture studio: CMU ASF/AMC motion capture on humanoid_CMU.

dm_control's ``suite.utils.parse_amc.convert`` maps a CMU AMC clip onto the
humanoid_CMU model's joints and resamples it (cubic splines, 120 fps source);
it reads the values of each frame by position, so a file whose segments
differ from the CMU set (another skeleton, a missing or renamed joint) would
be mapped silently wrong. :func:`load_clip` therefore checks every frame's
segment names and value counts against the CMU order first, and turns
missing or malformed files into errors that say what and where.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from servo.errors import ConfigError

MOCAP_FPS = 120.0  # the CMU capture rate
# Segments of a CMU AMC frame, in order, with their number of values.
AMC_SEGMENTS = (
    ("root", 6), ("lowerback", 3), ("upperback", 3), ("thorax", 3), ("lowerneck", 3),
    ("upperneck", 3), ("head", 3), ("rclavicle", 2), ("rhumerus", 3), ("rradius", 1),
    ("rwrist", 1), ("rhand", 2), ("rfingers", 1), ("rthumb", 2), ("lclavicle", 2),
    ("lhumerus", 3), ("lradius", 1), ("lwrist", 1), ("lhand", 2), ("lfingers", 1),
    ("lthumb", 2), ("rfemur", 3), ("rtibia", 1), ("rfoot", 2), ("rtoes", 1),
    ("lfemur", 3), ("ltibia", 1), ("lfoot", 2), ("ltoes", 1),
)  # fmt: skip


@dataclass(frozen=True)
class MotionClip:
    """A clip resampled for the camera rate.

    Attributes:
        name: the clip's file stem (e.g. ``35_01``).
        qpos: (T, nq) humanoid_CMU joint positions per frame (root position
            [m], root quaternion (w, x, y, z), 56 hinge angles [rad]).
        fps: frames per second of ``qpos``.
    """

    name: str
    qpos: np.ndarray
    fps: float

    @property
    def n_frames(self) -> int:
        return len(self.qpos)

    @property
    def duration_s(self) -> float:
        return self.n_frames / self.fps

    def stretch(self, start: int, frames: int) -> MotionClip:
        """Frames ``start`` .. ``start + frames - 1`` (at ``fps``); ConfigError naming the
        clip when it is shorter than that (never cut silently)."""
        if start < 0 or frames < 1:
            raise ConfigError(f"clip '{self.name}': need start >= 0 and frames >= 1")
        if start + frames > self.n_frames:
            raise ConfigError(
                f"clip '{self.name}' has {self.n_frames} frames at {self.fps:g} fps; frames "
                f"{start}..{start + frames - 1} were asked for"
            )
        return MotionClip(self.name, self.qpos[start : start + frames].copy(), self.fps)

    def centred(self) -> MotionClip:
        """The clip moved on the floor so that its root's path is centred on the origin."""
        q = self.qpos.copy()
        xy = q[:, :2]
        q[:, :2] -= (xy.min(axis=0) + xy.max(axis=0)) / 2
        return MotionClip(self.name, q, self.fps)


def check_amc(path: str | Path) -> int:
    """Check an AMC file's frames against the CMU segments; the number of frames.

    Raises ConfigError naming the file, the frame and the segment at fault.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"motion clip '{path}' not found")
    frame, expected, n_frames = None, 0, 0
    for line_no, raw in enumerate(path.read_text(errors="replace").splitlines(), 1):
        line = raw.strip()
        if not line or line.startswith(("#", ":")):
            continue
        tokens = line.split()
        if len(tokens) == 1 and tokens[0].isdigit():
            if frame is not None and expected != len(AMC_SEGMENTS):
                missing = AMC_SEGMENTS[expected][0]
                raise ConfigError(f"{path.name}: frame {frame} ends before segment '{missing}'")
            frame, expected = int(tokens[0]), 0
            n_frames += 1
            if frame != n_frames:
                raise ConfigError(
                    f"{path.name}: frame numbers must count from 1; line {line_no} says {frame}"
                )
            continue
        if frame is None:
            raise ConfigError(f"{path.name}: line {line_no} comes before frame 1: '{line[:40]}'")
        if expected >= len(AMC_SEGMENTS):
            raise ConfigError(
                f"{path.name}: frame {frame} has an extra segment '{tokens[0]}' (line {line_no})"
            )
        name, count = AMC_SEGMENTS[expected]
        if tokens[0] != name:
            known = {n for n, _ in AMC_SEGMENTS}
            what = "unknown joint" if tokens[0] not in known else "joint out of order"
            raise ConfigError(
                f"{path.name}: frame {frame}, line {line_no}: {what} '{tokens[0]}', "
                f"expected '{name}'"
            )
        if len(tokens) - 1 != count:
            raise ConfigError(
                f"{path.name}: frame {frame}, segment '{name}' has {len(tokens) - 1} values, "
                f"expected {count}"
            )
        try:
            values = [float(v) for v in tokens[1:]]
        except ValueError as exc:
            raise ConfigError(f"{path.name}: frame {frame}, segment '{name}': {exc}") from exc
        if not np.all(np.isfinite(values)):
            raise ConfigError(f"{path.name}: frame {frame}, segment '{name}' is not finite")
        expected += 1
    if n_frames == 0:
        raise ConfigError(f"{path.name}: no frames (is it an AMC file?)")
    if expected != len(AMC_SEGMENTS):
        raise ConfigError(
            f"{path.name}: frame {frame} ends before segment '{AMC_SEGMENTS[expected][0]}'"
        )
    return n_frames


def load_clip(path: str | Path, physics, fps: float = 20.0) -> MotionClip:
    """A CMU AMC clip as humanoid_CMU joint positions at ``fps`` frames per second.

    physics: a dm_control Physics of a model with humanoid_CMU's joint names
    (the capture studio's). At least 4 source frames are needed (the splines).
    """
    from dm_control.suite.utils import parse_amc

    if not (1.0 <= fps <= MOCAP_FPS):
        raise ConfigError(f"fps must be in [1, {MOCAP_FPS:g}], got {fps}")
    n = check_amc(path)
    if n < 4:
        raise ConfigError(f"{Path(path).name}: {n} frames; the resampling needs at least 4")
    converted = parse_amc.convert(str(path), physics, 1.0 / fps)
    qpos = np.ascontiguousarray(np.asarray(converted.qpos).T)
    if qpos.shape[1] != physics.model.nq or not np.all(np.isfinite(qpos)):
        raise ConfigError(
            f"{Path(path).name}: converted to {qpos.shape[1]} joint positions, the model has "
            f"{physics.model.nq}"
        )
    return MotionClip(Path(path).stem, qpos, float(fps))
