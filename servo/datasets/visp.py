"""ViSP's sequence files: camera ``.xml``, ``.init`` points, ``.pos`` poses, and videos.

* :func:`read_visp_camera` — the ``<camera>`` block of a ViSP model-tracker
  settings file (``px, py, u0, v0``, and the image size when it is given) as a
  :class:`servo.geometry.CameraModel` (no distortion, as ViSP's perspective model
  without it);
* :func:`read_init_points` — a ``.init`` file: the number of points, then one
  ``X Y Z`` [m] per line in the object frame, ``#`` comments;
* :func:`read_pose_file` — a ``.pos`` file, ViSP's ``vpPoseVector``: ``tx ty tz
  θux θuy θuz`` [m, rad] (one number per line or on one line) -> T (4, 4);
* :func:`pose_from_points` — T_cam_obj from the init points and where they are in
  the image (PnP), the way a ViSP tracker is initialised by clicking them;
* :func:`read_video` — the frames of a video file as RGB arrays (OpenCV);
* :func:`load_visp_sequence` — a ViSP model-tracking folder (``NAME.cao``,
  ``NAME.init``, ``NAME.xml``, ``NAME.mp4``) with the image positions of its init
  points: frames, camera, wire-frame and the first frame's pose.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from servo.errors import ServoError
from servo.geometry.camera import CameraModel
from servo.geometry.se3 import so3_exp


class VispFormatError(ServoError, ValueError):
    """A ViSP file that does not read as its format says."""


def _numbers(path: Path) -> list[float]:
    if not path.is_file():
        raise VispFormatError(f"no file '{path}'")
    values = []
    for line in path.read_text().splitlines():
        for token in line.split("#", 1)[0].split():
            try:
                values.append(float(token))
            except ValueError as exc:
                raise VispFormatError(f"{path}: '{token}' is not a number") from exc
    return values


def read_visp_camera(
    path: str | Path, width: int | None = None, height: int | None = None
) -> CameraModel:
    """The camera of a ViSP settings file; ``width``/``height`` [px] where the file
    gives no image size (the video's)."""
    path = Path(path)
    try:
        camera = ET.parse(path).getroot().find("camera")
    except (ET.ParseError, FileNotFoundError) as exc:
        raise VispFormatError(f"'{path}' is not a ViSP settings file: {exc}") from exc
    if camera is None:
        raise VispFormatError(f"'{path}' has no <camera> block")

    def value(tag: str, default=None) -> float:
        node = camera.find(tag)
        if node is None or not (node.text or "").strip():
            if default is None:
                raise VispFormatError(f"'{path}': <camera> has no <{tag}>")
            return default
        return float(node.text)

    w = int(value("width", width or -1))
    h = int(value("height", height or -1))
    if w <= 0 or h <= 0:
        raise VispFormatError(f"'{path}' gives no image size: pass width and height")
    px, py, u0, v0 = value("px"), value("py"), value("u0"), value("v0")
    K = np.array([[px, 0.0, u0], [0.0, py, v0], [0.0, 0.0, 1.0]])
    return CameraModel(K, w, h)


def read_init_points(path: str | Path) -> np.ndarray:
    """(N, 3) [m] the object-frame points of a ``.init`` file."""
    path = Path(path)
    values = _numbers(path)
    if not values or values[0] != int(values[0]) or values[0] < 1:
        raise VispFormatError(f"{path}: expected the number of points first")
    n = int(values[0])
    if len(values) - 1 != 3 * n:
        raise VispFormatError(f"{path}: {n} points need {3 * n} coordinates, got {len(values) - 1}")
    return np.array(values[1:]).reshape(n, 3)


def read_pose_file(path: str | Path) -> np.ndarray:
    """T (4, 4) of a ``.pos`` file (``tx ty tz θux θuy θuz``, metres and radians)."""
    path = Path(path)
    values = _numbers(path)
    if len(values) != 6:
        raise VispFormatError(f"{path}: a pose is 6 numbers (t, θu), got {len(values)}")
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = so3_exp(np.array(values[3:])), values[:3]
    return T


def pose_from_points(
    points_obj: np.ndarray, points_px: np.ndarray, camera: CameraModel
) -> np.ndarray:
    """T_cam_obj (4, 4) from N >= 4 object points (N, 3) [m] seen at ``points_px`` (N, 2)."""
    X = np.asarray(points_obj, dtype=np.float64)
    uv = np.asarray(points_px, dtype=np.float64)
    if X.ndim != 2 or X.shape[1] != 3 or uv.shape != (len(X), 2) or len(X) < 4:
        raise VispFormatError(
            f"pose_from_points: need (N >= 4, 3) and (N, 2), got {X.shape}, {uv.shape}"
        )
    K = np.asarray(camera.K, float)
    ok, rvec, tvec = cv2.solvePnP(X, uv, K, None, flags=cv2.SOLVEPNP_SQPNP)  # any N >= 3
    if ok:  # then Levenberg-Marquardt on the reprojection error
        rvec, tvec = cv2.solvePnPRefineLM(X, uv, K, None, rvec, tvec)
    if not ok:
        raise VispFormatError("pose_from_points: PnP found no pose")
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = cv2.Rodrigues(rvec)[0], tvec.ravel()
    return T


def read_video(path: str | Path, max_frames: int | None = None) -> np.ndarray:
    """(N, H, W, 3) uint8 RGB frames of a video file (its first ``max_frames``)."""
    path = Path(path)
    if not path.is_file():
        raise VispFormatError(f"no video '{path}'")
    cap = cv2.VideoCapture(str(path))
    frames = []
    try:
        while max_frames is None or len(frames) < max_frames:
            ok, bgr = cap.read()
            if not ok:
                break
            frames.append(bgr[..., ::-1].copy())
    finally:
        cap.release()
    if not frames:
        raise VispFormatError(f"'{path}': no frame could be decoded")
    return np.array(frames)


@dataclass(frozen=True)
class VispSequence:
    """A ViSP model-tracking sequence.

    Attributes:
        name: the files' stem (``cube`` for ``cube.cao``, ...).
        images: (N, H, W, 3) uint8 RGB frames.
        camera: intrinsics from ``NAME.xml`` at the frames' size.
        model: the wire-frame of ``NAME.cao`` (a servo.pose.Wireframe).
        T0_cam_obj: (4, 4) the object's pose in frame 0 by PnP from the init points.
    """

    name: str
    images: np.ndarray
    camera: CameraModel
    model: object
    T0_cam_obj: np.ndarray


def load_visp_sequence(
    folder: str | Path,
    init_px: str | Path,
    name: str | None = None,
    parts_dir: str | Path | None = None,
    max_frames: int | None = None,
) -> VispSequence:
    """The ViSP sequence in ``folder`` (files ``NAME.cao``, ``.init``, ``.xml``, ``.mp4``;
    ``name`` defaults to the stem of the folder's one ``.cao``), started from the init
    points' image positions in frame 0 (``init_px``: one ``u v`` [px] per line, in the
    ``.init`` file's order; ViSP's tracker asks for them by clicks). ``parts_dir``: where
    parts the model ``load()``s are found, when not beside it."""
    from servo.pose.cao import load_cao

    folder = Path(folder)
    if not folder.is_dir():
        raise VispFormatError(f"no ViSP sequence folder '{folder}'")
    if name is None:
        models = sorted(folder.glob("*.cao"))
        if len(models) != 1:
            raise VispFormatError(
                f"{folder}: expected one .cao model to name the sequence, found "
                f"{[m.name for m in models]}; give name="
            )
        name = models[0].stem
    images = read_video(folder / f"{name}.mp4", max_frames)
    h, w = images.shape[1:3]
    camera = read_visp_camera(folder / f"{name}.xml", w, h)
    model = load_cao(folder / f"{name}.cao", parts_dir)
    pixels = np.array(_numbers(Path(init_px))).reshape(-1, 2)
    T0 = pose_from_points(read_init_points(folder / f"{name}.init"), pixels, camera)
    return VispSequence(name, images, camera, model, T0)
