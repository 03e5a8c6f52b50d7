"""What the missions on a tracked object model share.

:class:`ModelMission` holds the target's model and predefined grasps, the
perception modules, the phase clock (time spent per phase) and the start of
a model track from a detection; :func:`gripper_settled` is the test that
the closing fingers have come to rest; :func:`projected_window` is the box
of the object's points at a pose estimate.
"""

from __future__ import annotations

import enum

import numpy as np

from servo.geometry.se3 import transform_points
from servo.grasp.grasps import predefined_grasps
from servo.interfaces import (
    CameraFrame,
    Detection,
    ModelTracker,
    ObjectDetector,
    PoseInitializer,
    TrackStatus,
)
from servo.objects import object_model

SETTLE_S = 0.6  # the fingers close at least this long before they count as settled [s]
SETTLE_FRAMES = 5  # over this many frames ...
SETTLE_RANGE_M = 5e-4  # ... the opening varies less than this [m]


class ModelMission:
    """The target, its model and grasps, the modules, and the phase clock.

    Args:
        target: prop name (its object model gives size and grasps).
        camera: name of the camera in the observations that sees the object.
        phase: the first phase.
        detector, pose_initializer, model_tracker: perception modules.

    ``durations`` maps a phase's value to the mission time spent in it [s],
    summed over its visits and rounded to the millisecond.
    """

    def __init__(
        self,
        target: str,
        camera: str,
        phase: enum.Enum,
        detector: ObjectDetector,
        pose_initializer: PoseInitializer,
        model_tracker: ModelTracker,
    ) -> None:
        self.target = target
        self.model = object_model(target)
        self.grasps = predefined_grasps(self.model)
        self.detector, self.pose_initializer = detector, pose_initializer
        self.model_tracker = model_tracker
        self.camera = camera
        self.phase = phase
        self.durations: dict[str, float] = {}
        self._t = self._phase_start = 0.0

    def _enter(self, phase: enum.Enum) -> None:
        """Close the current phase's time and start ``phase`` now."""
        key = self.phase.value
        self.durations[key] = round(self.durations.get(key, 0.0) + self._t - self._phase_start, 3)
        self.phase, self._phase_start = phase, self._t

    def _start_model_track(self, frame: CameraFrame, detection: Detection) -> np.ndarray | None:
        """Initialise the pose from ``detection`` and start the model tracker on it.

        Returns T_cam_obj (4, 4): the tracker's refined pose, or the initialiser's own
        where the refinement failed (object partly out of view); None when the
        initialiser found no pose.
        """
        return self._start_model_track_status(frame, detection)[0]

    def _start_model_track_status(
        self, frame: CameraFrame, detection: Detection
    ) -> tuple[np.ndarray | None, bool]:
        """:meth:`_start_model_track`, and whether the tracker started OK on the pose (its
        edges confirm it) rather than LOST (the initialiser's pose kept unconfirmed)."""
        T_cam_obj = self.pose_initializer.initialize(frame, detection)
        if T_cam_obj is None:
            return None, False
        track = self.model_tracker.start(frame, self.target, T_cam_obj)
        if track.status is TrackStatus.LOST:
            return T_cam_obj, False
        return track.T_cam_obj, True


def gripper_settled(t: float, closing_since: float, openings: list[float]) -> bool:
    """The closing fingers are at rest: closing for more than SETTLE_S [s] and the
    opening (one value [m] per frame, ``openings``) steady over the last frames."""
    return (
        t - closing_since > SETTLE_S
        and len(openings) > SETTLE_FRAMES
        and np.ptp(openings[-SETTLE_FRAMES:]) < SETTLE_RANGE_M
    )


def projected_window(
    camera, T_cam_obj: np.ndarray, points_obj: np.ndarray
) -> tuple[float, float, float, float] | None:
    """(u, v, w, h) [px] the box of the object's points (M, 3) [m, object frame] seen at
    T_cam_obj (4, 4), cut to the image; None when it is behind the camera or outside."""
    uv, in_front = camera.project_masked(transform_points(T_cam_obj, points_obj), near=0.02)
    if not np.all(in_front):
        return None
    u0, v0 = np.maximum(uv.min(axis=0), 0.0)
    u1, v1 = np.minimum(uv.max(axis=0), [camera.width, camera.height])
    if u1 - u0 < 2 or v1 - v0 < 2:
        return None
    return float(u0), float(v0), float(u1 - u0), float(v1 - v0)
