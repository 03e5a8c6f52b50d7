"""[002]'s constrained tracker on a room's depth cameras: found, started and kept from
the data alone.

In the capture studio the constrained tracker starts from the clip's first pose; in a
room nobody gives it one, and the robot itself walks through the views.
:class:`RoomBodyTracker` does what a robot has to:

* **the person's points** and **find** (servo.human.constrained.room_points): every
  depth view's foreground against the empty room's depth, less the points on the known
  bodies of the frames (CameraFrame.occluders: the robot's links and the object it
  holds, placed by its kinematics); the person is the largest floor-grid cluster
  standing at least ``min_height_m`` tall;
* **start**: the body model standing with its arms lowered, on the cluster's vertical
  axis, at ``yaw_hypotheses`` headings, each settled by ``start_frames`` frames' worth
  of the tracker's rounds; the heading whose model explains the points best (the mean
  point-to-surface distance, each clipped at ``explained_m``) is kept, then each arm's
  start among ARM_STARTS. A capsule body explains its points nearly as well turned
  half a turn, left and right swapped: nothing here tells front from back;
* **track**: [002]'s tracker (T1, or T2 with a valid-pose SVM) on the points within
  ``crop_radius_m`` of the tracked torso's vertical axis, the legs' points left out;
  every ``search_every`` updates, the arm search (servo.human.constrained.arm_search)
  brings back an arm the ICP lost;
* **LOST** when the model no longer explains its points: fewer than ``min_points`` of
  them, or less than ``min_explained`` of them within ``explained_m`` of the model's
  surface, or a torso matched by fewer than ``min_torso_points``; the next update looks
  for the person again.

Reports the upper body's LANDMARKS (servo.human.constrained.limb_icp), ``root`` (the
pelvis, rigid with the torso), ``lpalm`` / ``rpalm`` (the hands' centres, rigid with the
forearms) and, where seen, ``lfoot`` / ``rfoot``, all in the frames' world (the room).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from servo.errors import ConfigError
from servo.human.common.body import BodyModel, closest_on_capsules
from servo.human.common.depth import DepthBackground
from servo.human.constrained import arm_search, room_points
from servo.human.constrained.constrained_tracker import ConstrainedBodyTracker, ConstrainedConfig
from servo.human.constrained.limb_icp import LANDMARKS, LIMBS, UpperBody
from servo.interfaces import CameraFrame, HumanPose, TrackStatus

ROOM_JOINTS = (*LANDMARKS, "root", "lpalm", "rpalm")
# The start's arm poses: the right humerus hinges (rz, rx) [rad] that point humanoid_CMU's
# straight right arm down, sideways (its T-pose), forward, and halfway between (found on
# the model by a grid search, not on any motion); the left arm mirrors them (-rz, rx).
ARM_STARTS = {
    "down": (-1.57, -0.51),
    "side": (0.0, 0.0),
    "forward": (-1.57, 1.08),
    "forward_down": (-1.57, 0.28),
    "side_down": (-0.72, -0.36),
    "side_up": (0.72, 0.33),
    "forward_up": (1.57, 1.32),
}
ARMS_DOWN = {
    "rhumerusrz": ARM_STARTS["down"][0],
    "rhumerusrx": ARM_STARTS["down"][1],
    "lhumerusrz": -ARM_STARTS["down"][0],
    "lhumerusrx": ARM_STARTS["down"][1],
}
_PALM_BODY = {"lpalm": ("lhand", "lforearm"), "rpalm": ("rhand", "rforearm")}


@dataclass(frozen=True)
class RoomTrackerConfig:
    """cell_m: the floor grid's cell [m]; min_cell_points: points that make a cell
    occupied; min_height_m: a person's cluster stands at least this tall [m];
    yaw_hypotheses: the start's headings; start_frames: frames' worth of tracker rounds
    settling each; crop_radius_m: points kept around the torso's axis [m]; explained_m:
    a point within this of the model's surface is explained [m]; min_explained: the
    share of the points that must be; min_points, min_torso_points: the fewest points,
    and torso matches, a track goes on with; occluder_margin_m: the robot's boxes grow
    by this [m]; legs_radius_m: below the pelvis, points nearer the axis are the legs'
    [m]; feet_height_m: points below this are the feet's [m]; search_radius_m,
    search_points: the arm search looks at up to this many free points this near the
    shoulder [m]; search_gain_points: a turn must explain this many points more;
    search_clip_m: the search's distances are clipped here [m]; search_every: the search
    runs every this many updates; tracker: the constrained tracker's settings."""

    cell_m: float = 0.1
    min_cell_points: int = 3
    min_height_m: float = 1.3
    yaw_hypotheses: int = 8
    start_frames: int = 2
    crop_radius_m: float = 0.9
    explained_m: float = 0.05
    min_explained: float = 0.6
    min_points: int = 200
    min_torso_points: int = 60
    occluder_margin_m: float = 0.03
    legs_radius_m: float = 0.3
    feet_height_m: float = 0.25
    search_radius_m: float = 0.6
    search_gain_points: float = 10.0
    search_clip_m: float = 0.15
    search_points: int = 150
    search_every: int = 5
    tracker: ConstrainedConfig = field(default_factory=lambda: ConstrainedConfig(max_points=2000))

    def __post_init__(self) -> None:
        if (
            self.cell_m <= 0 or self.min_height_m <= 0 or self.yaw_hypotheses < 1
            or self.start_frames < 1 or self.crop_radius_m <= 0 or self.explained_m <= 0
            or not 0 < self.min_explained <= 1 or self.min_points < 10
            or self.legs_radius_m < 0 or self.feet_height_m <= 0 or self.search_radius_m <= 0
            or self.search_points < 10 or self.search_gain_points < 0 or self.search_clip_m <= 0
            or self.search_every < 1
        ):  # fmt: skip
            raise ConfigError(f"RoomTrackerConfig: bad settings {self}")


