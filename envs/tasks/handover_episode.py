"""One seeded hand-over episode, as envs.episode.run_episode steps it: fetch, then
give the object to the tracked person.

The fetch's scene with the person (envs.tasks.handover.handover_scene), the
person's script (PersonScript) stepping beside the mission, the human tracker on
the room cameras (delivered late by its own update time where it is slower than
the control period), and the judge on ground truth (HandoverJudge).
"""

from __future__ import annotations

import math
from dataclasses import asdict, replace

import numpy as np

from envs.latency import DeliveredLate
from envs.perception_sources import build_perception
from envs.person import ROOM_CAMERAS, nearest_room_camera
from envs.robot import planar_transform
from envs.sim import Simulation
from envs.status_audit import ModelTrackAudit
from envs.tasks.fetch_episode import mission_outcome, true_T_cam_obj
from envs.tasks.handover import HandoverJudge, HandoverTask, PersonScript, handover_scene
from envs.timing import Stopwatch, TimedModule
from servo.geometry.se3 import invert
from servo.interfaces import Observation
from servo.mission.fetch import Phase
from servo.mission.handover import HandoverMission

OK_WRONG_M = 0.10  # a human tracker's OK palm farther than this from the truth is wrong [m]
AFTER_DONE_S = 3.0  # after the mission's end, the person's take is watched this long [s]
TRACKING = (Phase.FIND_PERSON, Phase.APPROACH_PERSON, Phase.OFFER)


