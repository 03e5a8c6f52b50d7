"""Shape from silhouette for articulated objects [000 §3] and joint estimation.

A one-joint object of two rigid parts — A, the part that moves (a limb),
and B, the dominant part (the rest of the body) — is seen over F frames;
each frame has its coloured surface points (servo.human.sfs.csp). The parts
are first treated as independent rigid objects and the algorithm
alternates (an EM scheme, [000 §3.1.3]):

1. alignment with known segmentation [000 §3.1.1]: each part's motion from
   frame 0 to frame k by temporal SFS (servo.human.sfs.temporal_sfs.align_rigid)
   on that part's CSPs of the two frames, started from the previous estimate
   (in the first round A's start comes from aligning consecutive frames,
   whose small steps lie within the alignment's basin, chained);
2. segmentation with known alignment [000 §3.1.2]: each CSP of frame k is
   carried by either part's motion to the other frames and its errors e_A,
   e_B against their colour and silhouette images compared ([000 eq. 7]: A when
   e_A < e_B - delta, B when e_B < e_A - delta, otherwise neither); then the
   spatial-coherency rule (a CSP keeps its label only when its
   ``neighbours`` immediate neighbours on each side along its silhouette
   outline carry the same one) and the temporal-consistency rule: the
   classification from the frames before k and the one from the frames
   after k must agree (the paper compares frames k-1 and k+1 only; averaged
   over all earlier and all later frames the errors separate the parts
   where a frame's step is too small to).

Initialisation by the dominant motion [000 §3.2]: B's motion is first taken as
the motion of all CSPs between consecutive frames, chained (trimmed:
re-estimated from the best-fitting 70 %), and a CSP starts on A when its
error under that motion, averaged over the other frames, exceeds its error
in its own frame (its colour spread over the views and its distance to the
silhouettes, the CSP's own noise) by ``init_threshold``.

The joint ([000 §3.3], [000 eq. 9]) solves R_A,k y + t_A,k = R_B,k y + t_B,k over all
frames by SVD least squares (servo.human.common.registration.articulation_point).
A hinge (elbow, knee: rotations about one axis only) fixes the joint only
up to its axis; there the joint is the point of the axis nearest the
centroid of part A's CSPs within ``hinge_radius_m`` of it (the middle of the
limb where the axis crosses it).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from servo.errors import ConfigError
from servo.geometry.camera import CameraModel
from servo.human.common.registration import articulation_axis, articulation_point
from servo.human.sfs.csp import SurfacePoints
from servo.human.sfs.temporal_sfs import AlignConfig, FrameViews, align_rigid, motion_errors

PART_B, PART_A, NEITHER = 0, 1, -1


@dataclass(frozen=True)
class ArticulatedConfig:
    """Parameters of the segmentation/alignment (see the module docstring).

    Attributes:
        margin: [000 eq. 7]'s thresholding constant delta [grey levels].
        init_threshold: excess of a CSP's error under the dominant motion over its error in
            its own frame beyond which it starts on A [grey levels].
        neighbours: k of the spatial-coherency rule.
        iterations: EM rounds (alignment then segmentation).
        hinge_radius_m: CSPs this near a hinge axis place the joint along it.
        max_align_points: each frame's CSPs of a part are thinned to at most this many
            (evenly along the list) for the alignments.
        dominant_rounds, dominant_keep: the dominant motion is re-estimated this many times
            from the share ``dominant_keep`` of CSPs that fit it best (trimmed least squares:
            the moving limb's CSPs otherwise pull it by 2-3 degrees).
        align: the temporal-SFS alignment of a part; align_dominant: that of all CSPs
            [000 §3.2].
    """

    margin: float = 8.0
    init_threshold: float = 10.0
    neighbours: int = 1
    iterations: int = 3
    hinge_radius_m: float = 0.06
    max_align_points: int = 400
    dominant_rounds: int = 2
    dominant_keep: float = 0.7
    align: AlignConfig = field(default_factory=AlignConfig)
    align_dominant: AlignConfig = field(default_factory=AlignConfig)

    def __post_init__(self) -> None:
        if self.margin < 0 or self.init_threshold <= 0 or self.neighbours < 0:
            raise ConfigError(f"ArticulatedConfig: margin >= 0, threshold > 0, k >= 0: {self}")
        if self.iterations < 1 or self.hinge_radius_m <= 0:
            raise ConfigError(f"ArticulatedConfig: iterations >= 1, hinge radius > 0: {self}")
        if self.max_align_points < 10 or self.dominant_rounds < 0:
            raise ConfigError(f"ArticulatedConfig: >= 10 align points, rounds >= 0: {self}")
        if not 0.0 < self.dominant_keep <= 1.0:
            raise ConfigError(f"ArticulatedConfig.dominant_keep must be in (0, 1]: {self}")


@dataclass
class ArticulatedResult:
    """Segmentation, motions and joint of a two-part articulated object.

    Attributes:
        labels: per frame (N_k,) PART_A, PART_B or NEITHER for its CSPs.
        motions_a, motions_b: per frame T_k_0 (4, 4) of each part (identity at frame 0).
        joint: (3,) the articulation point in frame 0 [m]; axis: (3,) unit hinge axis, or
            None when the motions fix the point.
        residual_m: rms residual of [000 eq. 9] [m]; history: counts per EM round.
    """

    labels: list[np.ndarray]
    motions_a: list[np.ndarray]
    motions_b: list[np.ndarray]
    joint: np.ndarray
    axis: np.ndarray | None
    residual_m: float
    history: list[dict]
    seconds: float = 0.0


def classify(e_a: np.ndarray, e_b: np.ndarray, margin: float) -> np.ndarray:
    """Eq. 7: PART_A where e_a < e_b - margin, PART_B where e_b < e_a - margin, else NEITHER
    (also where either error is undefined)."""
    out = np.full(len(e_a), NEITHER)
    with np.errstate(invalid="ignore"):
        out[e_a < e_b - margin] = PART_A
        out[e_b < e_a - margin] = PART_B
    return out


def spatial_coherency(labels: np.ndarray, csp: SurfacePoints, k: int) -> np.ndarray:
    """The spatial-coherency rule: a CSP keeps its label when each of its up to k neighbours
    on either side along its view's outline (consecutive boundary samples that have a CSP)
    has the same label, and it has at least one; otherwise NEITHER."""
    if k == 0 or len(labels) == 0:
        return labels.copy()
    if csp.boundary_index is None:
        raise ConfigError(
            "spatial_coherency needs the CSPs' boundary_index (colored_surface_points)"
        )
    V = int(csp.source_view.max()) + 1
    M = int(csp.boundary_index.max()) + 1 + 2 * k
    table = np.full((V, M), -2)  # -2: no CSP at that boundary sample
    table[csp.source_view, csp.boundary_index + k] = labels
    agree = np.ones(len(labels), dtype=bool)
    present = np.zeros(len(labels), dtype=int)
    for o in [*range(-k, 0), *range(1, k + 1)]:
        other = table[csp.source_view, csp.boundary_index + k + o]
        exists = other != -2
        agree &= ~exists | (other == labels)
        present += exists
    return np.where(agree & (present > 0), labels, NEITHER)


def temporal_consistency(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """The temporal-consistency rule: the two classifications of a frame's CSPs (towards the
    previous and the next frame) must agree, otherwise NEITHER."""
    return np.where(first == second, first, NEITHER)


def _thinned(csp: SurfacePoints, keep: np.ndarray, at_most: int) -> SurfacePoints:
    idx = np.flatnonzero(keep)
    if len(idx) > at_most:
        idx = idx[np.linspace(0, len(idx) - 1, at_most).round().astype(int)]
    return csp.subset(idx)


def _relative(T_m: np.ndarray, T_k: np.ndarray) -> np.ndarray:
    """The motion from frame k to frame m of a part moved T_k, T_m from frame 0."""
    return T_m @ np.linalg.inv(T_k)


def articulated_sfs(
    csps: list[SurfacePoints],
    frames: list[tuple[list, list]],
    cameras: list[CameraModel],
    T_world_cams: list[np.ndarray],
    config: ArticulatedConfig | None = None,
    hinge: bool = False,
) -> ArticulatedResult:
    """Segment, align and articulate a two-part object over F >= 3 frames.

    csps: per frame its CSPs (with boundary indices); frames: per frame (images,
    silhouettes) in the views of ``cameras`` at ``T_world_cams``; hinge: part A turns about
    one axis only (the joint is then placed along it, see the module docstring).
    """
    c = config or ArticulatedConfig()
    F = len(csps)
    if F < 3 or len(frames) != F:
        raise ConfigError(f"articulated_sfs: >= 3 frames with one CSP set each, got {F}")
    t0 = time.perf_counter()
    views = [FrameViews(*f, cameras, T_world_cams) for f in frames]
    w = c.align.distance_weight

    def errors(k: int, m: int, T_k: np.ndarray, T_m: np.ndarray) -> np.ndarray:
        return motion_errors(csps[k], views[m], cameras, T_world_cams, _relative(T_m, T_k), w)

    # the dominant motion: all CSPs as one rigid body [000 §3.2]
    T_b = [np.eye(4)]
    for k in range(1, F):  # consecutive frames (small steps), trimmed, chained
        keep0 = np.ones(len(csps[k - 1].points), bool)
        keepk = np.ones(len(csps[k].points), bool)
        T = np.eye(4)
        for r in range(1 + c.dominant_rounds):
            if r > 0:  # the CSPs that fit the current dominant motion best
                e0 = errors(k - 1, k, np.eye(4), T)
                ek = errors(k, k - 1, T, np.eye(4))
                keep0 = e0 <= np.nanpercentile(e0, 100 * c.dominant_keep)
                keepk = ek <= np.nanpercentile(ek, 100 * c.dominant_keep)
            T, _ = align_rigid(
                _thinned(csps[k - 1], keep0, c.max_align_points), views[k - 1],
                _thinned(csps[k], keepk, c.max_align_points), views[k], cameras, T_world_cams,
                T_start=T, config=c.align_dominant,
            )  # fmt: skip
        T_b.append(T @ T_b[-1])
    labels = []
    for k in range(F):
        e = np.nanmean([errors(k, m, T_b[k], T_b[m]) for m in range(F) if m != k], axis=0)
        e_own = errors(k, k, np.eye(4), np.eye(4))  # the CSP's own inconsistency
        init = np.where(e - e_own > c.init_threshold, PART_A, PART_B)
        labels.append(spatial_coherency(init, csps[k], c.neighbours))
    T_a = [np.eye(4) for _ in range(F)]
    history = [{"round": 0, "A": [int((lab == PART_A).sum()) for lab in labels]}]
    for it in range(c.iterations):
        # 1. alignment with known segmentation
        parts = {}
        for part in (PART_A, PART_B):
            sel = [labels[k] == part for k in range(F)]
            counts = [int(m.sum()) for m in sel]
            if min(counts) < 10:
                raise ConfigError(
                    f"articulated_sfs: part {'BA'[part]} has too few CSPs in some frame "
                    f"({counts}); does exactly one part move?"
                )
            parts[part] = [_thinned(csps[k], sel[k], c.max_align_points) for k in range(F)]
        if it == 0:  # A's first motions: consecutive frames (small steps), chained
            step = np.eye(4)
            for k in range(1, F):
                step, _ = align_rigid(
                    parts[PART_A][k - 1], views[k - 1], parts[PART_A][k], views[k], cameras,
                    T_world_cams, T_start=step, config=c.align_dominant,
                )  # fmt: skip
                T_a[k] = step @ T_a[k - 1]
        for T_list, part in ((T_a, PART_A), (T_b, PART_B)):
            for k in range(1, F):  # then each frame against frame 0, from there
                T_list[k], _ = align_rigid(
                    parts[part][0], views[0], parts[part][k], views[k], cameras, T_world_cams,
                    T_start=T_list[k], config=c.align,
                )  # fmt: skip
        # 2. segmentation with known alignment, SCR then TCR
        new = []
        for k in range(F):
            per_side = []
            for others in (range(k), range(k + 1, F)):  # the frames before k, those after
                if len(others):
                    e_a = np.nanmean([errors(k, m, T_a[k], T_a[m]) for m in others], axis=0)
                    e_b = np.nanmean([errors(k, m, T_b[k], T_b[m]) for m in others], axis=0)
                    lab = classify(e_a, e_b, c.margin)
                    per_side.append(spatial_coherency(lab, csps[k], c.neighbours))
            new.append(temporal_consistency(*per_side) if len(per_side) == 2 else per_side[0])
        labels = new
        history.append({"round": it + 1, "A": [int((lab == PART_A).sum()) for lab in labels]})
    motions_a = [(T[:3, :3], T[:3, 3]) for T in T_a[1:]]
    motions_b = [(T[:3, :3], T[:3, 3]) for T in T_b[1:]]
    axis = None
    if hinge:
        point, axis, residual = articulation_axis(motions_a, motions_b)
        A_pts = csps[0].points[labels[0] == PART_A]
        rel = A_pts - point
        dist = np.linalg.norm(rel - np.outer(rel @ axis, axis), axis=1)
        near = A_pts[dist <= c.hinge_radius_m]
        ref = near.mean(axis=0) if len(near) else A_pts.mean(axis=0)
        joint = point + ((ref - point) @ axis) * axis
    else:
        joint, residual = articulation_point(motions_a, motions_b)
    return ArticulatedResult(
        labels, T_a, T_b, joint, axis, residual, history, time.perf_counter() - t0
    )
