"""One seeded fetch episode, as envs.episode.run_episode steps it.

The scene from the seed (envs.tasks.fetch.fetch_scene), the perception from the
spec (envs.perception_sources), the fetch mission on it [004 §6.1], and the judge
on ground truth (FetchJudge); the model tracker's OK reports are audited against
the truth at the time of each observation (envs.status_audit).
"""

from __future__ import annotations

from dataclasses import asdict, replace

import numpy as np

from envs.perception_sources import build_perception
from envs.sim import Simulation
from envs.status_audit import ModelTrackAudit
from envs.tasks.fetch import FetchJudge, FetchTaskConfig, fetch_scene
from envs.timing import Stopwatch, TimedModule
from servo.geometry.se3 import invert, so3_log
from servo.interfaces import Observation, TrackStatus
from servo.mission.fetch import FetchConfig, FetchMission, Phase

HOLD_AFTER_S = 0.5  # after the mission ends, its last state may still succeed this long [s]


def true_T_cam_obj(sim: Simulation, target: str) -> np.ndarray:
    """The target's true pose (4, 4) in the hand camera's frame, now."""
    return invert(sim.T_world_camera("hand")) @ sim.T_world_prop(target)


def mission_outcome(status, success: bool, failure: str | None) -> dict:
    """The record's outcome fields of a mission's final FetchStatus: success, failure
    and the phase it happened in, the final phase, time per phase, the grasp."""
    return {
        "success": bool(success),
        "failure": failure,
        "failure_phase": (
            status.failure_phase.value
            if status.failure_phase
            else (None if success else status.phase.value)
        ),
        "final_phase": status.phase.value,
        "phase_durations_s": status.phase_durations,
        "grasp": status.grasp,
    }


class FetchEpisode:
    """Episode ``seed`` of ``task`` on the perception spec, aligned by ``servo``."""

    def __init__(
        self, task: FetchTaskConfig, seed: int, perception: str, servo: str, watch: Stopwatch
    ) -> None:
        self.task, self.perception, self.servo = task, perception, servo
        spec = task.check_perception(perception)
        self.scene = fetch_scene(task, seed)
        self.sim = Simulation(self.scene, observe_cameras=("hand",))
        self.obs = self.sim.reset(seed)
        modules = build_perception(self.sim, spec, seed, task.target)
        self.sim.timing = watch
        timed = modules.wrapped(lambda name, m: TimedModule(m, name, watch))
        self.audit = ModelTrackAudit(timed.model_tracker)  # its OK against the truth
        self.modules = modules.modules
        self.mission = FetchMission.from_perception(
            task.target, replace(timed, model_tracker=self.audit), FetchConfig(servo=servo)
        )
        self.judge = FetchJudge(self.sim, task)
        self.time_limit = task.time_limit
        self.object_error: tuple[float, float] | None = None  # last in ALIGN (m, deg)
        self._ending = False
        self._steps_after = 0

    def done(self) -> bool:
        """At the time limit or once the mission ended; then its last state may still
        count for HOLD_AFTER_S (e.g. the hold while parked)."""
        if not self._ending:
            if self.sim.time < self.time_limit and not self.mission.finished:
                return False
            self._ending = True
        if self.judge.success() or self.mission.phase is Phase.FAILED:
            return True
        self._steps_after += 1
        return self._steps_after > int(round(HOLD_AFTER_S / self.scene.control_period))

    def before_step(self, obs: Observation) -> None:
        T_true = true_T_cam_obj(self.sim, self.task.target)  # at obs's time
        self.audit.judge(T_true, self.task.target)
        if not self._ending and self.mission.phase is Phase.ALIGN:
            if self.mission.T_cam_obj is not None:  # the estimate vs the truth, same time
                dT = invert(T_true) @ self.mission.T_cam_obj
                self.object_error = (
                    float(np.linalg.norm(dT[:3, 3])),
                    float(np.rad2deg(np.linalg.norm(so3_log(dT[:3, :3])))),
                )

    def after_step(self, obs: Observation) -> None:
        self.judge.update()

    def failure(self, success: bool) -> str | None:
        """The record's failure reason (None on success)."""
        if success:
            return None
        status = self.mission.status()
        if status.failure:
            return status.failure.value
        if self.judge.knocked_off():
            return "knocked_off_prop"
        return "time_limit" if not self.mission.finished else "not_held"

    def record(self) -> dict:
        success = self.judge.success()
        status = self.mission.status()
        record = {
            "config": {
                "target": self.task.target,
                "perception": self.perception,
                "servo": self.servo,
                "robot_start": list(self.scene.robot_start),
                "props": [asdict(p) for p in self.scene.props],
            },
            **mission_outcome(status, success, self.failure(success)),
            "hold_time_s": round(self.judge.best_hold, 3),
            "drive_distance_m": round(self.judge.best_drive, 3),
            "knocked_off": self.judge.knocked_off(),
            # the model tracker's OK reports, and those beyond 1 cm or 5° of the truth
            "model_track_ok": self.audit.ok,
            "model_track_ok_wrong": self.audit.wrong,
        }
        if self.object_error is not None:
            record["object_pose_error_m"] = round(self.object_error[0], 5)
            record["object_pose_error_deg"] = round(self.object_error[1], 5)
        e = self.mission.pose_error
        if e is not None:
            record["servo_error_m"] = round(float(np.linalg.norm(e[:3])), 5)
            record["servo_error_deg"] = round(float(np.rad2deg(np.linalg.norm(e[3:]))), 5)
        return record

    def video_frame(self, obs: Observation) -> np.ndarray:
        """The hand camera (the 2-D track's window while transporting, the phase, the
        servo error) beside the external view."""
        import cv2

        from envs.video import label, side_by_side

        hand = obs.frames["hand"].image.copy()
        track = self.mission.track
        if (
            track is not None
            and self.mission.phase is Phase.TRANSPORT
            and track.status is not TrackStatus.LOST
        ):
            u0, v0, w, h = (int(round(x)) for x in track.window)
            cv2.rectangle(hand, (u0, v0), (u0 + w, v0 + h), (0, 255, 0), 1)
        lines = [f"phase: {self.mission.phase.value}", f"t = {obs.t:5.2f} s"]
        if self.mission.pose_error is not None:
            e = self.mission.pose_error
            lines.append(
                f"|e| {1000 * np.linalg.norm(e[:3]):.1f} mm "
                f"{np.rad2deg(np.linalg.norm(e[3:])):.1f} deg"
            )
        external = label(self.sim.render("external"), ["external view"])
        return side_by_side(label(hand, lines), external)
