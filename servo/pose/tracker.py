"""Edge-based model tracker with a 12-state pose filter (paper 004 §5, Fig. 10).

Per frame: predict the pose (§5.1), find the visible edges of the wire-frame
and project them (§5.3), place tracking nodes at regular image intervals
along them, search each node's normal for the nearest edge-strength
maximum, and refine the pose from the normal distances by robust
Gauss-Newton in se(3) (Drummond-Cipolla); the refined pose is the filter's
measurement. A few passes per frame (search, fit, search again from the
refined pose with a shorter range) follow larger motions.

The filter runs in the robot's base frame when frames carry the camera pose
(eye-in-hand: the arm's motion is known from kinematics and compensated in
the prediction); with T_base_cam = identity it is the paper's camera-frame
filter. Failure detection: too few nodes, too small a share of them
matching (occlusion, a wrong pose), a large robust residual, or a pose
inconsistent with the motion model -> LOST for that frame; after a few such
frames, or after a run of frames whose edges match but whose projection
error stays high (locked onto another outline), the track stays LOST and
the caller re-initialises (the mission goes back to pose initialisation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import cv2
import numpy as np

from servo.errors import ConfigError
from servo.geometry.boxes import segments_blocked
from servo.geometry.camera import CameraModel
from servo.geometry.se3 import adjoint, invert, so3_log
from servo.interfaces import CameraFrame, ModelTrack, TrackStatus
from servo.objects import object_model
from servo.pose.estimator import PoseFit, fit_pose
from servo.pose.filter import PoseFilter, PoseFilterConfig
from servo.pose.moving_edges import gradient_angles, search_along_normals, search_image
from servo.pose.wireframe import Wireframe, wireframe_for

CONTRAST_CELL_M = 0.005  # places on the model whose edge contrast is remembered (keep_polarity)


@dataclass(frozen=True)
class EdgeTrackerConfig:
    """Parameters of the edge-based model tracker.

    Attributes:
        node_spacing_px: image distance between tracking nodes along an edge.
        range_px_m: search range s = range_px_m / Z [px] (Z the object's depth
            [m]), clipped to [min_range_px, max_range_px] (§5.3: inversely
            proportional to the distance).
        refine_range_px: search range of the passes after the first.
        passes: search-and-fit passes per frame.
        start_passes: full-resolution passes on the first frame (the local
            refinement of the initial pose after the eigenspace
            initialisation, §5.2).
        start_levels: image pyramid levels the first frame's refinement
            starts on (coarse to fine), coarse_passes passes each, taking
            the nearest edge-strength maximum (coarse_nearest) or the strongest,
            over coarse_range_scale times the full-resolution range [coarse
            px]. One level, strongest: a random 1 cm / 5° start converges in
            about 70 % of cases against about 50 % without (measured). A
            level is skipped where the object would be smaller than
            min_coarse_size_px across.
        gradient_threshold: least edge strength (intensity difference of neighbouring
            pixels along the normal) for an edge [levels/px].
        follow_curvature: correct each node's search for the curvature of its
            projected edge (rims): the pixels averaged along the edge lie on a
            straight line, which on a curve puts the found edge inside it
            (:func:`servo.pose.moving_edges.search_along_normals`).
        keep_polarity: remember the contrast (per colour channel, across the
            edge) each place on the model was last matched with, and pass over
            edges of the opposite polarity there (the moving-edges sites'
            contrast test; places are CONTRAST_CELL_M cells of the model).
        min_contrast_cosine: with keep_polarity, an edge is passed over unless
            the cosine between its contrast and the remembered one (colour
            vectors: a change of lighting scales both alike) exceeds this; 0
            passes over the opposite polarity only. 0.5 rejects an occluder's
            edge beside a box's hidden outline (same polarity, another
            colour) and kept the rice package on experiments/model_tracking.py's
            seeds 10-15 where 0 let it drift, but turned the raisin box 12°
            off after an occlusion on seeds 0-5 and lost 3 of 100 fetch
            missions (0: none), so it is off by default (README).
        max_face_angle_deg: faces seen more obliquely are hidden.
        min_face_width_px, keep_face_width_px: a face narrower than min_face_width_px
            in the image is hidden (its edges and their neighbours' would be a few
            pixels apart, :meth:`Wireframe.visible_edges`), except that a face seen at
            the last accepted pose stays until narrower than keep_face_width_px: a
            face about as wide as the threshold otherwise comes and goes from frame
            to frame with the estimate's wobble, and its edges' nodes with it (on
            experiments/model_tracking.py's seeds 0-5 and 10-15 the restarts fell from
            77 to 66 and from 117 to 103 with it, README).
        robust: Tukey M-estimator (False: plain least squares baseline).
        min_nodes: fewer visible nodes in the image -> LOST.
        min_match_share: least share of nodes matched with weight > 0.5.
        max_residual_px: largest robust residual scale before LOST.
        max_projection_error_deg: largest projection error before LOST: the
            mean angle between the projected model edges' normals and the
            image gradient under them, at the fitted pose, over the nodes on a
            gradient (ViSP's projection error: 7-9° median over the frames
            tracked in experiments/model_tracking.py's sequences, 45° on
            average for edges at random to the image's).
        crease_weight: weight of nodes on straight creases between two
            visible faces (outline nodes and rims weigh 1): printed texture
            often runs parallel to a crease, while the outline stands against
            the background.
        rim_crease_weight: the same for the parts of a rim between a visible
            lid and a visible side.
        covariance_scale: factor on the fit's covariance as measurement
            noise of the filter (node errors are correlated along an edge).
        innovation_gate: squared Mahalanobis distance of the measured pose
            from the prediction beyond which a frame is an outlier (LOST).
        drift_projection_error_deg, drift_frames: after ``drift_frames``
            accepted frames in a row whose projection error exceeds
            ``drift_projection_error_deg`` the track is LOST until start():
            the model has locked onto another outline (an occluder of the
            same shape passing in front drags it along), whose edges it
            matches, but not their directions. On experiments/model_tracking.py's
            seeds 0-5 the tracked frames within 1.5 % / 2° of the truth had a
            projection error of 7.9° median, 14.6° at the 99th percentile; a
            run of 8 frames above 18° occurred only on the fruit can that
            followed the bottle 15-20 % of its distance off (README).
        max_coast_frames: after this many consecutive failed frames (each
            reported LOST, the filter coasting on its prediction) the track
            stays LOST until start() is called again.
        max_start_correction_m, max_start_correction_deg: a refinement of the
            initial pose moving it further is rejected (LOST, pose kept).
        filter: pose filter noise levels.
        print_lines: a box's model holds the straight lines of its print too
            (:mod:`servo.pose.print_lines`, from the texture beside its mesh),
            tracked while their face is visible. Without them the raisin box,
            seen along its large faces, took a printed band's border for its
            top/side crease and turned 3-6° off (README).
        print_line_weight: weight of a printed line's nodes (outline nodes 1,
            creases crease_weight): on experiments/model_tracking.py's seeds 0-5
            and 10-15 the raisin box's p95 rotation was 2.06° and 1.51° with 0.3,
            1.72° and 2.42° with 1 (README).
        print_line_range_px: a printed line's node takes an edge only this near its
            prediction, and none on the first frame's coarse levels: the print is
            dense with edges, and from a pose a few centimetres or degrees off (an
            initialiser's) its nodes took other printed edges and pulled the pose
            further off (README).
        min_print_turn_nodes, min_print_turn_gain: start() turns the given pose
            half-way round the box's z axis (which its edges cannot tell from it)
            when, after refining both, an image edge lies within 0.5 px of at least
            min_print_turn_gain more of the turned pose's printed-line nodes, with
            at least min_print_turn_nodes such nodes each
            (a box's two sides may carry the same print; far away a few nodes
            decide nothing).
    """

    node_spacing_px: float = 3.0
    range_px_m: float = 4.0
    min_range_px: int = 4
    max_range_px: int = 16
    refine_range_px: int = 3
    passes: int = 2
    start_passes: int = 4
    start_levels: int = 1
    coarse_passes: int = 3
    coarse_nearest: bool = False
    coarse_range_scale: float = 0.5
    min_coarse_size_px: float = 40.0
    gradient_threshold: float = 6.0
    follow_curvature: bool = True
    keep_polarity: bool = True
    min_contrast_cosine: float = 0.0
    max_face_angle_deg: float = 87.0
    min_face_width_px: float = 4.0
    keep_face_width_px: float = 3.0
    robust: bool = True
    min_nodes: int = 20
    min_match_share: float = 0.3
    max_residual_px: float = 2.5
    max_projection_error_deg: float = 40.0
    covariance_scale: float = 4.0
    crease_weight: float = 0.1
    rim_crease_weight: float = 1.0
    innovation_gate: float = 40.0
    drift_projection_error_deg: float = 18.0
    drift_frames: int = 8
    max_coast_frames: int = 5
    max_start_correction_m: float = 0.05
    max_start_correction_deg: float = 30.0
    filter: PoseFilterConfig = field(default_factory=PoseFilterConfig)
    print_lines: bool = True
    print_line_weight: float = 0.3
    print_line_range_px: float = 3.0
    min_print_turn_nodes: int = 12
    min_print_turn_gain: float = 0.25

    def __post_init__(self) -> None:
        if self.node_spacing_px <= 0 or self.passes < 1 or self.start_passes < 1:
            raise ConfigError("EdgeTrackerConfig: spacing > 0 px and passes >= 1 required")
        if not -1.0 <= self.min_contrast_cosine < 1.0:
            raise ConfigError(
                f"EdgeTrackerConfig.min_contrast_cosine must be in [-1, 1), "
                f"got {self.min_contrast_cosine}"
            )
        if not (
            self.print_line_weight >= 0
            and self.print_line_range_px > 0
            and 0 <= self.min_print_turn_gain <= 1
        ):
            raise ConfigError(
                "EdgeTrackerConfig: need print_line_weight >= 0, print_line_range_px > 0 and "
                f"min_print_turn_gain in [0, 1], got {self.print_line_weight}, "
                f"{self.print_line_range_px}, {self.min_print_turn_gain}"
            )
        if not 0 < self.min_range_px <= self.max_range_px:
            raise ConfigError("EdgeTrackerConfig: need 0 < min_range_px <= max_range_px")
        if not 0 <= self.keep_face_width_px <= self.min_face_width_px:
            raise ConfigError(
                "EdgeTrackerConfig: need 0 <= keep_face_width_px <= min_face_width_px, got "
                f"{self.keep_face_width_px}, {self.min_face_width_px}"
            )


class Nodes(NamedTuple):
    """Tracking nodes: model points (N, 3), pixels (N, 2), unit normals (N, 2), edge, outline,
    and curvature (N,) [1/px]: how the projected edge bends towards its normal (None: straight);
    faces_visible (F,) bool: the model's faces visible from the pose they were projected at
    (None: a model without faces).
    """

    points_obj: np.ndarray
    pixels: np.ndarray
    normals: np.ndarray
    edge_id: np.ndarray
    outline: np.ndarray
    curvature: np.ndarray | None = None
    faces_visible: np.ndarray | None = None


class Measurement(NamedTuple):
    """One frame's edge measurement: the fitted pose, its nodes and the health figures."""

    T_cam_obj: np.ndarray
    fit: PoseFit | None
    nodes: Nodes
    found: np.ndarray  # (N,) edge found along the normal
    match_share: float  # share of nodes found with weight > 0.5
    ok: bool
    contrast: np.ndarray | None = None  # (N, C) of the edges found (moving_edges.EdgeMatches)
    projection_error_deg: float = float("nan")  # see EdgeTrackerConfig.max_projection_error_deg


def project_nodes(
    wireframe: Wireframe,
    T_cam_obj: np.ndarray,
    camera: CameraModel,
    spacing_px: float,
    max_face_angle: float,
    margin_px: float = 2.0,
    occluders: tuple = (),
    min_face_width_px: float | np.ndarray = 4.0,
) -> Nodes:
    """Tracking nodes of the visible model edges that fall inside the image.

    A node's curvature is that of the projected edge at it, signed along its
    normal: the second derivative of the image point with respect to image
    arc length, dotted with the normal (an ellipse seen from outside: negative
    along its outward normal, 1 / its radius of curvature in px).

    occluders: known boxes in the camera frame (CameraFrame.occluders); the
    nodes they hide from the camera are left out.
    min_face_width_px: a number, or one per face (F,) (Wireframe.visible_samples).
    """
    s = wireframe.visible_samples(
        T_cam_obj, camera, spacing_px, max_face_angle, min_face_width_px=min_face_width_px
    )
    R, t = T_cam_obj[:3, :3], T_cam_obj[:3, 3]
    if len(s.points_obj) == 0:
        z2, z3 = np.zeros((0, 2)), np.zeros((0, 3))
        no_int, no_bool = np.zeros(0, dtype=int), np.zeros(0, dtype=bool)
        return Nodes(z3, z2, z2, no_int, no_bool, np.zeros(0), s.faces_visible)
    P = s.points_obj @ R.T + t
    uv = camera.project(P)
    # image direction of the edge: derivative of the projection along the tangent
    D = s.tangents_obj @ R.T
    inv_z = 1.0 / P[:, 2]
    du = camera.fx * (D[:, 0] - P[:, 0] * inv_z * D[:, 2]) * inv_z
    dv = camera.fy * (D[:, 1] - P[:, 1] * inv_z * D[:, 2]) * inv_z
    norm = np.hypot(du, dv)
    keep = camera.in_image(uv, margin_px) & (norm > 1e-9)
    if occluders:
        keep &= ~segments_blocked(P, occluders)
    normals = np.column_stack([-dv, du])[keep] / norm[keep, None]
    # second derivative along the 3-D arc: the bend's projection and the perspective term
    B = s.bends_obj @ R.T
    duu = camera.fx * (B[:, 0] - P[:, 0] * inv_z * B[:, 2]) * inv_z - 2 * D[:, 2] * inv_z * du
    dvv = camera.fy * (B[:, 1] - P[:, 1] * inv_z * B[:, 2]) * inv_z - 2 * D[:, 2] * inv_z * dv
    n2 = norm[keep] ** 2
    curvature = (normals[:, 0] * duu[keep] + normals[:, 1] * dvv[keep]) / n2
    return Nodes(
        s.points_obj[keep],
        uv[keep],
        normals,
        s.edge_id[keep],
        s.outline[keep],
        curvature,
        s.faces_visible,
    )


class ContrastMemory:
    """The edge contrast (C,) last matched at each place on a model: a node's place is its
    edge and the CONTRAST_CELL_M cell of its model point.

    view_relative: for a model whose turn about its z axis the image cannot show
    (``Wireframe.spin_free``), a place is measured from the camera's side instead:
    its arc along the rim from the camera's azimuth about the axis, and its height.
    The estimated spin is arbitrary there (the fit's damping holds it, rounding moves
    it), so places fixed on the model would be fixed nowhere in particular; from the
    camera's side the far half of a lid's rim is always the far half.
    """

    def __init__(self, view_relative: bool = False) -> None:
        self._rows: dict[int, int] = {}
        self._values = np.zeros((0, 0))
        self.view_relative = view_relative

    def _codes(self, nodes: Nodes, camera_obj: np.ndarray | None = None) -> list[int]:
        """Place codes of the nodes; camera_obj (3,) [m]: the camera centre in the object
        frame (needed when view_relative)."""
        p = nodes.points_obj
        if self.view_relative:
            if camera_obj is None:
                raise ConfigError("ContrastMemory(view_relative=True) needs the camera position")
            azimuth = np.arctan2(p[:, 1], p[:, 0]) - math.atan2(camera_obj[1], camera_obj[0])
            arc = np.mod(azimuth, 2 * np.pi) * np.hypot(p[:, 0], p[:, 1])
            p = np.column_stack([arc, np.zeros(len(p)), p[:, 2]])
        cells = np.floor(p / CONTRAST_CELL_M).astype(np.int64) + 4096
        cells = np.clip(cells, 0, 8191)  # 8192 cells of 5 mm: 41 m, more than any prop
        codes = (nodes.edge_id.astype(np.int64) * 8192 + cells[:, 0]) * 8192 + cells[:, 1]
        return (codes * 8192 + cells[:, 2]).tolist()

    def recall(
        self, nodes: Nodes, channels: int, camera_obj: np.ndarray | None = None
    ) -> np.ndarray:
        """(N, C) the contrast remembered at each node's place (NaN rows: none)."""
        out = np.full((len(nodes.pixels), channels), np.nan)
        if self._values.shape[1] != channels:
            return out
        rows = np.array([self._rows.get(c, -1) for c in self._codes(nodes, camera_obj)], dtype=int)
        known = rows >= 0
        out[known] = self._values[rows[known]]
        return out

    def store(
        self,
        nodes: Nodes,
        which: np.ndarray,
        contrast: np.ndarray,
        camera_obj: np.ndarray | None = None,
    ) -> None:
        """Remember ``contrast`` (M, C) at the places of nodes[which] (M indices)."""
        if len(which) == 0:
            return
        if self._values.shape[1] != contrast.shape[1]:
            self._rows, self._values = {}, np.zeros((0, contrast.shape[1]))
        codes = self._codes(nodes, camera_obj)
        rows = [self._rows.setdefault(codes[i], len(self._rows)) for i in which.tolist()]
        if len(self._rows) > len(self._values):
            grown = np.zeros((max(len(self._rows), 2 * len(self._values)), contrast.shape[1]))
            grown[: len(self._values)] = self._values
            self._values = grown
        self._values[rows] = contrast


class EdgeModelTracker:
    """ModelTracker by edges (paper 004 §5): start from a pose, then update per frame.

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
        self.failed_frames = 0  # consecutive frames without an accepted measurement
        self.drift_frames = 0  # consecutive accepted frames above the drift projection error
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
        self.failed_frames = self.drift_frames = 0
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

        With printed lines, from T and from T turned half-way round its z axis, which
        the box's edges cannot tell from it (an initialiser by appearance or edges
        may return either), keeping the one whose printed lines lie on image edges the
        most. (The half-turns about x and y, symmetries too, would stand a prop on its
        head: the initialiser's up direction is kept.)
        """
        c = self.config
        levels = self._start_levels(frame, T)
        given = self.measure(frame, T, c.start_passes, coarse_levels=levels)
        turns = self.wireframe.symmetries
        turns = turns[turns[:, 2, 2] > 0][1:] if len(self.wireframe.print_lines) else turns[:0]
        if not len(turns):
            return given, T
        intensities = search_image(frame.image)
        share, nodes = self._print_alignment(intensities, frame, given.T_cam_obj)
        best = (given, T)
        for R in turns:
            S = np.eye(4)
            S[:3, :3] = R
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
        if T_cam_pred[2, 3] <= 0.05 or self.failed_frames > self.config.max_coast_frames:
            return self._lost(T_cam_pred)  # LOST until start() re-initialises
        m = self.measure(frame, T_cam_pred, self.config.passes)
        if m.ok:
            Ad = adjoint(frame.T_base_cam)
            cov = self.config.covariance_scale * Ad @ m.fit.covariance @ Ad.T
            gate = self.config.innovation_gate
            spin_free = self.wireframe.spin_free
            if self.filter.update(frame.T_base_cam @ m.T_cam_obj, cov, gate, spin_free) is None:
                m = m._replace(ok=False)  # inconsistent with the motion: an outlier frame
        if m.ok and m.projection_error_deg > self.config.drift_projection_error_deg:
            self.drift_frames += 1
            if self.drift_frames >= self.config.drift_frames:  # locked onto another outline
                self.failed_frames = self.config.max_coast_frames
                m = m._replace(ok=False)
        else:
            self.drift_frames = 0
        return self._track(m, frame)

    # ---------------------------------------------------------------- internals
    def _track(self, m: Measurement, frame: CameraFrame) -> ModelTrack:
        self.last = m
        self.failed_frames = 0 if m.ok else self.failed_frames + 1
        if not m.ok:
            return ModelTrack(m.T_cam_obj, np.eye(6), TrackStatus.LOST)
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
        """s [px] for an object at depth_m [m] (§5.3: inversely proportional to the distance)."""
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
        matched = np.zeros(len(nodes.pixels), dtype=bool)
        matched[np.flatnonzero(found)] = fit.weights > 0.5
        share = float(matched.mean())
        error_deg = self.projection_error(intensities, frame, T)
        ok = bool(
            share >= c.min_match_share
            and fit.scale <= c.max_residual_px
            and error_deg <= c.max_projection_error_deg
            and T[2, 3] > 0.05
            and np.all(np.isfinite(T))
        )
        return Measurement(T, fit, nodes, found, share, ok, contrast, error_deg)

    def projection_error(self, intensities: np.ndarray, frame: CameraFrame, T: np.ndarray) -> float:
        """Mean angle [deg] between the model edges' normals projected at ``T`` and the
        image gradient under them, over the nodes on a gradient (90 with fewer than 6)."""
        c = self.config
        nodes = self._nodes(T, frame.camera, frame.occluders)
        angles, strong = gradient_angles(
            intensities, nodes.pixels, nodes.normals, c.gradient_threshold
        )
        return float(angles[strong].mean()) if strong.sum() >= 6 else 90.0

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
        found = np.flatnonzero(m.found)
        matched = found[m.fit.weights > 0.5]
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