class HandoverEpisode:
    """Episode ``seed`` of ``task`` on the perception spec (no alignment law to choose:
    the hand-over servos by PBVS)."""

    def __init__(
        self, task: HandoverTask, seed: int, perception: str, servo: str, watch: Stopwatch
    ) -> None:
        self.task, self.perception = task, perception
        spec = task.check_perception(perception)
        self.scene, self.draw = handover_scene(task, seed)
        self.sim = sim = Simulation(self.scene, observe_cameras=("hand",))
        self.obs = sim.reset(seed)
        modules = build_perception(sim, spec, seed, task.target)
        # the oracle looks at no image: no room camera is rendered for it
        self.room_cameras = tuple(ROOM_CAMERAS) if spec["human_tracker"] == "vision" else ()
        sim.timing = watch
        timed = modules.wrapped(lambda name, m: TimedModule(m, name, watch))
        self.human = DeliveredLate(  # a tracker slower than the control period delivers late
            timed.human_tracker, now=lambda: sim.time, period_s=self.scene.control_period
        )
        self.audit = ModelTrackAudit(timed.model_tracker)
        self.modules = modules.modules
        self.mission = HandoverMission.from_perception(
            task.target,
            replace(timed, model_tracker=self.audit, human_tracker=self.human),
            self.room_cameras,
            planar_transform(*self.scene.robot_start),  # the odometry frame in the room
        )
        self.script = PersonScript(sim, task, self.draw)
        self.judge = HandoverJudge(sim, task, self.script)
        self.time_limit = task.time_limit
        self.palm_errors: list[float] = []
        self.ok_wrong = 0  # OK reports of the palm beyond OK_WRONG_M
        self.tracking_s = 0.0  # simulated time the mission tracked the person [s]
        self._seen = self.mission.person_seen_at
        self._over = False
        self._done_at: float | None = None

    def done(self) -> bool:
        return self._over or self.sim.time >= self.time_limit

    def before_step(self, obs: Observation) -> None:
        sim, mission = self.sim, self.mission
        self.audit.judge(true_T_cam_obj(sim, self.task.target), self.task.target)
        if mission.person_seen_at is not None and mission.person_seen_at != self._seen:
            self.palm_errors.append(float(np.linalg.norm(mission.palm_room - sim.person.palm())))
            self.ok_wrong += self.palm_errors[-1] > OK_WRONG_M
        if mission.phase in TRACKING:
            self.tracking_s += self.scene.control_period
        self.script.control()
        cameras = mission.cameras()
        if self.human.busy_at(sim.time + self.scene.control_period):  # it will not look
            cameras = tuple(c for c in cameras if c not in self.room_cameras)
        sim.observe_cameras = cameras

    def after_step(self, obs: Observation) -> None:
        self.judge.update()
        self._seen = self.mission.person_seen_at
        judge, mission = self.judge, self.mission
        if mission.phase is Phase.FAILED or judge.dropped or judge.tug_of_war():
            self._over = True
        elif mission.finished:
            self._done_at = self.sim.time if self._done_at is None else self._done_at
            self._over = judge.taken() or self.sim.time - self._done_at > AFTER_DONE_S

    def record(self) -> dict:
        status = self.mission.status()
        judged = self.judge.failure()
        mission_failure = status.failure.value if status.failure else None
        if mission_failure is None and judged == "not_taken" and not self.mission.finished:
            judged = "time_limit"
        failure = mission_failure or judged
        script, watch = self.script, self.sim.timing
        human_s = watch.seconds.get("human_tracker", 0.0)
        errors = self.palm_errors
        return {
            "config": {
                "target": self.task.target,
                "perception": self.perception,
                "robot_start": list(self.scene.robot_start),
                "props": [asdict(p) for p in self.scene.props],
                "person": asdict(self.scene.person),
                "take": asdict(self.draw),
            },
            **mission_outcome(status, failure is None, failure),
            # the palm-object gap when the fingers let go, and the time from the reach [s]
            "release_gap_m": _round(script.release_gap_m),
            "reach_to_release_s": _round(
                None
                if script.release_t is None or script.reach_t is None
                else script.release_t - script.reach_t
            ),
            "taken": self.judge.taken(),
            "held_by_person_s": round(self.judge.held_by_person_s, 3),
            "closest_base_to_person_m": _round(self.judge.closest_m),
            "robot_person_contacts": len(script.robot_contacts),
            "robot_person_contact_geoms": sorted({f"{a}|{b}" for a, b in script.robot_contacts})[
                :5
            ],
            "palm_error_median_m": _round(float(np.median(errors)) if errors else None),
            "palm_error_p90_m": _round(float(np.percentile(errors, 90)) if errors else None),
            # the tracker's OK reports used, and those whose palm was OK_WRONG_M off the truth
            "human_tracker_ok": len(errors),
            "human_tracker_ok_wrong": int(self.ok_wrong),
            # the human tracker's own updates, their mean wall time, and the estimates it
            # delivered per second of simulated tracking (late by its time where slow)
            "human_tracker_updates": self.human.updates,
            "human_tracker_ms_per_update": _round(1000 * human_s / max(self.human.updates, 1)),
            "human_tracker_rate_hz": _round(
                self.human.delivered / self.tracking_s if self.tracking_s else None, 2
            ),
            "knocked_off": self.judge.knocked_off(),
            "model_track_ok": self.audit.ok,
            "model_track_ok_wrong": self.audit.wrong,
        }

    def video_frame(self, obs: Observation) -> np.ndarray:
        """The hand camera (phase, time) beside the room camera nearest the person with
        the tracked joints drawn on it."""
        from envs.video import label, side_by_side

        lines = [f"phase: {self.mission.phase.value}", f"t = {obs.t:5.2f} s"]
        hand = label(obs.frames["hand"].image.copy(), lines)
        room = label(
            room_view(self.sim, self.mission.person), ["room camera: tracked joints, palm red"]
        )
        return side_by_side(hand, room)


def _round(x: float | None, digits: int = 4) -> float | None:
    return None if x is None or not math.isfinite(x) else round(float(x), digits)


def room_view(sim: Simulation, pose, width: int = 320, height: int = 240) -> np.ndarray:
    """(H, W, 3) the room camera nearest the person, with the joints of ``pose`` (a
    HumanPose, room frame; None draws nothing) on it, the palm in red."""
    import cv2

    name = nearest_room_camera(sim.person.root_xy())
    image = sim.render(name, width, height).copy()
    if pose is not None and len(pose.joint_names):
        camera = sim.camera_model(name, width, height)
        T = invert(sim.T_world_camera(name))
        P = pose.joint_positions @ T[:3, :3].T + T[:3, 3]
        uv, seen = camera.project_masked(P, near=0.05)
        for (u, v), in_front, joint in zip(uv, seen, pose.joint_names, strict=True):
            if in_front:
                colour = (230, 40, 40) if joint == "rpalm" else (40, 220, 40)
                cv2.circle(image, (int(round(u)), int(round(v))), 3, colour, -1)
    return image
