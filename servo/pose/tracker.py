"""Edge-based model tracker with a 12-state pose filter [004 §5] [004 Fig. 10].

Per frame: predict the pose [004 §5.1] [004 eqs. 26–29], find the visible edges of the
wire-frame and project them [004 §5.3], place tracking nodes at regular image
intervals along them (:mod:`servo.pose.nodes`), search each node's normal for the
nearest edge-strength maximum (:mod:`servo.pose.moving_edges`), and refine the pose
from the normal distances by robust Gauss-Newton in se(3) (Drummond-Cipolla,
:mod:`servo.pose.estimator`); the refined pose is the filter's measurement. A few
passes per frame (search, fit, search again from the refined pose with a shorter
range) follow larger motions.

The filter runs in the robot's base frame when frames carry the camera pose
(eye-in-hand: the arm's motion is known from kinematics and compensated in the
prediction); with T_base_cam = identity it is the paper's camera-frame filter. Which
frames are refused, and when the track is lost for good, is :mod:`servo.pose.health`.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from servo.errors import ConfigError
from servo.geometry.camera import CameraModel
from servo.geometry.se3 import adjoint, invert, so3_log, transform
from servo.interfaces import CameraFrame, ModelTrack, TrackStatus
from servo.objects import object_model
from servo.pose.contrast import ContrastMemory
from servo.pose.estimator import fit_pose
from servo.pose.filter import PoseFilter
from servo.pose.health import (
    Measurement,
    TrackHealth,
    acceptable,
    matched_nodes,
    projection_error_deg,
)
from servo.pose.moving_edges import search_along_normals, search_image
from servo.pose.nodes import Nodes, project_nodes
from servo.pose.tracker_config import EdgeTrackerConfig
from servo.pose.wireframe import Wireframe, wireframe_for


class EdgeModelTracker:
    """ModelTracker by edges [004 §5]: start from a pose, then update per frame.

    Args:
        config: tracker parameters.
        models: wire-frames by label; labels not given are built from the
            prop catalogue (:func:`servo.objects.object_model`).
    """

    def __init__(
        self, config: EdgeTrackerConfig | None = None, models: dict[str, Wireframe] | None = None
    ) -> None:
        self.config = config or EdgeTrackerConfig()
        self._models = dict(models or {})
        self.filter = PoseFilter(self.config.filter)
        self.label: str | None = None
        self.wireframe: Wireframe | None = None
        self.last: Measurement | None = None
        self._contrast = ContrastMemory()  # see keep_polarity (start() sets it per model)
        self.health = TrackHealth(self.config)
        self._t: float | None = None
        self._faces_seen: np.ndarray | None = None  # (F,) at the last accepted frame

    def _wireframe(self, label: str) -> Wireframe:
        if label not in self._models:
            self._models[label] = wireframe_for(object_model(label), self.config.print_lines)
        return self._models[label]

    # ----------------------------------------------------------------- protocol
    def start(self, frame: CameraFrame, label: str, T_cam_obj: np.ndarray) -> ModelTrack:
        """Refine ``T_cam_obj`` (4, 4) on ``frame`` and start tracking ``label``."""
        T = np.asarray(T_cam_obj, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise ConfigError(f"start: T_cam_obj must be a finite (4, 4) pose, got {T}")
        if T[2, 3] <= 0:
            raise ConfigError(f"start: the object must be in front of the camera, z = {T[2, 3]}")
        self.label = label
        self.wireframe = self._wireframe(label)
        self.health.reset()
        self._faces_seen = None
        self._contrast = ContrastMemory(view_relative=self.wireframe.spin_free)
        m, T = self._start_measure(frame, T)  # T: the pose it started from, maybe turned
        dT = invert(T) @ m.T_cam_obj
        if self.wireframe.spin_free:  # the turn of the axis; the spin about it is free
            turned = math.acos(float(np.clip(dT[2, 2], -1.0, 1.0)))
        else:
            turned = float(np.linalg.norm(so3_log(dT[:3, :3])))
        if np.linalg.norm(dT[:3, 3]) > self.config.max_start_correction_m or turned > math.radians(
            self.config.max_start_correction_deg
        ):
            m = m._replace(T_cam_obj=T, ok=False)  # the refinement ran off: keep the given pose
        self.filter.reset(frame.T_base_cam @ m.T_cam_obj)
        self._t = frame.t
        return self._track(m, frame)

    def _start_measure(self, frame: CameraFrame, T: np.ndarray) -> tuple[Measurement, np.ndarray]:
        """The first frame's refinement from T, and the pose it started from (T, or T turned).

        From T, coarse to fine where the object is big enough (start_levels) and on the
        full image alone, keeping the one with the smaller projection error.

        With printed lines, from T and from T turned half-way round its z axis, which
        the box's edges cannot tell from it (an initialiser by appearance or edges
        may return either), keeping the one whose printed lines lie on image edges the
        most. (The half-turns about x and y, symmetries too, would stand a prop on its
        head: the initialiser's up direction is kept.)
        """
        c = self.config
        levels = self._start_levels(frame, T)
        given = self.measure(frame, T, c.start_passes, coarse_levels=levels)
        if levels:  # close up, the blurred print can pull the coarse passes off a good pose
            fine = self.measure(frame, T, c.start_passes)
            if fine.ok and (not given.ok or fine.projection_error_deg < given.projection_error_deg):
                given = fine
        turns = self.wireframe.symmetries
        turns = turns[turns[:, 2, 2] > 0][1:] if len(self.wireframe.print_lines) else turns[:0]
        if not len(turns):
            return given, T
        intensities = search_image(frame.image)
        share, nodes = self._print_alignment(intensities, frame, given.T_cam_obj)
        best = (given, T)
        for R in turns:
            S = transform(R, np.zeros(3))
            m = self.measure(frame, T @ S, c.start_passes, coarse_levels=levels)
            if not m.ok:
                continue
            turned_share, turned_nodes = self._print_alignment(intensities, frame, m.T_cam_obj)
            # the turn only where the print says so clearly: both sides of a box may carry
            # the same print, and far away a few nodes decide nothing
            if (
                min(nodes, turned_nodes) >= c.min_print_turn_nodes
                and turned_share >= share + c.min_print_turn_gain
            ) or not given.ok:
                best, share, nodes = (m, T @ S), turned_share, turned_nodes
        return best

    def _print_alignment(
        self, intensities: np.ndarray, frame: CameraFrame, T: np.ndarray
    ) -> tuple[float, int]:
        """(share, count): of the printed lines' nodes projected at T, the share with an
        image edge found within 0.5 px along their normal (searched 2 px either side)."""
        c = self.config
        nodes = self._nodes(T, frame.camera, frame.occluders, keep_faces=False)
        printed = nodes.edge_id >= self.wireframe.first_print_id
        if not printed.any():
            return 0.0, 0
        m = search_along_normals(
            intensities, nodes.pixels[printed], nodes.normals[printed], 2, c.gradient_threshold
        )
        on_edge = m.found & (np.abs(m.distance) <= 0.5)
        return float(on_edge.mean()), int(printed.sum())

    def update(self, frame: CameraFrame) -> ModelTrack:
        """Track into ``frame``: predict, measure, correct."""
        if self.wireframe is None:
            raise ConfigError("update called before start")
        dt = frame.t - self._t if self._t is not None and frame.t > self._t else 0.04
        self._t = frame.t
        T_cam_pred = invert(frame.T_base_cam) @ self.filter.predict(dt)
        if T_cam_pred[2, 3] <= 0.05 or self.health.given_up:
            return self._lost(T_cam_pred)  # LOST until start() re-initialises
        m = self.measure(frame, T_cam_pred, self.config.passes)
        if m.ok:
            Ad = adjoint(frame.T_base_cam)
            cov = self.config.covariance_scale * Ad @ m.fit.covariance @ Ad.T
            gate = self.config.innovation_gate
            spin_free = self.wireframe.spin_free
            T_base_obj = frame.T_base_cam @ m.T_cam_obj
            if self.filter.update(T_base_obj, cov, gate, spin_free) is None:
                m = m._replace(ok=False)  # inconsistent with the motion: an outlier frame
            elif self.health.failed_frames:  # re-acquired: the velocity it coasted on is stale
                self.filter.reset(T_base_obj)
        if self.health.drifted(m.ok, m.projection_error_deg):  # locked onto another outline
            m = m._replace(ok=False)
        return self._track(m, frame)

    # ---------------------------------------------------------------- internals
    def _track(self, m: Measurement, frame: CameraFrame) -> ModelTrack:
        self.last = m
        confirmed = self.health.confirm(m.ok, m.projection_error_deg)
        self.health.record(confirmed)
        if not m.ok:
            return ModelTrack(m.T_cam_obj, np.eye(6), TrackStatus.LOST)
        if not confirmed or not self.health.in_ok_band(m.match_share, m.projection_error_deg):
            # accepted, followed by the filter, not (yet, or now) trusted
            T_cam_obj = invert(frame.T_base_cam) @ self.filter.pose
            return ModelTrack(T_cam_obj, m.fit.covariance, TrackStatus.LOST)
        if self.config.keep_polarity:
            self._remember_contrast(m)
        # the faces visible where the frame's last pass projected the model (its fit then
        # moves the pose by a fraction of a pixel)
        self._faces_seen = m.nodes.faces_visible
        T_cam_obj = invert(frame.T_base_cam) @ self.filter.pose
        return ModelTrack(T_cam_obj, m.fit.covariance, TrackStatus.OK)

    def face_width_thresholds(self) -> float | np.ndarray:
        """The narrowest each face may be to be visible [px]: min_face_width_px, or
        keep_face_width_px for the faces visible in the last accepted frame ((F,) then)."""
        c = self.config
        if self._faces_seen is None:  # none accepted since start(), or no faces (cylinders)
            return c.min_face_width_px
        return np.where(self._faces_seen, c.keep_face_width_px, c.min_face_width_px)

    def _lost(self, T_cam_obj: np.ndarray) -> ModelTrack:
        return ModelTrack(T_cam_obj, np.eye(6), TrackStatus.LOST)

    def _start_levels(self, frame: CameraFrame, T_cam_obj: np.ndarray) -> int:
        """Pyramid levels for the first frame: as configured, while the object stays big enough.

        A level is used only where the object's image is still at least
        ``min_coarse_size_px`` across, or there would be too few nodes to fit.
        """
        c = self.config
        nodes = project_nodes(self.wireframe, T_cam_obj, frame.camera, 2.0, math.pi / 2)
        if len(nodes.pixels) < 2:
            return 0
        size = float(np.max(np.ptp(nodes.pixels, axis=0)))
        levels = 0
        while levels < c.start_levels and size / 2 ** (levels + 1) >= c.min_coarse_size_px:
            levels += 1
        return levels

    def search_range(self, depth_m: float) -> int:
        """s [px] for an object at depth_m [m], inversely proportional to it [004 §5.3]."""
        c = self.config
        return int(
            np.clip(round(c.range_px_m / max(depth_m, 1e-3)), c.min_range_px, c.max_range_px)
        )

    def measure(
        self,
        frame: CameraFrame,
        T_cam_obj: np.ndarray,
        passes: int,
        coarse_levels: int = 0,
    ) -> Measurement:
        """Search-and-fit passes from ``T_cam_obj`` on ``frame`` (no filtering).

        With ``coarse_levels`` > 0 the passes start on an image pyramid
        (Gaussian, halved per level, the camera scaled with it), coarsest
        first with ``coarse_passes`` each: there printed texture is blurred
        away, the outline dominates, and a pixel of search covers 2^level
        pixels of the full image, which widens the basin of the refinement.
        """
        c = self.config
        T = np.array(T_cam_obj, dtype=float)
        image = frame.image
        pyramid = [(image, frame.camera)]
        for _ in range(coarse_levels):
            img, cam = pyramid[-1]
            small = cv2.pyrDown(img)
            K = cam.K.copy()
            K[:2] /= 2.0  # pyrDown: output pixel i is centred on input pixel 2i
            pyramid.append((small, CameraModel(K, small.shape[1], small.shape[0])))
        for level in range(coarse_levels, 0, -1):
            img, cam = pyramid[level]
            intensities = search_image(img)
            for _ in range(c.coarse_passes):
                s = max(round(self.search_range(T[2, 3]) * c.coarse_range_scale), c.min_range_px)
                _, _, fit, _ = self._pass(
                    intensities, cam, T, s, nearest=c.coarse_nearest, occluders=frame.occluders
                )
                if fit is None:
                    break
                T = fit.T_cam_obj
        intensities = search_image(image)
        fit, nodes, found, contrast = None, None, None, None
        for k in range(passes):
            s = self.search_range(T[2, 3]) if k == 0 else c.refine_range_px
            nodes, found, fit, contrast = self._pass(
                intensities, frame.camera, T, s, occluders=frame.occluders, polarity=True
            )
            if fit is None:
                break
            T = fit.T_cam_obj
        if fit is None or len(nodes.pixels) < c.min_nodes:
            return Measurement(T, fit, nodes, found, 0.0, False, contrast)
        share = float(matched_nodes(found, fit).mean())
        error_deg = self.projection_error(intensities, frame, T)
        ok = acceptable(c, share, fit, error_deg, T)
        return Measurement(T, fit, nodes, found, share, ok, contrast, error_deg)

    def projection_error(self, intensities: np.ndarray, frame: CameraFrame, T: np.ndarray) -> float:
        """Mean angle [deg] between the model edges' normals projected at ``T`` and the
        image gradient under them, over the nodes on a gradient (90 with fewer than 6)."""
        nodes = self._nodes(T, frame.camera, frame.occluders)
        return projection_error_deg(intensities, nodes, self.config.gradient_threshold)

    def _nodes(
        self, T: np.ndarray, camera: CameraModel, occluders: tuple = (), keep_faces: bool = True
    ) -> Nodes:
        """The model's tracking nodes at T (project_nodes with the configured spacing and
        face angle); keep_faces: the faces seen at the last accepted frame keep the lower
        width threshold (face_width_thresholds), else min_face_width_px for all."""
        c = self.config
        return project_nodes(
            self.wireframe,
            T,
            camera,
            c.node_spacing_px,
            math.radians(c.max_face_angle_deg),
            occluders=occluders,
            min_face_width_px=self.face_width_thresholds() if keep_faces else c.min_face_width_px,
        )

    def _remember_contrast(self, m: Measurement) -> None:
        """After an accepted frame: the contrast of every node matched with weight > 0.5."""
        if m.contrast is None or m.fit is None:
            return
        matched = np.flatnonzero(matched_nodes(m.found, m.fit))
        camera_obj = invert(m.T_cam_obj)[:3, 3]
        self._contrast.store(m.nodes, matched, m.contrast[matched], camera_obj)

    def _pass(
        self,
        intensities: np.ndarray,
        camera: CameraModel,
        T: np.ndarray,
        s: int,
        nearest: bool = True,
        occluders: tuple = (),
        polarity: bool = False,
    ):
        """One search-and-fit: (nodes, found (N,), fit or None, contrast (N, C) or None).
        polarity: pass over edges of the opposite contrast to the one remembered."""
        c = self.config
        nodes = self._nodes(T, camera, occluders)
        if len(nodes.pixels) < 6:
            return nodes, np.zeros(len(nodes.pixels), dtype=bool), None, None
        expected = (
            self._contrast.recall(nodes, intensities.shape[2], invert(T)[:3, 3])
            if polarity and c.keep_polarity
            else None
        )
        m = search_along_normals(
            intensities,
            nodes.pixels,
            nodes.normals,
            s,
            c.gradient_threshold,
            nearest=nearest,
            expected=expected,
            curvature=nodes.curvature if c.follow_curvature else None,
            min_cosine=c.min_contrast_cosine,
        )
        printed = nodes.edge_id >= self.wireframe.first_print_id
        if printed.any():  # fine alignment only: near their prediction, never on a coarse level
            far = (np.abs(m.distance) > c.print_line_range_px) | (not nearest)
            m = m._replace(found=m.found & ~(printed & far))
        if m.found.sum() < 6:
            return nodes, m.found, None, m.contrast
        f = m.found
        edge_points = nodes.pixels[f] + m.distance[f, None] * nodes.normals[f]
        straight = nodes.edge_id[f] < len(self.wireframe.edges)
        crease = np.where(straight, c.crease_weight, c.rim_crease_weight)
        prior = np.where(nodes.outline[f], 1.0, crease)
        printed = nodes.edge_id[f] >= self.wireframe.first_print_id
        prior = np.where(printed, c.print_line_weight, prior)
        fit = fit_pose(
            camera,
            T,
            nodes.points_obj[f],
            nodes.normals[f],
            edge_points,
            c.robust,
            prior=prior,
            free_axis=self.wireframe.spin_free,
        )
        return nodes, m.found, fit, m.contrast
