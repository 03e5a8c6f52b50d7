"""What the human-capture experiments build from the studio and the motion clips.

The person's motion into a clip (:func:`transition`), the library of the clips' poses a
valid-pose SVM trains on (:func:`pose_library`, [002 §6.2]) and the "known joints"
articulated model (:func:`known_joints_model`, [000 §4.2]): built from the simulated
studio and the recorded clips, so they live in ``envs``; the trackers they feed are in
``servo.human``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _quat_slerp(q0: np.ndarray, q1: np.ndarray, s: float) -> np.ndarray:
    """Spherical interpolation between unit quaternions (4,) (w, x, y, z), s in [0, 1]."""
    q0, q1 = q0 / np.linalg.norm(q0), q1 / np.linalg.norm(q1)
    dot = float(np.dot(q0, q1))
    if dot < 0:
        q1, dot = -q1, -dot
    theta = np.arccos(min(dot, 1.0))
    if theta < 1e-6:
        return q0
    return (np.sin((1 - s) * theta) * q0 + np.sin(s * theta) * q1) / np.sin(theta)


def transition(q_from: np.ndarray, q_to: np.ndarray, n: int) -> np.ndarray:
    """(n, nq) poses blending from q_from (frame 0) towards q_to (reached after them),
    smoothstep in time: root position and hinges linearly, root orientation by slerp."""
    out = []
    for k in range(n):
        s = k / n
        s = s * s * (3 - 2 * s)
        q = (1 - s) * q_from + s * q_to
        q[3:7] = _quat_slerp(q_from[3:7], q_to[3:7], s)
        out.append(q)
    return np.array(out)


def pose_library(
    mocap: Path, model, studio, mirror: bool = False, clips: list[Path] | None = None
) -> dict:
    """Clip name -> features (n, k, F) of its poses at 20 fps, for the ``.amc`` files
    ``clips`` (default: every one in the folder ``mocap``): k = 1, or 2 with the pose
    mirrored left for right when ``mirror``
    (``servo.human.constrained.pose_prior.pose_features`` of the body model ``model``)."""
    from envs.motion import load_clip
    from servo.human.constrained.pose_prior import pose_features

    def features(q):
        f = pose_features(model, q)
        return np.stack([f, pose_features(model, q, mirror=True)] if mirror else [f], axis=1)

    return {
        p.stem: features(load_clip(p, studio.physics, fps=20.0).qpos)
        for p in (sorted(Path(mocap).glob("*.amc")) if clips is None else clips)
    }


def known_joints_model(studio, backgrounds):
    """The "known joints" model: the rest pose's CSPs (the studio set to its qpos0),
    labelled and jointed by the body model; backgrounds: camera name -> BackgroundModel."""
    from servo.human.common import VoxelGrid, carve
    from servo.human.sfs import colored_surface_points
    from servo.human.sfs.articulated_model import model_from_body
    from servo.human.sfs.csp import CspConfig

    q_rest = studio.model.qpos0.copy()
    studio.set_pose(q_rest)
    frames = studio.frames()
    names = sorted(frames)
    sils = [backgrounds[n].segment(frames[n].image) for n in names]
    cams = [frames[n].camera for n in names]
    poses = [frames[n].T_base_cam for n in names]
    hull = carve(VoxelGrid.cube((-1.1, -1.1, 0.0), (1.1, 1.1, 2.2), 128), sils, cams, poses)
    config = CspConfig(boundary_step_px=2, near_m=1.5, far_m=4.6, visibility_tolerance_m=0.015)
    images = [frames[n].image for n in names]
    csp = colored_surface_points(images, sils, cams, poses, hull.points(), config)
    return model_from_body(csp, studio.body_model(), q_rest)
