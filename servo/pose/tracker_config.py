"""Configuration of the edge-based model tracker [004 §5]."""

from __future__ import annotations

from dataclasses import dataclass, field

from servo.errors import ConfigError
from servo.pose.filter import PoseFilterConfig


@dataclass(frozen=True)
class EdgeTrackerConfig:
    """Parameters of the edge-based model tracker (:class:`servo.pose.tracker.EdgeModelTracker`).

    Attributes:
        node_spacing_px: image distance between neighbouring tracking nodes along an
            edge [px].
        range_px_m: search range s = range_px_m / Z [px] for an object at depth Z [m]
            (so [px m]), clipped to [min_range_px, max_range_px] [px]: inversely
            proportional to the distance [004 §5.3].
        refine_range_px: search range of the passes after a frame's first [px].
        passes: search-and-fit passes per frame.
        start_passes: full-resolution passes on the first frame: the local refinement
            of the initial pose [004 §5.2] [004 Fig. 11].
        start_levels: image pyramid levels (each half the resolution of the one below)
            the first frame's refinement starts on, coarse to fine, with coarse_passes
            passes each; 0: none. A level is skipped where the object would be
            smaller than min_coarse_size_px [px of that level] across.
        coarse_nearest: on a coarse level, take the edge-strength maximum nearest to a
            node (True) or the strongest in range (False).
        coarse_range_scale: a coarse level's search range as a factor on the
            full-resolution one (in pixels of that level).
        gradient_threshold: least edge strength (intensity difference of neighbouring
            pixels along the normal) for an edge [levels/px].
        follow_curvature: correct each node's search for the curvature of its
            projected edge (rims): the pixels averaged along the edge lie on a
            straight line, which on a curve puts the found edge inside it
            (:func:`servo.pose.moving_edges.search_along_normals`).
        keep_polarity: remember the contrast (per colour channel, across the edge)
            each place on the model was last matched with, and pass over edges of the
            opposite polarity there (:class:`servo.pose.contrast.ContrastMemory`;
            places are CONTRAST_CELL_M cells of the model).
        min_contrast_cosine: with keep_polarity, an edge is passed over unless the
            cosine between its contrast and the remembered one (colour vectors: a
            change of lighting scales both alike) exceeds this, in [-1, 1); 0 passes
            over the opposite polarity only.
        max_face_angle_deg: faces seen more obliquely than this from the camera are
            hidden [deg].
        min_face_width_px, keep_face_width_px: a face narrower than min_face_width_px
            in the image is hidden [px] (its edges and their neighbours' would be a
            few pixels apart, :meth:`Wireframe.visible_edges`), except that a face seen
            at the last accepted pose stays until narrower than keep_face_width_px
            [px] (hysteresis: a face about as wide as the threshold would otherwise
            come and go from frame to frame with the estimate's wobble).
        robust: fit with Tukey's M-estimator (False: plain least squares).
        min_nodes: fewer visible nodes in the image -> LOST.
        min_match_share: least share of nodes matched with robust weight > 0.5, in
            [0, 1].
        max_residual_px: largest robust residual scale before LOST [px].
        max_projection_error_deg: largest projection error before LOST [deg]: the
            mean angle between the projected model edges' normals and the image
            gradient under them, at the fitted pose, over the nodes on a gradient
            (ViSP's projection error).
        covariance_scale: factor on the fit's covariance as the measurement noise of
            the filter (node errors are correlated along an edge).
        crease_weight: weight of nodes on straight creases between two visible faces
            (outline nodes and rims weigh 1): printed texture often runs parallel to
            a crease, while the outline stands against the background.
        rim_crease_weight: the same for the parts of a rim between a visible lid and
            a visible side.
        innovation_gate: squared Mahalanobis distance of the measured pose from the
            prediction beyond which a frame is an outlier (LOST).
        drift_projection_error_deg, drift_frames: after ``drift_frames`` accepted
            frames in a row whose projection error exceeds
            ``drift_projection_error_deg`` [deg] the track is LOST until start(): the
            model has locked onto another outline (an occluder of the same shape
            passing in front drags it along), whose edges it matches, but not their
            directions.
        confirm_projection_error_deg: a started track reports OK only from its first
            accepted frame with a projection error at most this [deg], and so again after
            each refused frame; until then its accepted frames are LOST (the filter
            follows them) and count as failed, so a start that is never confirmed is given
            up after ``max_coast_frames``: a wrong initial pose the refinement cannot pull
            in matches edges, not their directions. None: no confirmation.
        ok_projection_error_deg, ok_match_share: the band a confirmed frame's health
            figures must lie in to report OK (projection error at most, matched share at
            least); outside it the frame is accepted (the filter follows it) but reported
            LOST: the figures of a pose sliding along edges that line up (a checkered
            cloth under a box) drift out of the band of correct tracks before the drift
            rule's ``drift_projection_error_deg``. None: no band. The band depends on the
            views and the images (close, sharp renders give 2-6° on correct tracks, real
            video 8-12°): a task sets it from its own correct tracks.
        max_coast_frames: after this many consecutive failed frames (each reported
            LOST, the filter coasting on its prediction) the track stays LOST until
            start() is called again.
        max_start_correction_m, max_start_correction_deg: a refinement of the initial
            pose moving it further than this [m], or turning it further [deg], is
            rejected (LOST, pose kept).
        filter: pose filter noise levels.
        print_lines: a box's model holds the straight lines of its print too
            (:mod:`servo.pose.print_lines`, from the texture beside its mesh), tracked
            while their face is visible.
        print_line_weight: weight of a printed line's nodes (outline nodes 1, creases
            crease_weight).
        print_line_range_px: a printed line's node takes an edge only this near its
            prediction [px], and none on the first frame's coarse levels (the print is
            dense with edges).
        min_print_turn_nodes, min_print_turn_gain: start() turns the given pose
            half-way round the box's z axis (which its edges cannot tell from it)
            when, after refining both, an image edge lies within 0.5 px of at least
            min_print_turn_gain (a share, in [0, 1]) more of the turned pose's
            printed-line nodes, with at least min_print_turn_nodes such nodes each
            (a box's two sides may carry the same print; far away a few nodes decide
            nothing).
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
    drift_projection_error_deg: float = 15.0
    drift_frames: int = 3
    confirm_projection_error_deg: float | None = 14.0
    ok_projection_error_deg: float | None = None
    ok_match_share: float | None = None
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
        if (self.ok_projection_error_deg is not None and not self.ok_projection_error_deg > 0) or (
            self.ok_match_share is not None and not 0 <= self.ok_match_share <= 1
        ):
            raise ConfigError(
                "EdgeTrackerConfig: ok_projection_error_deg must be > 0 and ok_match_share in "
                f"[0, 1] (or None), got {self.ok_projection_error_deg}, {self.ok_match_share}"
            )
        if not 0 < self.min_range_px <= self.max_range_px:
            raise ConfigError("EdgeTrackerConfig: need 0 < min_range_px <= max_range_px")
        if not 0 <= self.keep_face_width_px <= self.min_face_width_px:
            raise ConfigError(
                "EdgeTrackerConfig: need 0 <= keep_face_width_px <= min_face_width_px, got "
                f"{self.keep_face_width_px}, {self.min_face_width_px}"
            )
