"""One seeded hand-over episode: fetch, then give the object to the tracked person.

``run_handover_episode(task, seed, perception)`` is what ``servo eval handover``
runs for each seed and ``servo demo --mission handover`` replays with a video:
the fetch's loop (envs.episode) with the person's script (envs.tasks.handover)
stepping beside the mission, and the human tracker on the room cameras.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict

import numpy as np
from tqdm import tqdm

from envs import oracles
from envs.episode import BAR, build_perception, mission_outcome, timed_step
from envs.latency import DeliveredLate
from envs.person import nearest_room_camera
from envs.records import run_recorded
from envs.robot import planar_transform
from envs.sim import Simulation
from envs.status_audit import ModelTrackAudit
from envs.tasks.handover import HandoverJudge, HandoverTask, PersonScript, handover_scene
from envs.timing import Stopwatch, TimedModule
from servo.geometry.se3 import invert
from servo.mission.fetch import Phase
from servo.mission.handover import HandoverMission
from servo.perception import HANDOVER_MODULES, MODULES

OK_WRONG_M = 0.10  # a human tracker's OK palm farther than this from the truth is wrong [m]
AFTER_DONE_S = 3.0  # after the mission's end, the person's take is watched this long [s]


def build_human_tracker(sim: Simulation, source: str, seed: int):
    """(the episode's human tracker, the room cameras it looks through).

    ``oracle``: the posed person's joints (no image rendered for it). ``vision``:
    [002]'s constrained tracker on the four room cameras as RGB-D sensors
    (servo.human.constrained.room_tracker.RoomBodyTracker), against the empty room's
    depth (envs.room_depth), the robot's own links boxed out by its kinematics.
    """
    if source == "oracle":
        return oracles.OracleHumanTracker(sim, rng=np.random.default_rng([seed, 0x4B])), ()
    from envs.capture import humanoid_body_model
    from envs.person import ROOM_CAMERAS, humanoid_model
    from servo.human.common.depth import DepthBackground
    from servo.human.constrained.room_tracker import RoomBodyTracker

    cameras = tuple(ROOM_CAMERAS)
    sim.enable_depth(cameras, seed)
    backgrounds = {n: DepthBackground(sim.room_depth.empty_room(n)) for n in cameras}
    km = humanoid_model()
    return RoomBodyTracker(humanoid_body_model(km), km.qpos0, backgrounds, seed=seed), cameras


def run_handover_episode(
    task: HandoverTask,
    seed: int,
    perception: str = "oracle",
    video: str | None = None,
    progress: bool = False,
    on_step=None,
) -> dict:
    """Run one hand-over episode; return its record (JSON-serialisable).

    ``on_step(sim, obs, mission, script)``, if given, is called after every control step
    (the simulation, the new observation, the mission, the person's PersonScript): for
    pictures and custom logs; it must not change the simulation.
    """
    t_wall = time.perf_counter()
    spec = task.check_perception(perception)
    scene, draw = handover_scene(task, seed)
    sim = Simulation(scene, observe_cameras=("hand",))
    obs = sim.reset(seed)
    modules = build_perception(sim, {m: spec[m] for m in MODULES}, seed)
    watch = sim.timing = Stopwatch()
    timed = {m: TimedModule(getattr(modules, m), m, watch) for m in MODULES}
    human_tracker, room_cameras = build_human_tracker(sim, spec["human_tracker"], seed)
    human = DeliveredLate(  # a tracker slower than the control period delivers late
        TimedModule(human_tracker, "human_tracker", watch),
        now=lambda: sim.time,
        period_s=scene.control_period,
    )
    audit = ModelTrackAudit(timed["model_tracker"])
    mission = HandoverMission(
        task.target,
        timed["detector"],
        timed["tracker"],
        timed["pose_init"],
        audit,
        human,
        room_cameras,  # none for the oracle: no room camera is rendered for it
        planar_transform(*scene.robot_start),  # the odometry frame in the room
    )
    script = PersonScript(sim, task, draw)
    judge = HandoverJudge(sim, task, script)
    writer = None
    if video is not None:
        from envs.video import Mp4Writer

        writer = Mp4Writer(video, fps=1.0 / scene.control_period)
    palm_errors: list[float] = []
    ok_wrong = 0  # OK reports of the palm beyond OK_WRONG_M
    tracking_s = 0.0  # simulated time the mission tracked the person [s]
    bar = tqdm(total=task.time_limit, unit="sim s", disable=not progress, bar_format=BAR)
    done_at = None
    try:
        while sim.time < task.time_limit:
            bar.update(sim.time - bar.n)
            bar.set_postfix_str(mission.phase.name, refresh=False)
            seen_before = mission.person_seen_at
            command = timed_step(mission, obs, watch, HANDOVER_MODULES)
            audit.judge(invert(sim.T_world_camera("hand")) @ sim.T_world_prop(task.target),
                        task.target)  # fmt: skip
            if mission.person_seen_at is not None and mission.person_seen_at != seen_before:
                palm_errors.append(float(np.linalg.norm(mission.palm_room - sim.person.palm())))
                ok_wrong += palm_errors[-1] > OK_WRONG_M
            if mission.phase in (Phase.FIND_PERSON, Phase.APPROACH_PERSON, Phase.OFFER):
                tracking_s += scene.control_period
            script.control()
            cameras = mission.cameras()
            if human.busy_at(sim.time + scene.control_period):  # it will not look at them
                cameras = tuple(c for c in cameras if c not in room_cameras)
            sim.observe_cameras = cameras
            obs = sim.step(command)
            judge.update()
            if writer is not None:
                writer.write(_video_frame(sim, obs, mission))
            if on_step is not None:
                on_step(sim, obs, mission, script)
            if mission.phase is Phase.FAILED or judge.dropped or judge.tug_of_war():
                break
            if mission.finished:
                done_at = sim.time if done_at is None else done_at
                if judge.taken() or sim.time - done_at > AFTER_DONE_S:
                    break
    finally:
        bar.close()
        if writer is not None:
            writer.close()
    status = mission.status()
    judged = judge.failure()
    mission_failure = status.failure.value if status.failure else None
    if mission_failure is None and judged == "not_taken" and not mission.finished:
        judged = "time_limit"
    failure = mission_failure or judged
    success = failure is None
    wall_s = time.perf_counter() - t_wall
    human_s = watch.seconds.get("human_tracker", 0.0)
    record = {
        "seed": seed,
        "task": "handover",
        "config": {
            "target": task.target,
            "perception": perception,
            "robot_start": list(scene.robot_start),
            "props": [asdict(p) for p in scene.props],
            "person": asdict(scene.person),
            "take": asdict(draw),
        },
        **mission_outcome(status, success, failure),
        # the palm-object gap when the fingers let go, and the time from the reach [s]
        "release_gap_m": _round(script.release_gap_m),
        "reach_to_release_s": _round(
            None
            if script.release_t is None or script.reach_t is None
            else script.release_t - script.reach_t
        ),
        "taken": judge.taken(),
        "held_by_person_s": round(judge.held_by_person_s, 3),
        "closest_base_to_person_m": _round(judge.closest_m),
        "robot_person_contacts": len(script.robot_contacts),
        "robot_person_contact_geoms": sorted({f"{a}|{b}" for a, b in script.robot_contacts})[:5],
        "palm_error_median_m": _round(float(np.median(palm_errors)) if palm_errors else None),
        "palm_error_p90_m": _round(float(np.percentile(palm_errors, 90)) if palm_errors else None),
        # the tracker's OK reports used, and those whose palm was OK_WRONG_M off the truth
        "human_tracker_ok": len(palm_errors),
        "human_tracker_ok_wrong": int(ok_wrong),
        # the human tracker's own updates, their mean wall time, and the estimates it
        # delivered per second of simulated tracking (late by its time where slow)
        "human_tracker_updates": human.updates,
        "human_tracker_ms_per_update": _round(1000 * human_s / max(human.updates, 1)),
        "human_tracker_rate_hz": _round(human.delivered / tracking_s if tracking_s else None, 2),
        "knocked_off": judge.knocked_off(),
        "sim_time_s": round(sim.time, 3),
        "wall_time_s": round(wall_s, 3),
        "wall_time_by_part_s": watch.record(wall_s),
        "model_track_ok": audit.ok,
        "model_track_ok_wrong": audit.wrong,
    }
    sim.close()
    return record


def _round(x: float | None, digits: int = 4) -> float | None:
    return None if x is None or not math.isfinite(x) else round(float(x), digits)


def run_handover_episode_safe(task: HandoverTask, seed: int, perception: str = "oracle") -> dict:
    """run_handover_episode, but an exception becomes a failed record with its traceback."""
    config = {"target": task.target, "perception": perception}
    return run_recorded(
        "handover", seed, config, lambda: run_handover_episode(task, seed, perception)
    )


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


def _video_frame(sim: Simulation, obs, mission: HandoverMission) -> np.ndarray:
    from envs.video import label, side_by_side

    lines = [f"phase: {mission.phase.value}", f"t = {obs.t:5.2f} s"]
    hand = label(obs.frames["hand"].image.copy(), lines)
    room = label(room_view(sim, mission.person), ["room camera: tracked joints, palm red"])
    return side_by_side(hand, room)
