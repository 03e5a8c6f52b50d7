"""Appearance-based initial pose of a detected object [004 §5.2].

The detected window is cut out and normalised as the training views were (turned so
that the robot's up is up), the object's eigenspace model gives the pose of the
nearest point of its pose manifold for an object on the optical axis, and that pose
is turned onto the ray through the window's centre (offset compensation) and moved
so that the model's projected box matches the window (:func:`fit_box`). Optionally
several hypotheses are each refined by the edge tracker's first-frame refinement
(the local refinement [004 Fig. 11]) and the best supported is returned (:func:`edge_verifier`).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from servo.errors import ConfigError
from servo.geometry.camera import CameraModel
from servo.geometry.se3 import so3_exp, transform_points
from servo.interfaces import CameraFrame, Detection
from servo.loading import model_for
from servo.objects import object_model
from servo.pose.eigenspace import (
    EigenspacePoseModel,
    crop_around,
    image_roll_of_up,
    rotation_onto_ray,
    window_centre,
    window_size,
)


def fit_box(
    T_cam_obj: np.ndarray,
    outline_obj: np.ndarray,
    camera: CameraModel,
    window: tuple[float, float, float, float],
    iterations: int = 3,
) -> np.ndarray:
    """Move T_cam_obj (rotation kept) so the object's projected box matches ``window``.

    The distance is scaled by the ratio of apparent sizes and the position
    shifted so the box centres coincide: the depth the eigenspace's discrete
    training distances give only coarsely, from the model and the detection.
    outline_obj: (M, 3) [m] points whose convex hull is the object.
    """
    T = np.array(T_cam_obj, dtype=float)
    target_c, target_s = window_centre(window), window_size(window)
    for _ in range(iterations):
        P = transform_points(T, outline_obj)
        if np.any(P[:, 2] <= 0.02):  # too near or behind the camera: leave it
            break
        uv = camera.project(P)
        lo, hi = uv.min(axis=0), uv.max(axis=0)
        box = (lo[0], lo[1], hi[0] - lo[0], hi[1] - lo[1])
        T[:3, 3] *= window_size(box) / target_s  # apparent size ~ 1 / distance
        shift = (
            camera.back_project(target_c[None], T[2, 3])[0]
            - camera.back_project(window_centre(box)[None], T[2, 3])[0]
        )
        T[:3, 3] += shift
    return T


def tilt_deg(T_cam_obj: np.ndarray, R_base_cam: np.ndarray) -> float:
    """The angle [deg] between the object's z axis and the base's vertical."""
    z_base = R_base_cam @ T_cam_obj[:3, 2]
    return float(np.degrees(np.arccos(np.clip(z_base[2], -1.0, 1.0))))


def levelled(T_cam_obj: np.ndarray, R_base_cam: np.ndarray) -> np.ndarray:
    """T_cam_obj with the object's z axis turned onto the base's vertical by the smallest
    rotation about its centre (an upright object keeps its yaw)."""
    z_base = R_base_cam @ T_cam_obj[:3, 2]
    axis = np.cross(z_base, [0.0, 0.0, 1.0])
    angle = np.arctan2(np.linalg.norm(axis), z_base[2])
    if np.linalg.norm(axis) < 1e-12:
        return T_cam_obj.copy()
    turn_base = so3_exp(axis / np.linalg.norm(axis) * angle)
    T = T_cam_obj.copy()
    T[:3, :3] = R_base_cam.T @ turn_base @ R_base_cam @ T_cam_obj[:3, :3]
    return T


class EigenspaceInitializer:
    """PoseInitializer from per-object eigenspace models [004 §5.2].

    Args:
        models: label -> trained EigenspacePoseModel.
        loader: called with a label not in ``models`` to get its model (for
            example envs.training.load_or_train_eigenspace); None: unknown
            labels are an error.
        canonical_roll: turn the crop so the base's up is up (the training
            views have no roll about the optical axis; an eye-in-hand
            camera has).
        verifier: (frame, label, T_cam_obj) -> (refined T_cam_obj, score) or
            None; when given, the interpolated pose and the ``hypotheses``
            nearest training poses are each verified and the best refined
            one returned (see :func:`edge_verifier`: the paper's local
            refinement [004 Fig. 11], applied to several candidates).
        search: where no candidate verifies, the interpolated pose is searched
            about: (turns about the object's z axis [deg], scales of its distance along
            the line of sight), and the best verified one kept -- the eigenspace
            grid's own pose parameters, azimuth and distance, between its samples.
            None, or without a verifier: no search.
        upright_deg: the objects stand upright on a level support (the fetch task's
            table): each candidate is also tried levelled (its z axis turned onto the
            base's vertical, its yaw kept), and a verified pose tilted more than this
            from the vertical [deg] loses to any that is not. None: no such prior.
    """

    def __init__(
        self,
        models: dict[str, EigenspacePoseModel] | None = None,
        loader: Callable[[str], EigenspacePoseModel] | None = None,
        canonical_roll: bool = True,
        verifier: Callable | None = None,
        hypotheses: int = 5,
        search: tuple[tuple[float, ...], tuple[float, ...]] | None = None,
        upright_deg: float | None = None,
    ) -> None:
        self.models = dict(models or {})
        self.loader = loader
        self.canonical_roll = canonical_roll
        self.verifier = verifier
        self.hypotheses = hypotheses
        self.search = search
        self.upright_deg = upright_deg
        self.last_distance = np.nan

    def model(self, label: str) -> EigenspacePoseModel:
        """The model of ``label`` (from the loader on first use)."""
        return model_for(
            self.models, label, self.loader, "eigenspace model", "trained", ConfigError
        )

    def initialize(self, frame: CameraFrame, detection: Detection) -> np.ndarray | None:
        """T_cam_obj (4, 4) of the detected object (None for an empty window)."""
        model = self.model(detection.label)
        window = detection.window
        if not (window[2] > 0 and window[3] > 0):
            return None
        centre = window_centre(window)
        # the robot knows which way is up (the base's z, through T_base_cam): the
        # crop is turned so that up is up, as in the training views, and the
        # pose turned back about the optical axis by the same roll
        up_cam = frame.T_base_cam[:3, :3].T @ np.array([0.0, 0.0, 1.0])
        roll = image_roll_of_up(frame.camera, centre, up_cam) if self.canonical_roll else 0.0
        crop = crop_around(frame.image, window, model.config, roll)
        R = rotation_onto_ray(frame.camera, centre) @ so3_exp(np.array([0.0, 0.0, roll]))
        outline = object_model(detection.label).outline_points(16)

        def placed(T_centred: np.ndarray) -> np.ndarray:
            T = np.eye(4)
            T[:3, :3] = R @ T_centred[:3, :3]
            T[:3, 3] = R @ T_centred[:3, 3]
            return fit_box(T, outline, frame.camera, window)

        T_centred, d = model.query(crop, window_size(window))
        self.last_distance = float(d[0])
        T_init = placed(T_centred)
        if self.verifier is None:
            return T_init
        # Several hypotheses (the interpolated pose and the nearest training
        # poses), each refined against the image's edges: the best supported wins.
        poses, _ = model.hypotheses(crop, window_size(window), self.hypotheses)
        candidates = [T_init, *(placed(P) for P in poses)]
        R_base_cam = frame.T_base_cam[:3, :3]
        if self.upright_deg is not None:
            candidates += [levelled(T, R_base_cam) for T in candidates]
        best, best_key = T_init, (False, -np.inf)

        def verify(poses) -> None:
            """Keep the best verified of ``poses``: upright first (with the prior), then
            the verifier's score."""
            nonlocal best, best_key
            for T in poses:
                verified = self.verifier(frame, detection.label, T)
                if verified is None:
                    continue
                upright = (
                    self.upright_deg is None
                    or tilt_deg(verified[0], R_base_cam) <= self.upright_deg
                )
                if (upright, verified[1]) > best_key:
                    best, best_key = verified[0], (upright, verified[1])

        verify(candidates)
        if best_key[1] > -np.inf or self.search is None:
            return best
        turns_deg, scales = self.search
        if object_model(detection.label).shape == "cylinder":
            turns_deg = ()  # the spin about its axis is free
        verify(searched_poses(T_init, turns_deg, scales))
        return best


def searched_poses(T_cam_obj: np.ndarray, turns_deg, scales) -> list[np.ndarray]:
    """T_cam_obj (4, 4) turned about the object's z axis by each of ``turns_deg`` [deg] and
    moved along the line of sight by each distance factor of ``scales`` (and both), in
    order of the size of the change (turn in units of 10 deg, scale in units of 0.1);
    T_cam_obj itself is not among them."""
    steps = [(a, k) for a in (0.0, *turns_deg) for k in (1.0, *scales) if (a, k) != (0.0, 1.0)]
    steps.sort(key=lambda ak: abs(ak[0]) / 10.0 + abs(ak[1] - 1.0) / 0.1)
    out = []
    for a, k in steps:
        T = np.array(T_cam_obj, dtype=float)
        T[:3, :3] = T[:3, :3] @ so3_exp(np.array([0.0, 0.0, math.radians(a)]))
        T[:3, 3] *= k
        out.append(T)
    return out


def edge_verifier(config=None) -> Callable:
    """A verifier for :class:`EigenspaceInitializer`: the edge tracker's first-frame refinement.

    Returns (refined T_cam_obj, share of matched nodes), or None when the
    refinement is LOST.
    """
    from servo.interfaces import TrackStatus
    from servo.pose.tracker import EdgeModelTracker

    def verify(frame: CameraFrame, label: str, T_cam_obj: np.ndarray):
        tracker = EdgeModelTracker(config)
        track = tracker.start(frame, label, T_cam_obj)
        if track.status is TrackStatus.LOST:
            return None
        return track.T_cam_obj, tracker.last.match_share

    return verify
