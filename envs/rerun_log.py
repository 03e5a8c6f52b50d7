"""A fetch episode as a Rerun recording (``servo demo --rerun episode.rrd``).

One timeline, ``sim_time`` [s], carries per control step:

* ``world/hand_camera``: the hand camera's pose (ground truth) and pinhole, with
  its image under ``world/hand_camera/image`` and, drawn on it, the 2-D tracker's
  window of attention (``.../window``) and the detection (``.../detection``);
* ``world/object/true`` and ``world/object/estimate``: the target's box at its true
  pose and at the mission's estimate (the estimate in the camera frame placed by
  the camera's true pose, so the gap between the two is the estimate's error);
* ``world/gripper_path``: the tool centre point's path so far;
* ``mission/phase`` (a text log entry at each change) and ``mission/pose_error``
  (the servo error [mm] and [deg] while aligning).

Open it with ``rerun episode.rrd`` (``pip install "servo-testbed[rerun]"``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from servo.errors import ServoError
from servo.interfaces import TrackStatus
from servo.objects import object_model

JPEG_QUALITY = 90  # the hand images are stored as JPEG (a raw episode is ~50 MB)


def _rerun():
    try:
        import rerun as rr
    except ImportError as exc:
        raise ServoError(
            "--rerun needs the rerun-sdk package: pip install 'servo-testbed[rerun]'"
        ) from exc
    return rr


def _box_half_sizes(label: str) -> np.ndarray:
    model = object_model(label)
    if model.shape == "box":
        return np.asarray(model.size, dtype=float) / 2
    r, h = model.size
    return np.array([r, r, h / 2])


class RerunRecorder:
    """Logs each control step of a fetch episode into an .rrd file."""

    def __init__(self, path: str | Path, target: str, camera: str = "hand") -> None:
        rr = self.rr = _rerun()
        self.path, self.target, self.camera = Path(path), target, camera
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.rec = rr.RecordingStream("servo-testbed", recording_id=self.path.stem)
        self.rec.save(str(self.path))
        self.half_sizes = _box_half_sizes(target)
        self.path_m: list[np.ndarray] = []
        self.phase = None
        self._pinhole_logged = False
        self.rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)

    def _pose(self, entity: str, T: np.ndarray) -> None:
        self.rec.log(entity, self.rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]))

    def _box(self, entity: str, T: np.ndarray, color) -> None:
        quat = Rotation.from_matrix(T[:3, :3]).as_quat()  # x, y, z, w
        self.rec.log(
            entity,
            self.rr.Boxes3D(
                centers=[T[:3, 3]],
                half_sizes=[self.half_sizes],
                quaternions=[self.rr.Quaternion(xyzw=quat)],
                colors=[color],
            ),
        )

    def log(self, sim, obs, mission) -> None:
        """One step: the observation the mission just acted on and its state."""
        rr, rec = self.rr, self.rec
        rec.set_time("sim_time", duration=float(obs.t))
        frame = obs.frames[self.camera]
        cam = frame.camera
        cam_entity = "world/hand_camera"
        self._pose(cam_entity, sim.T_world_camera(self.camera))
        if not self._pinhole_logged:  # the intrinsics do not change: logged once
            rec.log(
                cam_entity,
                rr.Pinhole(
                    image_from_camera=cam.K,
                    width=cam.width,
                    height=cam.height,
                    camera_xyz=rr.ViewCoordinates.RDF,  # OpenCV: x right, y down, z forward
                ),
                static=True,
            )
            self._pinhole_logged = True
        rec.log(f"{cam_entity}/image", rr.Image(frame.image).compress(jpeg_quality=JPEG_QUALITY))
        track = mission.track
        if track is not None and track.status is not TrackStatus.LOST:
            rec.log(
                f"{cam_entity}/image/window",
                rr.Boxes2D(array=[track.window], array_format=rr.Box2DFormat.XYWH,
                           colors=[(0, 255, 0)], labels=["window of attention"]),
            )  # fmt: skip
        else:
            rec.log(f"{cam_entity}/image/window", rr.Clear(recursive=False))
        if mission.detection is not None:
            d = mission.detection
            rec.log(
                f"{cam_entity}/image/detection",
                rr.Boxes2D(array=[d.window], array_format=rr.Box2DFormat.XYWH,
                           colors=[(255, 200, 0)], labels=[f"{d.label} {d.confidence:.2f}"]),
            )  # fmt: skip
        self._box("world/object/true", sim.T_world_prop(self.target), (60, 200, 60))
        if mission.T_cam_obj is not None:
            T_est = sim.T_world_camera(self.camera) @ mission.T_cam_obj
            self._box("world/object/estimate", T_est, (230, 60, 60))
        self.path_m.append(sim.T_world_tcp()[:3, 3].copy())
        rec.log("world/gripper_path", rr.LineStrips3D([np.array(self.path_m)]))
        if mission.phase is not self.phase:
            self.phase = mission.phase
            rec.log("mission/phase", rr.TextLog(f"phase: {mission.phase.value}"))
        if mission.pose_error is not None:
            e = mission.pose_error
            rec.log(
                "mission/pose_error",
                rr.Scalars([1000 * np.linalg.norm(e[:3]), np.rad2deg(np.linalg.norm(e[3:]))]),
            )

    def close(self) -> None:
        self.rec.flush()
        self.rec.disconnect()
