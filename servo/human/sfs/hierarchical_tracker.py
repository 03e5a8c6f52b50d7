"""Hierarchical articulated tracking with the acquired 9-part model [000 §4.2].

The 22-DOF pose of :class:`~servo.human.sfs.articulated_model.ArticulatedModel`
is fitted to each run-time frame's colour and silhouette images in two
steps, as [000 §4.2] does to avoid the local minima of fitting all 22
DOF at once:

1. the torso's 6-DOF motion from t0, by temporal SFS [000 §2.3] on
   the torso's model CSPs alone;
2. with the shoulders and hips then fixed where the torso puts them, each
   limb's two joints together — the 3-DOF shoulder or hip and the elbow or
   knee hinge, 4 DOF — on that limb's model CSPs.

The error is [000 eqs. 1–3] one way ([000 §4.2]: only the model CSPs
projected onto the run-time images): a model CSP moved to the pose and
projected into a view that sees it costs its colour difference from the
image where it falls inside the view's silhouette, ``distance_weight`` times
its distance to the silhouette [px] where it falls outside; minimised by
Levenberg-Marquardt (scipy's trust-region least squares, soft-L1 loss),
the silhouette term alone first, then both (servo.human.sfs.temporal_sfs).
Which views see a model CSP is decided once per frame at the predicted pose,
against the run-time visual hull's depth in each view (a point hidden behind
the body's front there is not seen). Every frame is fitted from the model
data set at t0 directly (no accumulated drift), started from a damped
constant-velocity prediction of the last pose.

Beyond the paper (see HierarchicalConfig): views that cut the
person off are left out, a frame's fit is held within a person's speed of
the prediction, and the hinges within their anatomical range.

Implements the HumanTracker protocol: joint angles = the 22-vector of
:mod:`servo.human.sfs.articulated_model`, joint positions = its 8 joint centres
(JOINTS order), LOST when more than ``lost_share`` of the seen model CSPs
fall outside the silhouettes after the fit, or when no view sees any.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from servo.errors import ConfigError
from servo.geometry.camera import CameraModel
from servo.human.common.hull import VoxelGrid, carve
from servo.human.common.silhouette import BackgroundModel
from servo.human.sfs.articulated_model import (
    JOINT_NAMES,
    LIMBS,
    N_DOF,
    TORSO,
    ArticulatedModel,
    limb_slice,
)
from servo.human.sfs.csp import hull_depth, project_pixels
from servo.human.sfs.temporal_sfs import FrameViews
from servo.interfaces import CameraFrame, HumanPose, TrackStatus


@dataclass(frozen=True)
class HierarchicalConfig:
    """distance_weight: grey levels per pixel outside a silhouette [000 eq. 2]; loss_scale:
    grey levels where the soft-L1 loss turns linear; max_evaluations: per fitting stage;
    prediction: factor on the last frame's change for the next start (0: the last pose);
    hull_voxel_m / hull_margin_m: the run-time visual hull for visibility, carved in a box
    around the predicted pose (its voxel size and the box's margin around the model [m]:
    the person may walk anywhere in the views); visibility_tolerance_m: how far
    behind the hull's front a point is still seen; lost_share: see the module docstring;
    tolerance: the LM's relative tolerances on the cost and the step (scipy's ftol, xtol);
    max_points_per_part: a part with more model CSPs uses every k-th (the torso's 1 000+:
    the fit's time goes with the points, its accuracy hardly); max_translation_m,
    max_rotation_rad, max_joint_rad: how far a frame's fit may move the torso and turn it,
    and turn each joint, from the prediction (a person's speed at the camera rate);
    min_whole_views: the views whose silhouette touches the image's border are left out
    of the fits (see :func:`whole_views`) unless fewer than this many remain;
    hinge_range_rad: the elbows' and knees' angles from the reference pose are held in
    this range — the model is acquired with the limbs straight and bent the positive way
    [000 §3.4], so below 0 is hyperextension; smoothness: weight of a prior on the change
    from the prediction — each DOF's step in units of 1 cm / 0.02 rad costs as much as this
    many grey levels on every seen model CSP (0: none; without it a limb whose CSPs all lie
    inside some silhouette is free to drift)."""

    distance_weight: float = 10.0
    loss_scale: float = 20.0
    max_evaluations: int = 60
    prediction: float = 0.5
    hull_voxel_m: float = 0.0172
    hull_margin_m: float = 0.3
    visibility_tolerance_m: float = 0.03
    lost_share: float = 0.5
    tolerance: float = 1e-5
    max_points_per_part: int = 600
    max_translation_m: float = 0.15
    max_rotation_rad: float = 0.3
    max_joint_rad: float = 0.5
    min_whole_views: int = 3
    hinge_range_rad: tuple[float, float] = (-0.1, 2.6)
    smoothness: float = 1.0

    def __post_init__(self) -> None:
        if self.distance_weight <= 0 or self.loss_scale <= 0 or self.max_evaluations < 5:
            raise ConfigError(f"HierarchicalConfig: weights > 0, >= 5 evaluations, got {self}")
        if not 0 <= self.prediction <= 1 or not 0 < self.lost_share <= 1:
            raise ConfigError("HierarchicalConfig: prediction in [0, 1], lost_share in (0, 1]")
        if min(self.max_translation_m, self.max_rotation_rad, self.max_joint_rad) <= 0:
            raise ConfigError("HierarchicalConfig: the per-frame bounds must be > 0")
        lo, hi = self.hinge_range_rad
        if not lo < hi:
            raise ConfigError(f"HierarchicalConfig.hinge_range_rad: need lo < hi, got {lo, hi}")
        if self.smoothness < 0:
            raise ConfigError("HierarchicalConfig.smoothness must be >= 0")
        if self.min_whole_views < 1:
            raise ConfigError("HierarchicalConfig.min_whole_views must be >= 1")
        if self.max_points_per_part < 10:
            raise ConfigError("HierarchicalConfig.max_points_per_part must be >= 10")
        if self.hull_voxel_m <= 0 or self.hull_margin_m < 0 or self.visibility_tolerance_m < 0:
            raise ConfigError("HierarchicalConfig: hull voxel > 0, margin and tolerance >= 0")


# x_scale of the LM steps: 1 cm of translation ~ 0.02 rad of rotation
_TORSO_SCALE = np.array([0.01, 0.01, 0.01, 0.02, 0.02, 0.02])
_LIMB_SCALE = np.array([0.02, 0.02, 0.02, 0.02])


def whole_views(silhouettes: list[np.ndarray]) -> np.ndarray:
    """(V,) whether each silhouette (H, W) stays clear of its image's border: a view that
    does not see the whole person has the image's edge for an outline there, and the
    distance term of [000 eq. 2] would pull the model inside the image."""
    return np.array([not (s[0].any() or s[-1].any() or s[:, 0].any() or s[:, -1].any())
                     for s in silhouettes])  # fmt: skip


class HierarchicalSfsTracker:
    """HumanTracker: [000 §4.2]'s two-step fit of the 9-part model.

    Args:
        model: the articulated model (model data set at t0 with parts and joints).
        backgrounds: camera name -> BackgroundModel of that camera's empty scene (for
            :meth:`update`; :meth:`update_silhouettes` takes silhouettes directly).
        x_start: the pose (22,) of the first run-time frame's start (zeros: the person
            starts in the model's reference pose, as [000]'s sequences do).
        config: fitting parameters.
    """

    def __init__(
        self,
        model: ArticulatedModel,
        backgrounds: dict[str, BackgroundModel] | None = None,
        x_start: np.ndarray | None = None,
        config: HierarchicalConfig | None = None,
    ) -> None:
        self.model = model
        self.backgrounds = backgrounds or {}
        self.config = config or HierarchicalConfig()
        x = np.zeros(N_DOF) if x_start is None else np.asarray(x_start, dtype=float)
        if x.shape != (N_DOF,) or not np.all(np.isfinite(x)):
            raise ConfigError(f"x_start must be finite ({N_DOF},), got {x.shape}")
        self.x = x.copy()
        self._x_prev = x.copy()
        c = self.config
        assigned = model.part[model.part >= 0]
        self._used = np.zeros(len(assigned), bool)  # the model CSPs the fits use
        for p in np.unique(assigned):
            idx = np.flatnonzero(assigned == p)
            self._used[idx[:: -(-len(idx) // c.max_points_per_part)]] = True
        self.last_stats: dict = {}

    # ------------------------------------------------------------------ protocol
    def update(self, frames: dict[str, CameraFrame]) -> HumanPose:
        """Silhouettes by background subtraction in every view, then the two-step fit."""
        if not frames:
            raise ConfigError("HierarchicalSfsTracker.update: no frames")
        names = sorted(frames)
        unknown = [n for n in names if n not in self.backgrounds]
        if unknown:
            raise ConfigError(f"no background model for cameras {unknown}")
        images = [frames[n].image for n in names]
        sils = [self.backgrounds[n].segment(im) for n, im in zip(names, images, strict=True)]
        return self.update_silhouettes(
            images, sils, [frames[n].camera for n in names], [frames[n].T_base_cam for n in names]
        )

    def update_silhouettes(
        self,
        images: list[np.ndarray],
        silhouettes: list[np.ndarray],
        cameras: list[CameraModel],
        T_world_cams: list[np.ndarray],
    ) -> HumanPose:
        """The pose in one frame: images (H, W, 3) uint8 and silhouettes (H, W) bool per
        view, with the views' cameras and world poses (4, 4)."""
        if not (len(images) == len(silhouettes) == len(cameras) == len(T_world_cams) >= 2):
            raise ConfigError("update_silhouettes: >= 2 views, one image, silhouette, pose each")
        t0 = time.perf_counter()
        c = self.config
        views = FrameViews(images, silhouettes, cameras, T_world_cams)
        x_pred = self.x + c.prediction * (self.x - self._x_prev)
        whole = whole_views(silhouettes)
        if whole.sum() < c.min_whole_views:
            whole[:] = True
        seen = self._visibility(x_pred, silhouettes, cameras, T_world_cams) & whole
        t_vis = time.perf_counter() - t0
        x = x_pred.copy()
        torso_bound = np.r_[np.full(3, c.max_translation_m), np.full(3, c.max_rotation_rad)]
        x, n_torso = self._fit(views, seen, x, np.arange(6), [TORSO], _TORSO_SCALE, torso_bound)
        t_torso = time.perf_counter() - t0 - t_vis
        n_limbs = 0
        for i, (_, _, upper, lower) in enumerate(LIMBS):
            x, n = self._fit(views, seen, x, limb_slice(i), [upper, lower], _LIMB_SCALE,
                             np.full(4, c.max_joint_rad))  # fmt: skip
            x[18 + i] = np.clip(x[18 + i], *c.hinge_range_rad)
            n_limbs += n
        self._x_prev, self.x = self.x, x
        outside = self._outside_share(views, seen, x)
        status = TrackStatus.LOST if outside > c.lost_share else TrackStatus.OK
        self.last_stats = {
            "seconds": time.perf_counter() - t0,
            "visibility_s": t_vis,
            "torso_s": t_torso,
            "limbs_s": time.perf_counter() - t0 - t_vis - t_torso,
            "evaluations": n_torso + n_limbs,
            "outside_share": outside,
            "views_used": int(whole.sum()),
        }
        return HumanPose(x.copy(), self.model.joints_at(x), status, JOINT_NAMES)

    # ------------------------------------------------------------------ steps
    def _visibility(self, x, silhouettes, cameras, T_world_cams) -> np.ndarray:
        """(N, V) whether each assigned model CSP at pose x is seen by each view: in the
        image and not behind the run-time hull's front there (a view has no say on the
        voxels outside its image: the person may be cut off there); in the image alone
        where that hull is empty. And used by the fits."""
        c = self.config
        P = self.model.points_at(x)
        lo, hi = P.min(axis=0) - c.hull_margin_m, P.max(axis=0) + c.hull_margin_m
        grid = VoxelGrid.cube(lo, hi, int(np.ceil(np.max(hi - lo) / c.hull_voxel_m)))
        hull = carve(grid, silhouettes, cameras, T_world_cams, unseen="keep").points()
        seen = np.zeros((len(P), len(cameras)), bool)
        for j, (cam, T) in enumerate(zip(cameras, T_world_cams, strict=True)):
            depth = hull_depth(hull, cam, T) if len(hull) else None
            u, v, z, ok = project_pixels(P, cam, T)
            if depth is not None:
                ok &= z <= depth[v, u] + c.visibility_tolerance_m
            seen[:, j] = ok
        return seen & self._used[:, None]

    def _fit(self, views, seen, x, slots, parts, scale, bound) -> tuple[np.ndarray, int]:
        """x with x[slots] fitted on the model CSPs of ``parts``, each held within +-bound
        of its start; and the evaluations."""
        c = self.config
        assigned = self.model.part[self.model.part >= 0]
        sel = np.isin(assigned, parts)
        colours = self.model.csp.colours[self.model.part >= 0][sel]
        seen_sel = seen[sel]

        prior = c.smoothness * np.sqrt(max(1, int(seen_sel.sum()))) / scale

        def residuals(delta, wc):
            xx = x.copy()
            xx[slots] += delta
            P = self.model.points_at(xx, np.asarray(parts))
            r = views.residuals(P, colours, seen_sel, c.distance_weight, wc)
            return np.concatenate([r, prior * delta]) if c.smoothness > 0 else r

        delta, n = np.zeros(len(slots)), 0
        if not seen_sel.any():
            return x, 0
        for wc in (0.0, 1.0):  # the silhouettes alone (a wide basin), then with colour
            r = least_squares(
                residuals, delta, loss="soft_l1", f_scale=c.loss_scale, diff_step=1e-3,
                x_scale=scale, max_nfev=c.max_evaluations, kwargs={"wc": wc},
                ftol=c.tolerance, xtol=c.tolerance,
            )  # fmt: skip
            # held to the bounds after the fit (as least-squares bounds they change the
            # trust region's scaling and it stops short in the shallow directions)
            delta, n = np.clip(r.x, -bound, bound), n + r.nfev
        out = x.copy()
        out[slots] += delta
        return out, n

    def _outside_share(self, views: FrameViews, seen: np.ndarray, x: np.ndarray) -> float:
        """Share of the (model CSP, seeing view) pairs that fall outside the silhouette."""
        P = self.model.points_at(x)
        outside = total = 0
        for j in range(len(views.cameras)):
            idx = np.flatnonzero(seen[:, j])
            d, _ = views.sample(j, P[idx])
            outside += int(np.sum(d > 1.0))
            total += len(idx)
        return outside / total if total else 1.0
