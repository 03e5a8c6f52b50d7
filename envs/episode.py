"""One seeded episode: observe -> mission -> command -> step, judged from ground truth.

``run_episode(task, seed, perception)`` is what ``servo eval`` runs for each
seed and what ``servo demo --seed S`` replays (with a video): an episode is
fully determined by (task config, seed, perception spec).
"""

from __future__ import annotations

import functools
import time
from dataclasses import asdict

import numpy as np
from tqdm import tqdm

from envs import oracles
from envs.records import run_recorded
from envs.sim import Simulation
from envs.status_audit import ModelTrackAudit
from envs.tasks.fetch import FetchJudge, FetchTaskConfig, fetch_scene
from envs.timing import Stopwatch, TimedModule
from servo.geometry.se3 import invert, so3_log
from servo.interfaces import TrackStatus
from servo.mission.fetch import FetchConfig, FetchMission, Phase
from servo.perception import (
    MODULES,
    ModelLoaders,
    Perception,
    parse_perception,
    plugin_module,
    vision_module,
)

# The demo's progress bar: simulated seconds and the mission's phase.
BAR = "{l_bar}{bar}| {n:.1f}/{total:.0f} sim s [{elapsed}{postfix}]"
# The oracle of each module, seeded per episode (its random state in MODULES order).
# The slip monitor is not a perception module: the carry mission's is always the
# visual one (servo.grasp.VisualSlipMonitor) on the model tracker's estimates.
ORACLES = {
    "detector": oracles.OracleDetector,
    "tracker": oracles.OracleTracker2D,
    "pose_init": oracles.OraclePoseInitializer,
    "model_tracker": oracles.OracleModelTracker,
}


@functools.cache
def _recognition_templates() -> dict:
    from envs.training import load_or_train_recognition

    return load_or_train_recognition(log=lambda message: None)


def _recognition_template(label: str):
    return _recognition_templates()[label]


def _quiet_eigenspace(label: str):
    from envs.training import load_or_train_eigenspace

    # the grid that holds the close, steep views the mission initialises from
    return load_or_train_eigenspace(label, "mission", log=lambda message: None)


# The trained models of the vision modules, from envs.training's cache (trained on
# first use; `servo train` or envs.training.prepare_vision trains them ahead).
LOADERS = ModelLoaders(recognition=_recognition_template, eigenspace=_quiet_eigenspace)


def module_from(module: str, source: str, sim: Simulation, rng: np.random.Generator):
    """One perception module from its source: the oracle (seeded by ``rng``), the
    project's vision implementation, or a plug-in factory."""
    if source == "oracle":
        return ORACLES[module](sim, rng=rng)
    if source == "vision":
        return vision_module(module, LOADERS)
    return plugin_module(module, source)


def build_perception(sim: Simulation, spec: dict[str, str], seed: int) -> Perception:
    """The perception modules of an episode (oracles seeded from the episode seed)."""
    rngs = np.random.default_rng([seed, 0x0AC1E]).spawn(len(MODULES))
    return Perception(
        **{
            module: module_from(module, spec[module], sim, rng)
            for module, rng in zip(MODULES, rngs, strict=True)
        }
    )


def _true_T_cam_obj(sim: Simulation, target: str) -> np.ndarray:
    """The target's true pose (4, 4) in the hand camera's frame, now."""
    return invert(sim.T_world_camera("hand")) @ sim.T_world_prop(target)


def _object_pose_error(sim: Simulation, mission: FetchMission) -> tuple[float, float]:
    """Error (m, deg) of the mission's object pose estimate against the truth, now."""
    dT = invert(_true_T_cam_obj(sim, mission.target)) @ mission.T_cam_obj
    return float(np.linalg.norm(dT[:3, 3])), float(np.rad2deg(np.linalg.norm(so3_log(dT[:3, :3]))))


def _pose_errors(mission: FetchMission, object_error: tuple[float, float] | None) -> dict:
    """Last errors of the object pose estimate and of the servo."""
    out = {}
    if object_error is not None:
        out["object_pose_error_m"], out["object_pose_error_deg"] = object_error
    if mission.pose_error is not None:
        out["servo_error_m"] = float(np.linalg.norm(mission.pose_error[:3]))
        out["servo_error_deg"] = float(np.rad2deg(np.linalg.norm(mission.pose_error[3:])))
    return out


def timed_step(mission: FetchMission, obs, watch: Stopwatch, modules=MODULES):
    """mission.step(obs), its own time (less its perception ``modules``') as
    ``controller``."""
    t0, before = time.perf_counter(), sum(watch.seconds[m] for m in modules)
    command = mission.step(obs)
    perception = sum(watch.seconds[m] for m in modules) - before
    watch.seconds["controller"] += time.perf_counter() - t0 - perception
    return command


