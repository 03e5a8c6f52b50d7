"""Camera geometry: MuJoCo camera -> OpenCV pinhole model and pose.

MuJoCo cameras look along their -z axis with y up; OpenCV cameras look along
+z with y down. :func:`opencv_from_mujoco_rotation` is the one place where
the axes are converted (docs/design.md); everything else uses OpenCV frames.
"""

from __future__ import annotations

import mujoco
import numpy as np

from servo.errors import ModelError
from servo.geometry.camera import CameraModel

# Columns: OpenCV camera axes expressed in the MuJoCo camera frame.
_R_MJCAM_CVCAM = np.diag([1.0, -1.0, -1.0])


def opencv_from_mujoco_rotation(R_world_mjcam: np.ndarray) -> np.ndarray:
    """Rotation (3, 3) of the OpenCV camera frame from that of a MuJoCo camera."""
    return np.asarray(R_world_mjcam, dtype=float).reshape(3, 3) @ _R_MJCAM_CVCAM


def mujoco_from_opencv_rotation(R_world_cvcam: np.ndarray) -> np.ndarray:
    """Rotation (3, 3) of a MuJoCo camera frame from that of an OpenCV camera."""
    return np.asarray(R_world_cvcam, dtype=float).reshape(3, 3) @ _R_MJCAM_CVCAM.T


def camera_id(model: mujoco.MjModel, name: str) -> int:
    cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, name)
    if cam_id < 0:
        names = [model.camera(i).name for i in range(model.ncam)]
        raise ModelError(f"camera '{name}' not in the model; cameras: {', '.join(names)}")
    return cam_id


def camera_model(model: mujoco.MjModel, cam_id: int, width: int, height: int) -> CameraModel:
    """Pinhole intrinsics of a MuJoCo camera rendered at width x height [px].

    MuJoCo's ``fovy`` is the vertical field of view between the image's outer
    edges, pixels are square and the axis hits the image centre, so
    f = (H/2) / tan(fovy/2) and (cx, cy) = ((W-1)/2, (H-1)/2) in the
    pixel-centre convention.
    """
    if np.any(model.cam_sensorsize[cam_id] > 0):
        raise ModelError(
            f"camera {cam_id}: sensorsize/focal intrinsics are not supported; use fovy"
        )
    return CameraModel.from_fovy(np.deg2rad(model.cam_fovy[cam_id]), width, height)


def camera_pose_world(data: mujoco.MjData, cam_id: int) -> np.ndarray:
    """T_world_cam (4, 4) of the OpenCV frame of camera ``cam_id``."""
    T = np.eye(4)
    T[:3, :3] = opencv_from_mujoco_rotation(data.cam_xmat[cam_id])
    T[:3, 3] = data.cam_xpos[cam_id]
    return T
