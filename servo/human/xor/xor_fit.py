"""Silhouette XOR fitting [001 §6]: the body model's pose from multi-view silhouettes.

The error of a pose is the number of pixels where the model's projected
silhouette and the input silhouette disagree (their XOR), summed over all
views. It is minimised hierarchically, one group of joints after the other,
each from the previous frame's pose: the root (position and orientation),
then the spine, the upper arms, thighs and neck, then the forearms, shins
and head, then the hands and feet. While a group is fitted the rest of the
body is fixed, so the silhouette of everything outside the group's subtree
is drawn once and only the moving subtree is redrawn per evaluation. Each
group is fitted by Nelder-Mead (the XOR count is piecewise constant, so a
derivative-free simplex), started a few degrees / centimetres around the
current values. The small joints (fingers, thumbs, toes, clavicles, wrists)
keep their previous values: they are a pixel or two wide at 320x240.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize
from scipy.spatial.transform import Rotation

from servo.errors import ConfigError
from servo.geometry.camera import CameraModel
from servo.human.common.body import JOINT_BODIES, BodyModel, rasterise_views

# Hierarchy levels of joint groups (humanoid_CMU joint names); "root" is the free joint.
LEVELS = (
    (("root",),),
    (("lowerbackrz", "lowerbackry", "lowerbackrx"), ("thoraxrz", "thoraxry", "thoraxrx")),
    (
        ("lhumerusrz", "lhumerusry", "lhumerusrx"),
        ("rhumerusrz", "rhumerusry", "rhumerusrx"),
        ("lfemurrz", "lfemurry", "lfemurrx"),
        ("rfemurrz", "rfemurry", "rfemurrx"),
        ("lowerneckrz", "lowerneckry", "lowerneckrx"),
    ),
    (("lradiusrx",), ("rradiusrx",), ("ltibiarx",), ("rtibiarx",), ("headrz", "headry", "headrx")),
    (
        ("lfootrz", "lfootrx"),
        ("rfootrz", "rfootrx"),
        ("lhandrz", "lhandrx"),
        ("rhandrz", "rhandrx"),
    ),
)


@dataclass(frozen=True)
class XorFitConfig:
    """Steps of the initial simplex and the evaluation budget per group.

    Attributes:
        root_step_m, root_step_rad: simplex size of the root's translation and rotation.
        joint_step_rad: simplex size of a hinge angle.
        evaluations_per_dof: Nelder-Mead function evaluations per parameter.
        passes: how many times the whole hierarchy is swept per frame.
    """

    root_step_m: float = 0.03
    root_step_rad: float = 0.08
    joint_step_rad: float = 0.15
    evaluations_per_dof: int = 14
    passes: int = 1

    def __post_init__(self) -> None:
        if min(self.root_step_m, self.root_step_rad, self.joint_step_rad) <= 0:
            raise ConfigError(f"XorFitConfig: steps must be > 0, got {self}")
        if self.evaluations_per_dof < 2 or self.passes < 1:
            raise ConfigError(f"XorFitConfig: evaluations_per_dof >= 2, passes >= 1, got {self}")


def turned_quaternion(q: np.ndarray, w: np.ndarray) -> np.ndarray:
    """The quaternion q (w, x, y, z) turned by the rotation vector w (world frame)."""
    if float(np.linalg.norm(w)) < 1e-12:
        return q
    turned = Rotation.from_rotvec(w) * Rotation.from_quat(q, scalar_first=True)
    return turned.as_quat(scalar_first=True)


class XorFitter:
    """Fit a BodyModel's pose to silhouettes in calibrated views, frame after frame."""

    def __init__(
        self,
        model: BodyModel,
        cameras: list[CameraModel],
        T_world_cams: list[np.ndarray],
        config: XorFitConfig | None = None,
        levels: tuple = LEVELS,
        joint_bodies: tuple[str, ...] = JOINT_BODIES,
    ) -> None:
        """levels: the hierarchy, groups of joint names per level ("root": the free
        joint); joint_bodies: the bodies whose origins are the reported joints."""
        if len(cameras) != len(T_world_cams) or not cameras:
            raise ConfigError("XorFitter: one pose per camera, at least one camera")
        self.model, self.cameras, self.poses = model, list(cameras), list(T_world_cams)
        self.config = config or XorFitConfig()
        self._subtree = self._subtrees()
        self._groups = [
            [tuple(model.joint(n) for n in g) if g != ("root",) else "root" for g in level]
            for level in levels
        ]
        self.joint_names = tuple(joint_bodies)
        self.joint_bodies = np.array([model.body(n) for n in joint_bodies])
        self.evaluations = 0

    def _subtrees(self) -> list[np.ndarray]:
        """For every body, the capsules of its subtree."""
        m = self.model
        B = len(m.body_names)
        inside = np.eye(B, dtype=bool)
        for b in range(B - 1, 0, -1):  # children after parents: accumulate upwards
            inside[m.parent[b]] |= inside[b]
        return [np.flatnonzero(inside[b][m.capsule_body]) for b in range(B)]

    def _check(self, silhouettes) -> list[np.ndarray]:
        if len(silhouettes) != len(self.cameras):
            raise ConfigError(
                f"XorFitter: {len(self.cameras)} silhouettes expected, got {len(silhouettes)}"
            )
        out = []
        for k, (s, cam) in enumerate(zip(silhouettes, self.cameras, strict=True)):
            s = np.asarray(s, dtype=bool)
            if s.shape != (cam.height, cam.width):
                raise ConfigError(
                    f"XorFitter: silhouette {k} has shape {s.shape}, its camera is "
                    f"{cam.height}x{cam.width}"
                )
            out.append(s)
        return out

    def xor_error(self, q: np.ndarray, silhouettes) -> int:
        """Pixels where the model's silhouette and the input differ, over all views."""
        sils = self._check(silhouettes)
        ends, radius = self.model.capsules_world(q)
        masks = rasterise_views(ends, radius, self.cameras, self.poses)
        return int(sum(np.count_nonzero(m ^ s) for m, s in zip(masks, sils, strict=True)))

    def fit(self, q_start: np.ndarray, silhouettes) -> tuple[np.ndarray, dict]:
        """The pose minimising the XOR error, from ``q_start`` (nq,); and statistics."""
        sils = self._check(silhouettes)
        q = np.array(q_start, dtype=float)
        t0, e0 = time.perf_counter(), self.evaluations
        start_error = self.xor_error(q, sils)
        for _ in range(self.config.passes):
            for level in self._groups:
                for group in level:
                    q = self._fit_group(q, group, sils)
        stats = {
            "xor_start": start_error,
            "xor": self.xor_error(q, sils),
            "evaluations": self.evaluations - e0,
            "seconds": time.perf_counter() - t0,
        }
        return q, stats

    def joint_positions(self, q: np.ndarray) -> np.ndarray:
        """(K, 3) world positions [m] of the joint bodies' origins for pose q."""
        pos, _ = self.model.forward(q)
        return pos[self.joint_bodies]

    def _fit_group(self, q: np.ndarray, group, sils) -> np.ndarray:
        m, c = self.model, self.config
        if group == "root":
            body = 0
            x0 = np.zeros(6)
            steps = np.array([c.root_step_m] * 3 + [c.root_step_rad] * 3)

            def apply(x):
                out = q.copy()
                out[:3] = q[:3] + x[:3]
                out[3:7] = turned_quaternion(q[3:7], x[3:])
                return out
        else:
            body = int(m.joint_body[group[0]])
            adr = m.joint_qadr[list(group)]
            x0 = q[adr].copy()
            steps = np.full(len(adr), c.joint_step_rad)

            def apply(x):
                out = q.copy()
                out[adr] = x
                return out

        moving = self._subtree[body]
        static = np.setdiff1d(np.arange(len(m.capsule_radius)), moving)
        ends, radius = m.capsules_world(q)
        base = rasterise_views(ends[static], radius[static], self.cameras, self.poses)
        # the pixels the moving part must explain: the input outside the fixed part
        targets = [s & ~b for s, b in zip(sils, base, strict=True)]
        fixed_err = sum(int(np.count_nonzero(b & ~s)) for s, b in zip(sils, base, strict=True))

        def error(x):
            self.evaluations += 1
            e, r = m.capsules_world(apply(x))
            masks = rasterise_views(e[moving], r[moving], self.cameras, self.poses)
            # XOR of (moving | base) with the input = fixed_err + moving pixels off target
            # outside base + target pixels not covered
            err = fixed_err
            for mk, b, t in zip(masks, base, targets, strict=True):
                err += np.count_nonzero((mk & ~b) ^ t)
            return float(err)

        simplex = np.vstack([x0, x0 + np.diag(steps)])
        result = minimize(
            error,
            x0,
            method="Nelder-Mead",
            options={
                "initial_simplex": simplex,
                "maxfev": c.evaluations_per_dof * len(x0),
                "xatol": 1e-3,
                "fatol": 0.5,
            },
        )
        best = result.x if result.fun <= error(x0) else x0
        return apply(best)


def mean_joint_error_m(estimated: np.ndarray, true: np.ndarray) -> float:
    """MPJPE: mean distance [m] between corresponding joints (K, 3)."""
    return float(np.mean(np.linalg.norm(np.asarray(estimated) - np.asarray(true), axis=1)))