def run_episode(
    task: FetchTaskConfig,
    seed: int,
    perception: str = "oracle",
    video: str | None = None,
    servo: str = "pbvs",
    progress: bool = False,
    rerun: str | None = None,
) -> dict:
    """Run one fetch episode; return its record (JSON-serialisable).

    ``servo``: the alignment law, ``pbvs`` [004 §5.4.1] or ``ibvs`` [004 §5.4.2];
    ``progress``: a bar of the simulated time and the mission's phase (stderr);
    ``rerun``: an .rrd file to record the episode into (envs.rerun_log).
    """
    t_wall = time.perf_counter()
    spec = parse_perception(perception)
    scene = fetch_scene(task, seed)
    sim = Simulation(scene, observe_cameras=("hand",))
    obs = sim.reset(seed)
    modules = build_perception(sim, spec, seed)
    watch = sim.timing = Stopwatch()
    timed = {m: TimedModule(getattr(modules, m), m, watch) for m in MODULES}
    audit = ModelTrackAudit(timed["model_tracker"])  # its OK against the truth
    mission = FetchMission(
        task.target,
        timed["detector"],
        timed["tracker"],
        timed["pose_init"],
        audit,
        FetchConfig(servo=servo),
    )
    judge = FetchJudge(sim, task)
    writer = None
    if video is not None:
        from envs.video import Mp4Writer

        writer = Mp4Writer(video, fps=1.0 / scene.control_period)
    recorder = None
    if rerun is not None:
        from envs.rerun_log import RerunRecorder

        recorder = RerunRecorder(rerun, task.target)
    bar = tqdm(total=task.time_limit, unit="sim s", disable=not progress, bar_format=BAR)
    try:
        object_error = None
        while sim.time < task.time_limit and not mission.finished:
            bar.update(sim.time - bar.n)
            bar.set_postfix_str(mission.phase.name, refresh=False)
            command = timed_step(mission, obs, watch)
            audit.judge(_true_T_cam_obj(sim, task.target), task.target)  # obs's time
            if recorder is not None:
                recorder.log(sim, obs, mission)
            if mission.phase is Phase.ALIGN and mission.T_cam_obj is not None:
                object_error = _object_pose_error(sim, mission)  # estimate vs truth, same time
            obs = sim.step(command)
            judge.update()
            if writer is not None:
                writer.write(_video_frame(sim, obs, mission))
        # Let a finished mission's last state count (e.g. the hold while parked).
        for _ in range(int(round(0.5 / scene.control_period))):
            if judge.success() or mission.phase is Phase.FAILED:
                break
            obs = sim.step(timed_step(mission, obs, watch))
            judge.update()
    finally:
        bar.close()
        if writer is not None:
            writer.close()
        if recorder is not None:
            recorder.close()
    success = judge.success()
    status = mission.status()
    failure = (
        None
        if success
        else (
            status.failure.value
            if status.failure
            else (
                "knocked_off_prop"
                if judge.knocked_off()
                else "time_limit"
                if not mission.finished
                else "not_held"
            )
        )
    )
    record = {
        "seed": seed,
        "task": "fetch",
        "config": {
            "target": task.target,
            "perception": perception,
            "servo": servo,
            "robot_start": list(scene.robot_start),
            "props": [asdict(p) for p in scene.props],
        },
        **mission_outcome(status, success, failure),
        "hold_time_s": round(judge.best_hold, 3),
        "drive_distance_m": round(judge.best_drive, 3),
        "knocked_off": judge.knocked_off(),
        "sim_time_s": round(sim.time, 3),
        "wall_time_s": round(wall_s := time.perf_counter() - t_wall, 3),
        "wall_time_by_part_s": watch.record(wall_s),
        # the model tracker's OK reports, and those beyond 1 cm or 5° of the truth
        "model_track_ok": audit.ok,
        "model_track_ok_wrong": audit.wrong,
    }
    record.update({k: round(v, 5) for k, v in _pose_errors(mission, object_error).items()})
    sim.close()
    return record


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


def run_episode_safe(
    task: FetchTaskConfig, seed: int, perception: str = "oracle", servo: str = "pbvs"
) -> dict:
    """run_episode, but an exception becomes a failed record with its traceback."""
    config = {"target": task.target, "perception": perception, "servo": servo}
    return run_recorded(
        "fetch", seed, config, lambda: run_episode(task, seed, perception, servo=servo)
    )


def _video_frame(sim: Simulation, obs, mission: FetchMission) -> np.ndarray:
    import cv2

    from envs.video import label, side_by_side

    hand = obs.frames["hand"].image.copy()
    track = mission.track
    if (
        track is not None
        and mission.phase is Phase.TRANSPORT
        and track.status is not TrackStatus.LOST
    ):
        u0, v0, w, h = (int(round(x)) for x in track.window)
        cv2.rectangle(hand, (u0, v0), (u0 + w, v0 + h), (0, 255, 0), 1)
    lines = [f"phase: {mission.phase.value}", f"t = {obs.t:5.2f} s"]
    if mission.pose_error is not None:
        e = mission.pose_error
        lines.append(
            f"|e| {1000 * np.linalg.norm(e[:3]):.1f} mm {np.rad2deg(np.linalg.norm(e[3:])):.1f} deg"
        )
    return side_by_side(label(hand, lines), label(sim.render("external"), ["external view"]))
