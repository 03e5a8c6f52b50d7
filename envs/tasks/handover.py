"""Task "handover" [004 Fig. 16]: fetch the target, then hand it to a person.

The fetch's scene (envs.tasks.fetch) with a person (envs.person) standing at a
seeded place beside the room's open floor, 1.5-3 m from the table, facing it
give or take 25 deg, idling on a CMU clip. Once the robot holds the object and
its base comes within ``reach_trigger_m`` of the person, the person reaches
out the right hand (a smooth, seeded reach: palm ``reach_forward_m`` ahead and
``reach_side_m`` to the right of the pelvis at ``palm_height_m``), swaying a
few cm. The person's side of the take is scripted here (:class:`PersonScript`);
the robot's side is not:

* when the object's surface is within ``take_gap_m`` of the palm's for
  ``take_dwell_s``, the person grips it: a spring-damper (bounded by the
  person's seeded strength, carrying the object's weight) from the object to
  its place in the hand at the grip, drawn back towards the body by
  ``pull_m``;
* once the fingers let go, the person holds it and withdraws the arm.

Success (:class:`HandoverJudge`, ground truth): the object taken (held by the
person, off the robot's fingers, ``taken_hold_s``), released within
``take_gap_m`` of the palm, never dropped, no robot-person contact, no other
prop knocked off the table. A robot that never lets go fails after
``tug_limit_s`` of tug of war.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, replace
from typing import ClassVar

import mujoco
import numpy as np

from envs.person import ARM_LENGTH_M, HAND_BODIES, PREFIX, PersonPlacement
from envs.tasks.fetch import TABLE_CENTRE_XY, FetchTaskConfig, fetch_scene
from servo.errors import ConfigError
from servo.geometry.se3 import invert, so3_log

GRAVITY_M_S2 = 9.81


@dataclass(frozen=True)
class HandoverTask(FetchTaskConfig):
    """What a hand-over episode may look like (the fetch's fields, and the person's).

    Attributes (beyond FetchTaskConfig's):
        person_distance: (min, max) of the person's distance from the table's centre [m].
        palm_height: (min, max) height of the offered palm [m].
        reach_forward, reach_side: (min, max) of the palm's place ahead of and to the
            right of the pelvis [m].
        reach_duration: (min, max) of the reach's duration [s].
        reach_trigger_m: the person reaches out once the robot holds the object and its
            base is this close [m].
        sway_m, sway_period_s: (min, max) of the body's sway while reaching [m, s].
        strength_n: (min, max) of the person's pulling strength [N].
        pull_m: (min, max) of how far the gripping hand draws the object back [m].
        pull_speed_m_s: how fast it does [m/s].
        take_gap_m: the palm-object gap that lets the person grip [m] (also the
            release's tolerance); take_dwell_s: for how long [s].
        meet_m, meet_speed_m_s: an object held out within this gap of the reached-out
            palm [m], the hand moves to it at this speed [m/s].
        tug_limit_s: the robot must let go within this of the grip [s].
        taken_hold_s: held by the person this long after the release [s].
    """

    person_distance: tuple[float, float] = (1.5, 3.0)
    palm_height: tuple[float, float] = (1.05, 1.2)
    reach_forward: tuple[float, float] = (0.35, 0.45)
    reach_side: tuple[float, float] = (0.12, 0.25)
    reach_duration: tuple[float, float] = (0.8, 1.6)
    reach_trigger_m: float = 2.0
    sway_m: tuple[float, float] = (0.015, 0.04)
    sway_period_s: tuple[float, float] = (2.5, 4.5)
    strength_n: tuple[float, float] = (45.0, 80.0)
    pull_m: tuple[float, float] = (0.04, 0.08)
    pull_speed_m_s: float = 0.15
    take_gap_m: float = 0.05
    meet_m: float = 0.25
    meet_speed_m_s: float = 0.1
    take_dwell_s: float = 0.5
    tug_limit_s: float = 4.0
    taken_hold_s: float = 1.0
    time_limit: float = 180.0
    mission: ClassVar[str] = "handover"
    servo_laws: ClassVar[tuple[str, ...]] = ()

    def __post_init__(self) -> None:
        super().__post_init__()
        lo, hi = self.palm_height
        if not 0.6 <= lo <= hi <= 1.5:
            raise ConfigError(f"HandoverTask.palm_height must lie in [0.6, 1.5] m, got {lo, hi}")
        if not 1.0 <= self.person_distance[0] <= self.person_distance[1] <= 3.5:
            raise ConfigError(
                f"HandoverTask.person_distance must lie in [1.0, 3.5] m, got {self.person_distance}"
            )
        if not (self.take_gap_m > 0 and self.take_dwell_s >= 0 and self.tug_limit_s > 0):
            raise ConfigError("HandoverTask: take_gap_m > 0, take_dwell_s >= 0, tug_limit_s > 0")

    def check_perception(self, perception: str) -> dict[str, str]:
        """The fetch's modules, the slip monitor that feels the person's pull and
        ``human_tracker``: the oracle or ``vision`` (a ConfigError before any episode
        otherwise)."""
        from servo.perception import HANDOVER_MODULES, parse_perception

        spec = parse_perception(perception, HANDOVER_MODULES)
        if spec["human_tracker"] not in ("oracle", "vision"):
            raise ConfigError(
                f"human_tracker source '{spec['human_tracker']}': the hand-over takes the "
                "oracle or vision (docs/handover.md); no plug-in human tracker yet"
            )
        return spec

    def episode(self, seed: int, perception: str, servo: str | None, watch):
        """One hand-over episode (envs.tasks.handover_episode)."""
        from envs.tasks.handover_episode import HandoverEpisode

        return HandoverEpisode(self, seed, perception, servo, watch)


@dataclass(frozen=True)
class HandoverDraw:
    """What the seed drew for the person's take (their place is the scene's)."""

    reach_forward_m: float
    reach_side_m: float
    palm_height_m: float
    reach_duration_s: float
    strength_n: float
    pull_m: float


def handover_scene(task: HandoverTask, seed: int):
    """(SceneConfig, HandoverDraw) of episode ``seed``: the fetch's scene and the person."""
    scene = fetch_scene(task, seed)
    rng = np.random.default_rng([seed, 0x4A7D])
    for _ in range(1000):
        side = float(rng.choice([-1.0, 1.0]))
        x, y = rng.uniform(-0.2, 1.4), side * rng.uniform(1.3, 1.8)
        distance = math.hypot(x - TABLE_CENTRE_XY[0], y - TABLE_CENTRE_XY[1])
        if task.person_distance[0] <= distance <= task.person_distance[1]:
            break
    else:  # pragma: no cover - the region holds such places
        raise ConfigError("could not place the person at the asked distance from the table")
    facing = math.atan2(-y, TABLE_CENTRE_XY[0] - x)  # towards the table's side of the room
    placement = PersonPlacement(
        x,
        y,
        facing + rng.uniform(-math.radians(25), math.radians(25)),
        clip_start_s=float(rng.uniform(0.0, 18.0)),
        sway_m=float(rng.uniform(*task.sway_m)),
        sway_period_s=float(rng.uniform(*task.sway_period_s)),
        sway_phase=float(rng.uniform(0, 2 * math.pi)),
    )
    draw = HandoverDraw(
        reach_forward_m=float(rng.uniform(*task.reach_forward)),
        reach_side_m=float(rng.uniform(*task.reach_side)),
        palm_height_m=float(rng.uniform(*task.palm_height)),
        reach_duration_s=float(rng.uniform(*task.reach_duration)),
        strength_n=float(rng.uniform(*task.strength_n)),
        pull_m=float(rng.uniform(*task.pull_m)),
    )
    return replace(scene, person=placement), draw


class Take(enum.Enum):
    IDLE = "idle"
    REACHING = "reaching"
    GRIPPING = "gripping"  # the person pulls; the robot still holds
    HOLDING = "holding"  # the robot let go; the person holds the object


class PersonScript:
    """The person's side of the hand-over: reach, grip, pull, hold.

    ``control(sim)`` runs once per control step (before Simulation.step): the
    reach and the take's transitions. The instance is also the simulation's
    substep hook: the grip's force on the object before each physics step, and
    the contacts of the last one (robot-person, fingers-object).
    """

    STIFFNESS_N_M, DAMPING_N_S_M = 1500.0, 60.0  # as the slip task's PersonPull
    ROT_STIFFNESS_NM_RAD, ROT_DAMPING_NMS_RAD, MAX_TORQUE_NM = 4.0, 0.3, 3.0
    LET_GO_S = 0.2  # no finger contact this long: the robot has let go [s]

    def __init__(self, sim, task: HandoverTask, draw: HandoverDraw) -> None:
        self.sim, self.task, self.draw = sim, task, draw
        self.person = sim.person
        self.target = task.target
        self.state = Take.IDLE
        self.reach_t: float | None = None
        self.grip_t: float | None = None
        self.release_t: float | None = None
        self.release_gap_m: float | None = None
        self.gap_m = math.inf  # the palm-object gap now [m]
        self.robot_contacts: list[tuple[str, str]] = []
        self.finger_contact_t = -math.inf  # the last finger-object contact [s]
        self._near_since: float | None = None
        self._closest = np.zeros(6)  # the palm's and the object's closest points [m]
        self._T_hand_obj: np.ndarray | None = None
        self._reach_goal: np.ndarray | None = None
        self._to_body: np.ndarray | None = None
        m = sim.model
        self._mass = sim.prop_mass(self.target)
        self._z_rest = sim.T_world_prop(self.target)[2, 3]
        prop = sim.props[self.target]
        self._object_geom = m.geom(prop.collision_geom).id
        self._palm_geom = m.geom(PREFIX + "rhand").id
        self._hand_geoms = {
            g
            for g in self.person.geom_ids
            if m.body(m.geom_bodyid[g]).name[len(PREFIX) :] in HAND_BODIES
        }
        sim.substep_hook = self

    # ------------------------------------------------------------- control
    def control(self) -> None:
        sim, task, person, t = self.sim, self.task, self.person, self.sim.time
        self.gap_m = self._gap()
        if self.state is Take.IDLE:
            lifted = sim.T_world_prop(self.target)[2, 3] - self._z_rest > 0.05
            base = sim.T_world_base()[:2, 3]
            if lifted and np.linalg.norm(base - person.root_xy()) < task.reach_trigger_m:
                self._start_reach(t)
        elif self.state is Take.REACHING:
            person.reach_blend = min(1.0, (t - self.reach_t) / self.draw.reach_duration_s)
            if person.reach_blend >= 1.0 and task.take_gap_m / 2 < self.gap_m < task.meet_m:
                # an object offered near the hand: the hand goes to it
                step = min(task.meet_speed_m_s * sim.config.control_period, self.gap_m)
                # to the object's middle, from the person's side: the forearm stays level
                # behind the hand, away from the fingers on the object's top
                aim = sim.T_world_prop(self.target)[:3, 3] - np.array([0.0, 0.0, 0.04])
                towards = aim - person.palm()
                person.reach_goal = person.reach_goal + step * towards / np.linalg.norm(towards)
            if self.gap_m <= task.take_gap_m:
                self._near_since = t if self._near_since is None else self._near_since
                if t - self._near_since >= task.take_dwell_s - 1e-9:
                    self._grip(t)
            else:
                self._near_since = None
        elif self.state is Take.GRIPPING:
            if t - self.finger_contact_t >= self.LET_GO_S:
                self.state, self.release_t = Take.HOLDING, t
                self.release_gap_m = self.gap_m
        elif self.state is Take.HOLDING:  # the arm withdraws with the object
            s = min(1.0, (t - self.release_t) / 1.5)
            person.reach_goal = (1 - s) * self._reach_goal + s * self._chest()

    def _start_reach(self, t: float) -> None:
        person, d = self.person, self.draw
        yaw = person.placement.yaw
        front = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        right = np.array([math.sin(yaw), -math.cos(yaw), 0.0])
        root = np.array([*person.root_xy(), 0.0])
        goal = root + d.reach_forward_m * front + d.reach_side_m * right
        goal[2] = d.palm_height_m
        # within the arm's reach: drawn in horizontally towards the shoulder if need be
        person.update(t)
        shoulder = person.shoulder()
        reach = 0.92 * ARM_LENGTH_M
        dz = goal[2] - shoulder[2]
        flat = goal[:2] - shoulder[:2]
        room = math.sqrt(max(reach**2 - dz**2, 0.0))
        if np.linalg.norm(flat) > room:
            goal[:2] = shoulder[:2] + flat * room / np.linalg.norm(flat)
        person.start_reach(t, goal)
        self._reach_goal = person.reach_goal.copy()
        self.state, self.reach_t = Take.REACHING, t

    def _chest(self) -> np.ndarray:
        yaw = self.person.placement.yaw
        front = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        right = np.array([math.sin(yaw), -math.cos(yaw), 0.0])
        p = np.array([*self.person.root_xy(), 1.1])
        return p + 0.25 * front + 0.1 * right

    def _grip(self, t: float) -> None:
        T_hand = self.person.T_world_hand()
        self._T_hand_obj = invert(T_hand) @ self.sim.T_world_prop(self.target)
        to_body = np.array([*self.person.root_xy(), 0.0]) - T_hand[:3, 3]
        to_body[2] = 0.0
        self._to_body = to_body / max(np.linalg.norm(to_body), 1e-6)
        self.state, self.grip_t = Take.GRIPPING, t

    def _gap(self) -> float:
        """The gap [m] between the palm's surface and the object's (0 when touching);
        the two closest points go to ``_closest`` (6,)."""
        sim = self.sim
        gap = mujoco.mj_geomDistance(
            sim.model, sim.data, self._palm_geom, self._object_geom, 1.0, self._closest
        )
        return max(0.0, gap)

    # ------------------------------------------------------------- substep
    def __call__(self, sim) -> None:
        self._contacts(sim)
        if self.state not in (Take.GRIPPING, Take.HOLDING):
            return
        t = sim.time
        pull = min(self.task.pull_speed_m_s * (t - self.grip_t), self.draw.pull_m)
        T_goal = self.person.T_world_hand() @ self._T_hand_obj
        goal = T_goal[:3, 3] + pull * self._to_body
        T = sim.T_world_prop(self.target)
        v = sim.prop_velocity(self.target)
        f = self.STIFFNESS_N_M * (goal - T[:3, 3]) - self.DAMPING_N_S_M * v[:3]
        f[2] += self._mass * GRAVITY_M_S2  # the hand carries the weight
        norm = np.linalg.norm(f)
        if norm > self.draw.strength_n:
            f *= self.draw.strength_n / norm
        w = so3_log(T_goal[:3, :3] @ T[:3, :3].T)
        tau = self.ROT_STIFFNESS_NM_RAD * w - self.ROT_DAMPING_NMS_RAD * v[3:]
        tn = np.linalg.norm(tau)
        if tn > self.MAX_TORQUE_NM:
            tau *= self.MAX_TORQUE_NM / tn
        sim.apply_prop_force(self.target, f, tau)

    def _contacts(self, sim) -> None:
        if sim.data.ncon == 0:
            return
        if sim.fingers_touch(self.target):
            self.finger_contact_t = sim.time
        hits = sim.robot_person_contacts()
        if hits:
            self.robot_contacts.extend(hits)


class HandoverJudge:
    """Success of a hand-over from ground truth, updated every control step."""

    def __init__(self, sim, task: HandoverTask, script: PersonScript) -> None:
        self.sim, self.task, self.script = sim, task, script
        self.z_rest = sim.T_world_prop(task.target)[2, 3]
        self.table_z = sim.table_top_z
        self.lifted = False
        self.dropped = False
        self.held_by_person_s = 0.0
        self.closest_m = math.inf  # the base's closest approach to the person's body [m]
        # (the trunk, head and legs; contacts with any part count in PersonScript)
        m = sim.model
        self._base_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == sim.robot.base_body]
        arms = ("humerus", "radius", "wrist", "hand", "fingers", "thumb")
        self._body_geoms = [  # the trunk, head and legs: the arms reach out
            g
            for g in sim.person.geom_ids
            if m.body(m.geom_bodyid[g]).name[len(PREFIX) + 1 :] not in arms
        ]
        self._last_t = sim.time

    def update(self) -> None:
        sim, script, t = self.sim, self.script, self.sim.time
        z = sim.T_world_prop(self.task.target)[2, 3]
        self.lifted |= z - self.z_rest >= self.task.lift_height
        if self.lifted and z < self.table_z - 0.1:
            self.dropped = True
        if script.state is Take.HOLDING and t - script.finger_contact_t >= script.LET_GO_S:
            self.held_by_person_s += t - self._last_t
        self._last_t = t
        fromto = np.zeros(6)
        for a in self._base_geoms:
            for b in self._body_geoms:
                dist = mujoco.mj_geomDistance(sim.model, sim.data, a, b, 2.0, fromto)
                self.closest_m = min(self.closest_m, dist)

    def knocked_off(self) -> list[str]:
        return [
            n
            for n in self.sim.prop_names
            if n != self.task.target and self.sim.T_world_prop(n)[2, 3] < self.table_z
        ]

    def taken(self) -> bool:
        return self.held_by_person_s >= self.task.taken_hold_s and not self.dropped

    def tug_of_war(self) -> bool:
        s = self.script
        return s.state is Take.GRIPPING and self.sim.time - s.grip_t > self.task.tug_limit_s

    def failure(self) -> str | None:
        """Why the hand-over failed by the judge's account, or None (success so far)."""
        s = self.script
        if s.robot_contacts:
            return "robot_person_contact"
        if self.dropped:
            return "dropped"
        if self.knocked_off():
            return "knocked_off_prop"
        if self.tug_of_war():
            return "never_released"
        if s.release_gap_m is not None and s.release_gap_m > self.task.take_gap_m:
            return "released_far"
        if not self.taken():
            return "not_taken"
        return None
