"""Articulated tracking through a sequence of visual hulls [003 §III–V].

The first frame's hull gives the template (its marching-cubes mesh cut into
the 15 segments, servo.human.apf.segmented_template) and the skeleton its
known pose (χ = 0). Each later frame: the new hull by voxel carving of the
background-subtracted silhouettes; the previous frame's labelled voxels,
brought back to the template frame and sampled 5 % with equal counts per
segment, are the sample model the annealed particle filter moves onto the
new hull (servo.human.apf.particle_filter), its search started from the last state moved
on by a damped constant velocity; the surface — the template mesh moved
segment by segment by the estimate and, given the silhouettes, refined to
them by [003 eq. 8] (servo.human.apf.surface_refine) — then labels the new hull's
voxels by nearest vertex, for the next frame. Implements the
HumanTracker protocol (the 36 joint angles of the twist model and the
landmarks' positions).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from servo.errors import ConfigError
from servo.geometry.camera import CameraModel
from servo.human.apf.particle_filter import (
    AnnealedParticleFilter,
    ApfConfig,
    OccupancyGrid,
    motion_diff,
)
from servo.human.apf.segmented_template import (
    hull_mesh,
    label_voxels,
    sample_segments,
    segment_mesh,
)
from servo.human.apf.surface_refine import RefineConfig, refine_surface
from servo.human.apf.twist_skeleton import TwistSkeleton, skeleton_from_body
from servo.human.common.body import JOINT_BODIES, BodyModel
from servo.human.common.hull import VisualHull, VoxelGrid, carve
from servo.human.common.silhouette import BackgroundModel
from servo.interfaces import CameraFrame, HumanPose, TrackStatus


@dataclass(frozen=True)
class Template:
    """The segmented template: vertices (V, 3) [m] and triangles (F, 3) of the first
    hull's mesh in the template frame, and each vertex's segment (V,)."""

    vertices_m: np.ndarray
    faces: np.ndarray
    labels: np.ndarray

    @classmethod
    def of_hull(cls, hull: VisualHull, skeleton: TwistSkeleton) -> Template:
        vertices, faces = hull_mesh(hull)
        return cls(vertices, faces, segment_mesh(vertices, faces, skeleton))


# 2 x 2 x 2 points per voxel, a quarter of its size from its centre on each axis
_SUBVOXEL = 0.25 * np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)])


def moved_volume_points(
    voxels_m: list[np.ndarray], R: np.ndarray, p: np.ndarray, voxel_m: float
) -> np.ndarray:
    """(8 M, 3) [m] points sampling the volume of per-segment voxels moved rigidly.

    voxels_m: per segment s, its voxel centres (M_s, 3) [m]; R (S, 3, 3), p (S, 3)
    the segments' motions; voxel_m the voxels' size. Each voxel is sampled at
    2 x 2 x 2 points a quarter voxel from its centre, moved with it: on the
    lattice of the target's cells a turned voxel set's centres leave cells of
    its own volume empty and hit others twice (a 30 x 10 x 10 voxel box turned
    10 / 30 / 45° hits 96 / 85 / 81 % of the cells its volume fills: the test),
    while points half a voxel
    apart leave none (any cell inside the moved volume holds one of them).
    """
    sub = _SUBVOXEL * voxel_m
    return np.concatenate(
        [((v[:, None, :] + sub).reshape(-1, 3)) @ R[s].T + p[s] for s, v in enumerate(voxels_m)]
    )


def coverage(points_m: np.ndarray, target: OccupancyGrid) -> float:
    """Share of the target's occupied cells hit by at least one of the points (M, 3) [m]
    (for the cells a moved volume covers, give moved_volume_points)."""
    ijk = np.floor((np.asarray(points_m) - target.lower_m) / target.voxel_m).astype(np.int64)
    shape = np.array(target.occupied.shape)
    ijk = ijk[np.all((ijk >= 0) & (ijk < shape), axis=1)]
    hit = np.zeros(target.occupied.shape, dtype=bool)
    hit[tuple(ijk.T)] = True
    total = int(target.occupied.sum())
    return float((hit & target.occupied).sum() / total) if total else 0.0


Views = tuple[list[np.ndarray], list[CameraModel], list[np.ndarray]]


class VolumeApfTracker:
    """HumanTracker: visual hulls + APF (with local memorisation by default).

    Args:
        model: the person's body model (its skeleton at q_start seeds the template).
        q_start: the known pose (nq,) of the first frame.
        grid: the capture volume's voxel grid ([003]: 10 mm voxels).
        backgrounds: camera name -> BackgroundModel, for update(frames).
        config: the filter's settings.
        landmark_bodies: the body model's bodies reported as joint positions.
        sample_share: the share of the hull's voxels in the sample model (5 %).
        lost_sdiff: SDiff of the estimate beyond which the frame is LOST.
        prediction: the search starts from the last state moved on by this factor
            times the last frame's change (a damped constant velocity; 0: none); a
            last state that already fits the new hull is kept as it is (the paper's
            5 % rule, ApfConfig.keep_below).
        samples_from: "previous" (the paper: the last frame's hull, labelled by the
            moved surface) or "template" (the first frame's labelled hull throughout).
        refine: the surface refinement to the silhouettes ([003 §V], [003 eq. 8]) after
            each frame, when the frame's silhouettes are given (update() gives them);
            None: the rigidly moved surface only.
        rebase_root: after each frame fold the state's three global rotation angles into
            the skeleton's root base (TwistSkeleton.rebased), so that the filter searches
            the body's turn relative to its last orientation; without it the angles are
            about fixed world axes from the first frame, and a body turned ±90° about
            the middle axis (a flip) is in gimbal lock.
    """

    def __init__(
        self,
        model: BodyModel,
        q_start: np.ndarray,
        grid: VoxelGrid,
        backgrounds: dict[str, BackgroundModel] | None = None,
        config: ApfConfig | None = None,
        landmark_bodies: tuple[str, ...] = JOINT_BODIES,
        sample_share: float = 0.05,
        lost_sdiff: float = 0.5,
        prediction: float = 0.5,
        samples_from: str = "previous",
        refine: RefineConfig | None = RefineConfig(),  # noqa: B008 (frozen, immutable)
        rebase_root: bool = True,
    ) -> None:
        if samples_from not in ("previous", "template"):
            raise ConfigError(
                f"samples_from must be 'previous' or 'template', got '{samples_from}'"
            )
        if not 0.0 <= prediction <= 1.0:
            raise ConfigError(f"prediction must be in [0, 1], got {prediction}")
        if not 0.0 < sample_share <= 1.0:
            raise ConfigError(f"sample_share must be in (0, 1], got {sample_share}")
        self.samples_from, self.prediction, self.refine = samples_from, prediction, refine
        self.rebase_root = rebase_root
        self.skeleton, _ = skeleton_from_body(model, q_start, landmark_bodies)
        self.joint_names = tuple(landmark_bodies)
        self.grid, self.backgrounds = grid, dict(backgrounds or {})
        self.filter = AnnealedParticleFilter(self.skeleton, config)
        self.sample_share, self.lost_sdiff = sample_share, lost_sdiff
        self.rng = np.random.default_rng([self.filter.config.seed, 0x5A3])
        self.chi = np.zeros(self.skeleton.n_state)
        self.chi_prev = self.chi.copy()
        self.template: Template | None = None
        self.surface_m: np.ndarray | None = None  # (V, 3) this frame's mesh, world [m]
        self._voxels_template: list[np.ndarray] = []  # per segment, all labelled voxels
        self.last_stats: dict = {}

    def update(self, frames: dict[str, CameraFrame]) -> HumanPose:
        """Estimate the pose from synchronised calibrated views."""
        names = sorted(frames)
        missing = [n for n in names if n not in self.backgrounds]
        if missing:
            raise ConfigError(f"no background model for cameras {missing}")
        sils = [self.backgrounds[n].segment(frames[n].image) for n in names]
        cams = [frames[n].camera for n in names]
        poses = [frames[n].T_base_cam for n in names]  # world frame in the studio
        return self.update_hull(carve(self.grid, sils, cams, poses), (sils, cams, poses))

    def update_hull(self, hull: VisualHull, views: Views | None = None) -> HumanPose:
        """The same from this frame's visual hull and, for the surface refinement, the
        silhouettes, cameras and poses T_world_cam it was carved from."""
        t0 = time.perf_counter()
        points = hull.points().astype(float)
        if len(points) == 0:
            self.last_stats = {"status": "empty hull"}
            return self._pose({"sdiff": np.inf})
        if self.template is None:
            self.template = Template.of_hull(hull, self.skeleton)
            self.surface_m = self.template.vertices_m.copy()
            R, p = self.skeleton.transforms(self.chi)
            self._relabel(points, R[0], p[0])
            self.last_stats = {"seconds": time.perf_counter() - t0, "template": True}
            return self._pose({"sdiff": 0.0})
        target = OccupancyGrid.of_points(points, float(hull.grid.voxel_size_m[0]))
        change = self.chi - self.chi_prev
        result = self.filter.estimate(self.chi, self._samples(), target, change, self.prediction)
        t_filter = time.perf_counter() - t0
        pose = self.follow(hull, result.chi, views)
        self.last_stats.update(
            evaluations=result.evaluations, kept=result.kept, filter_s=t_filter,
            seconds=time.perf_counter() - t0,
        )  # fmt: skip
        return pose

    def follow(self, hull: VisualHull, chi: np.ndarray, views: Views | None = None) -> HumanPose:
        """Take χ (42,) as this frame's state without a search (with the last state: the
        "no motion" reference): measure it on the hull, move (and refine) the surface,
        label the hull's voxels for the next frame."""
        chi = self.skeleton.check_state(chi)[0].copy()
        R, p = self.skeleton.transforms(chi)
        self.chi_prev, self.chi = self.chi.copy(), chi
        self.last_stats = self._follow_motion(hull, R[0], p[0], views)
        if self.rebase_root:  # the same pose, its turn held by the base
            turn = chi[3:6] - self.chi_prev[3:6]
            self.skeleton = self.filter.skeleton = self.skeleton.rebased(chi)
            self.chi[3:6], self.chi_prev[3:6] = 0.0, -turn
        return self._pose(self.last_stats)

    def follow_motion(
        self, hull: VisualHull, R: np.ndarray, p: np.ndarray, views: Views | None = None
    ) -> dict:
        """The same with the segments' rigid motions from the template frame given — R
        (S, 3, 3), p (S, 3) [m], x -> R x + p — instead of a state (a reference that knows
        the true motion; the state χ is left as it was). Returns the stats of
        :meth:`measure`."""
        S = len(self.skeleton.segment_names)
        R, p = np.asarray(R, dtype=float), np.asarray(p, dtype=float)
        if R.shape != (S, 3, 3) or p.shape != (S, 3) or not np.all(np.isfinite(R)):
            raise ConfigError(f"follow_motion: need R ({S}, 3, 3) and p ({S}, 3), finite")
        self.last_stats = self._follow_motion(hull, R, p, views)
        return self.last_stats

    def _follow_motion(self, hull, R, p, views) -> dict:
        points = hull.points().astype(float)
        if self.template is None or len(points) == 0:
            raise ConfigError("follow needs a template (a first frame) and a non-empty hull")
        target = OccupancyGrid.of_points(points, float(hull.grid.voxel_size_m[0]))
        stats = self._measure_motion(target, R, p)
        stats.update(self._move_surface(views, R, p))
        if self.samples_from == "previous":
            self._relabel(points, R, p)
        return stats

    def measure(self, target: OccupancyGrid, chi: np.ndarray) -> dict:
        """How the labelled model of the last frame, moved by state χ (42,), fits a hull:
        ``segment_diff`` (S,) Diff of [003 eq. 4] per segment over all its voxels (NaN for a
        segment without voxels), ``sdiff`` their mean [003 eq. 5], ``model_inside_hull`` the
        share of all the model's voxels inside the hull, ``hull_covered`` the share of the
        hull's cells the moved model's volume covers (moved_volume_points)."""
        R, p = self.skeleton.transforms(np.asarray(chi))
        return self._measure_motion(target, R[0], p[0])

    def _measure_motion(self, target: OccupancyGrid, R: np.ndarray, p: np.ndarray) -> dict:
        voxels = self._voxels_template
        diffs = motion_diff(R[None], p[None], voxels, target)[0]
        moved = np.concatenate([v @ R[s].T + p[s] for s, v in enumerate(voxels)])
        return {
            "segment_diff": diffs,
            "sdiff": float(np.nanmean(diffs)),
            "model_inside_hull": float(target.contains(moved).mean()),
            "hull_covered": coverage(moved_volume_points(voxels, R, p, target.voxel_m), target),
        }

    def _move_surface(self, views: Views | None, R: np.ndarray, p: np.ndarray) -> dict:
        """The surface at the new segment motions R (S, 3, 3), p (S, 3): the template moved
        segment by segment, T V* ([003 eq. 8]'s rigid prediction), refined to the silhouettes
        when views and a refinement are given. The refinement starts from the template
        each frame: its corrections do not accumulate."""
        labels = self.template.labels
        rigid = np.einsum("vij,vj->vi", R[labels], self.template.vertices_m) + p[labels]
        if self.refine is None or views is None:
            self.surface_m = rigid
            return {}
        t = time.perf_counter()
        refined, info = refine_surface(rigid, self.template.faces, *views, self.refine)
        self.surface_m = refined
        return {"refine_s": time.perf_counter() - t, **info}

    def _relabel(self, hull_points: np.ndarray, R: np.ndarray, p: np.ndarray) -> None:
        """Label the hull's voxels by the surface at the segment motions R (S, 3, 3),
        p (S, 3); keep them in the template frame."""
        labels = label_voxels(hull_points, self.surface_m, self.template.labels)
        back = np.einsum("mji,mj->mi", R[labels], hull_points - p[labels])  # R^T (x - p)
        S = len(self.skeleton.segment_names)
        previous = self._voxels_template
        self._voxels_template = [back[labels == s] for s in range(S)]
        for s in range(S):  # a segment no voxel is nearest keeps its last voxels
            if len(self._voxels_template[s]) == 0 and previous:
                self._voxels_template[s] = previous[s]

    def _samples(self) -> list[np.ndarray]:
        labels = np.concatenate([np.full(len(v), s) for s, v in enumerate(self._voxels_template)])
        voxels = np.concatenate(self._voxels_template)
        idx = sample_segments(labels, len(self._voxels_template), self.sample_share, self.rng)
        return [voxels[i] for i in idx]

    def _pose(self, stats: dict) -> HumanPose:
        status = TrackStatus.OK if stats["sdiff"] <= self.lost_sdiff else TrackStatus.LOST
        joints = self.skeleton.landmarks(self.chi)
        return HumanPose(self.chi[6:].copy(), joints, status, self.joint_names)