class RoomBodyTracker:
    """HumanTracker: [002]'s constrained tracker, found and started from the room's depth.

    Args:
        model: the person's body model (humanoid_CMU's limb shapes; standing at its
            rest pose q_rest).
        q_rest: (nq,) the model's standing rest pose (root upright, arms in a T).
        backgrounds: depth view name -> DepthBackground of the empty room.
        svm: a trained ValidPoseSvm (T2), or None (T1).
        config: the settings above.
    """

    def __init__(
        self,
        model: BodyModel,
        q_rest: np.ndarray,
        backgrounds: dict[str, DepthBackground],
        svm=None,
        config: RoomTrackerConfig | None = None,
        seed: int = 0,
    ) -> None:
        if not backgrounds:
            raise ConfigError("RoomBodyTracker: needs the depth background of at least one view")
        self.model, self.backgrounds = model, dict(backgrounds)
        self.svm, self.config, self.seed = svm, config or RoomTrackerConfig(), seed
        q = np.asarray(q_rest, dtype=float).copy()
        for name, angle in ARMS_DOWN.items():
            q[model.joint_qadr[model.joint(name)]] = angle
        self.q_stand = q
        self.tracker: ConstrainedBodyTracker | None = None
        self.last_stats: dict = {}
        self._rng = np.random.default_rng([seed, 0x8007])
        self._updates = 0
        self._landmarks_local = self._rigid_landmarks()
        body, _, _ = UpperBody.of_body(model, self.q_stand)
        self._stick_radius = {
            name: float(np.mean(body.capsule_radius[body.capsule_limb == i]))
            for i, name in enumerate(body.limb_names)
        }

    # ------------------------------------------------------------------ points
    def points(self, frames: dict[str, CameraFrame]) -> np.ndarray:
        """(M, 3) [m]: the foreground points of every depth view, less those on the
        frames' occluders (room_points.person_points)."""
        return room_points.person_points(frames, self.backgrounds, self.config.occluder_margin_m)

    # ---------------------------------------------------------------- tracking
    def update(self, frames: dict[str, CameraFrame]) -> HumanPose:
        t0 = time.perf_counter()
        P = raw = self.points(frames)
        if self.tracker is None:
            person = self._find(P)
            if person is None:
                return self._lost(t0, "no person")
            self._start(person)
            P = self._upper_body(person)
            self._search_arms(P)
        else:
            P = self._upper_body(P)
            if len(P) < self.config.min_points:
                self.tracker = None
                return self._lost(t0, "too few points")
            self.tracker.update_points(P)
            self._updates += 1
            if self._updates % self.config.search_every == 0:
                self._search_arms(P)
        ok, why = self._healthy(P)
        pose = self._pose(TrackStatus.OK if ok else TrackStatus.LOST, raw)
        self.last_stats = {
            **self.tracker.last_stats,
            "why": why,
            "seconds": time.perf_counter() - t0,
        }
        if not ok:
            self.tracker = None
        return pose

    def _lost(self, t0: float, why: str) -> HumanPose:
        self.last_stats = {"why": why, "seconds": time.perf_counter() - t0}
        return HumanPose(np.zeros(0), np.zeros((0, 3)), TrackStatus.LOST, ())

    def _find(self, P: np.ndarray) -> np.ndarray | None:
        c = self.config
        return room_points.tallest_cluster(P, c.cell_m, c.min_cell_points, c.min_points,
                                           c.min_height_m)  # fmt: skip

    def _start(self, P: np.ndarray) -> None:
        """The standing model on the cluster's axis: the heading that explains P best with
        the arms lowered, then each arm's start (ARM_STARTS) that explains them best."""
        c = self.config
        xy = np.median(P[:, :2], axis=0)
        top = float(np.percentile(P[:, 2], 99))
        ends, _ = self.model.capsules_world(self.q_stand)
        model_top = float(ends[..., 2].max() + self.model.capsule_radius.max())
        q0 = self.q_stand.copy()
        q0[:2] = xy
        q0[2] += top - model_top
        radial = np.linalg.norm(P[:, :2] - xy, axis=1)
        P = P[(P[:, 2] > q0[2]) | (radial > c.legs_radius_m)]  # the legs: see _upper_body
        candidates = []
        for k in range(c.yaw_hypotheses):
            q = q0.copy()
            turn = Rotation.from_rotvec([0.0, 0.0, 2 * np.pi * k / c.yaw_hypotheses])
            upright = Rotation.from_quat(q[3:7], scalar_first=True)
            q[3:7] = (turn * upright).as_quat(scalar_first=True)
            candidates.append(q)
        best = self._best_of(candidates, P)
        for side, sign in (("r", 1.0), ("l", -1.0)):
            candidates = []
            for rz, rx in ARM_STARTS.values():
                q = best[1].copy()
                q[self.model.joint_qadr[self.model.joint(side + "humerusrz")]] = sign * rz
                q[self.model.joint_qadr[self.model.joint(side + "humerusrx")]] = rx
                candidates.append(q)
            best = self._best_of(candidates, P)
        self.tracker = best[2]

    def _best_of(self, candidates: list[np.ndarray], P: np.ndarray):
        """(score, q, tracker) of the start pose q (nq,) among candidates whose tracker,
        settled for start_frames frames on P, explains P best (least mean_distance)."""
        c = self.config
        best = None
        for q in candidates:
            tracker = ConstrainedBodyTracker(
                self.model, q, self.svm, config=c.tracker, seed=self.seed
            )
            for _ in range(c.start_frames):
                tracker.update_points(P)
            score = self._mean_distance(tracker, P)
            if best is None or score < best[0]:
                best = (score, q, tracker)
        return best

    def _search_arms(self, P: np.ndarray) -> None:
        """Each upper arm turned about its shoulder, then each forearm about its elbow, kept
        where it explains at least ``search_gain_points`` more of the points the trunk
        does not explain (servo.human.constrained.arm_search)."""
        t, c = self.tracker, self.config
        P = arm_search.free_points(t.body, t.R, t.p, P, c.explained_m)
        for side in ("l", "r"):
            self._search_arm(P, side)

    def _arm(self, side: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(shoulder, elbow, palm) (3,) each [m] of the tracked arm on ``side``."""
        t = self.tracker
        marks = t.body.landmarks(t.R, t.p)
        i, x = self._landmarks_local[side + "palm"]
        return (marks[LANDMARKS.index(side + "humerus")], marks[LANDMARKS.index(side + "radius")],
                t.R[i] @ x + t.p[i])  # fmt: skip

    def _search_arm(self, P: np.ndarray, side: str) -> None:
        t, c = self.tracker, self.config
        names = t.body.limb_names
        upper, fore = names.index(side + "upperarm"), names.index(side + "forearm")
        other = "r" if side == "l" else "l"
        S, E, W = self._arm(side)
        near = P[np.linalg.norm(P - S, axis=1) < c.search_radius_m]
        if len(near) < c.min_points // 10:
            return
        if len(near) > c.search_points:
            near = near[self._rng.choice(len(near), c.search_points, replace=False)]
        So, Eo, Wo = self._arm(other)
        fixed = np.array([[So, Eo], [Eo, Wo]])
        r = self._stick_radius
        radius = np.array([r[side + "upperarm"], r[side + "forearm"],
                           r[other + "upperarm"], r[other + "forearm"]])  # fmt: skip
        gain, clip = c.search_gain_points * c.explained_m, c.search_clip_m

        def score_now(S, E, W) -> float:
            sticks = np.concatenate([[[S, E], [E, W]], fixed])[None]
            return float(arm_search.stick_sums(sticks, radius, near, clip)[0])

        l_up, l_fore = np.linalg.norm(E - S), np.linalg.norm(W - E)

        def upper_turns(D):  # rigid, and with the forearm straightened in line
            E1 = S + l_up * D
            W_rigid = S + np.einsum("cij,j->ci", arm_search.rotations_between(E - S, D), W - S)
            W_line = E1 + l_fore * D
            S_ = np.broadcast_to(S, D.shape)
            return np.stack([np.stack([np.stack([S_, E1], 1), np.stack([E1, Wv], 1)], 1)
                             for Wv in (W_rigid, W_line)])  # fmt: skip

        found = arm_search.best_direction(upper_turns, fixed, radius, near, clip,
                                          score_now(S, E, W), gain)  # fmt: skip
        if found is not None:
            d, straight = found
            self._turn((upper, fore), S, E - S, d)
            if straight:
                _, E, W = self._arm(side)
                self._turn((fore,), E, W - E, d)
            S, E, W = self._arm(side)

        def fore_turns(D):
            W1 = E + l_fore * D
            S_, E_ = np.broadcast_to(S, D.shape), np.broadcast_to(E, D.shape)
            return np.stack([np.stack([np.stack([S_, E_], 1), np.stack([E_, W1], 1)], 1)])

        found = arm_search.best_direction(fore_turns, fixed, radius, near, clip,
                                          score_now(S, E, W), gain)  # fmt: skip
        if found is not None:
            self._turn((fore,), E, W - E, found[0])

    def _turn(self, limbs: tuple[int, ...], centre: np.ndarray, axis: np.ndarray, d) -> None:
        """Turn ``limbs`` about ``centre`` by the smallest rotation taking axis onto d."""
        t = self.tracker
        turn = arm_search.rotations_between(axis, np.asarray(d)[None])[0]
        R, p = t.R.copy(), t.p.copy()
        for i in limbs:
            R[i], p[i] = turn @ t.R[i], turn @ (t.p[i] - centre) + centre
        t.R, t.p = R, p

    def _mean_distance(self, tracker: ConstrainedBodyTracker, P: np.ndarray) -> float:
        d = self._distances(tracker, P)
        return float(np.mean(np.minimum(np.abs(d), self.config.explained_m)))

    def _distances(self, tracker: ConstrainedBodyTracker, P: np.ndarray) -> np.ndarray:
        ends = tracker.body.capsules_world(tracker.R, tracker.p)
        return closest_on_capsules(P, ends, tracker.body.capsule_radius)[1]

    def _healthy(self, P: np.ndarray) -> tuple[bool, str]:
        c = self.config
        if len(P) < c.min_points:
            return False, "too few points"
        explained = float(np.mean(np.abs(self._distances(self.tracker, P)) < c.explained_m))
        if explained < c.min_explained:
            return False, f"{explained:.0%} of the points explained"
        torso = int(self.tracker.last_stats.get("limb_points", [0])[0])
        if torso < c.min_torso_points:
            return False, f"torso matched by {torso} points"
        return True, ""

    def _upper_body(self, P: np.ndarray) -> np.ndarray:
        """The points within crop_radius_m of the tracked torso's vertical axis, less the
        legs': below the pelvis only those ``legs_radius_m`` out from the axis (a hand held
        out low) stay. The upper-body model has no legs; their points would draw a
        forearm down beside the thigh."""
        t, c = self.tracker, self.config
        root = t.R[0] @ self._landmarks_local["root"][1] + t.p[0]
        radial = np.linalg.norm(P[:, :2] - root[:2], axis=1)
        keep = (radial < c.crop_radius_m) & ((P[:, 2] > root[2]) | (radial > c.legs_radius_m))
        return P[keep]

    # ------------------------------------------------------------------ output
    def _rigid_landmarks(self) -> dict[str, tuple[int, np.ndarray]]:
        """name -> (limb index, position in the limb's frame) of root and the palms."""
        m, q = self.model, self.q_stand
        limb_names = [name for name, _, _ in LIMBS]
        frame_of = {name: frame for name, frame, _ in LIMBS}
        pos, rot = m.forward(q)
        ends, _ = m.capsules_world(q)

        def local(limb: str, x: np.ndarray) -> tuple[int, np.ndarray]:
            b = m.body(frame_of[limb])
            return limb_names.index(limb), rot[b].T @ (x - pos[b])

        out = {"root": local("torso", pos[m.body("root")])}
        for name, (hand, limb) in _PALM_BODY.items():
            caps = np.flatnonzero(m.capsule_body == m.body(hand))
            out[name] = local(limb, ends[caps].mean(axis=(0, 1)))
        return out

    def _pose(self, status: TrackStatus, P: np.ndarray) -> HumanPose:
        t = self.tracker
        extra = np.array(
            [t.R[i] @ x + t.p[i] for i, x in (self._landmarks_local[n] for n in ROOM_JOINTS[-3:])]
        )
        positions = np.vstack([t.body.landmarks(t.R, t.p), extra])
        feet = self._feet(P, positions)
        names = ROOM_JOINTS + tuple(feet)
        if feet:
            positions = np.vstack([positions, list(feet.values())])
        return HumanPose(np.zeros(0), positions, status, names)

    def _feet(self, P: np.ndarray, joints: np.ndarray) -> dict[str, np.ndarray]:
        """``lfoot`` / ``rfoot``: the median (3,) [m] of the points within feet_height_m
        of the floor and crop_radius_m of the pelvis, on the left / right of the tracked
        shoulders (the upper-body model has no legs; a base keeping clear of the person
        needs them). A side with fewer than 10 such points is not reported."""
        c = self.config
        root = joints[ROOM_JOINTS.index("root")]
        lateral = joints[LANDMARKS.index("lhumerus")] - joints[LANDMARKS.index("rhumerus")]
        low = P[(P[:, 2] < c.feet_height_m)]
        low = low[np.linalg.norm(low[:, :2] - root[:2], axis=1) < c.crop_radius_m]
        side = (low[:, :2] - root[:2]) @ lateral[:2]
        out = {}
        for name, sel in (("lfoot", side > 0), ("rfoot", side <= 0)):
            if sel.sum() >= 10:
                out[name] = np.median(low[sel], axis=0)
        return out
