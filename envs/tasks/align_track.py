"""Task "align_track" [004 §5.4.1], [004 Figs. 13–14]: keep a pose relative to a moving object.

The arm on its pedestal, the stand-alone camera on its tripod (eye-to-hand,
calibrated) 0.7 m in front of the object's start, 21° above it. A prop
stands on the table at a random position and yaw; for ``still_s`` it rests
while the gripper servos from the ready posture to the predefined pose
relative to it (the chosen grasp's pre-grasp), then a kinematic mover
pushes and turns it on the table for ``move_s``: a smooth displacement
A (1 - cos(2 pi t / period)) in a random direction and a yaw
B (1 - cos(2 pi t / period)), starting from rest, with peak speeds drawn in
[0.5, 1] x ``max_speed_m_s`` and ``max_turn_rad_s``. Everything random comes
from the seed.

Judged from ground truth every control step: the gripper's pose (forward
kinematics) against the desired pose on the true object. Per run: the time
to first come within 1 cm / 3°, and while the object moves the mean and p95
of the translation and rotation errors and the share of time within 1 cm / 3°;
a success is converged within 5 s and within 1 cm / 3° for 90 % of the moving
time (the record format of ``servo eval``).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from typing import ClassVar

import numpy as np

from envs.assets import prop_catalog
from envs.config import PropPlacement, SceneConfig
from envs.records import run_recorded
from envs.sim import Simulation
from servo.errors import ConfigError
from servo.geometry.se3 import invert, look_at
from servo.mission.align_track import AlignPhase, AlignTrackMission, pose_error_m_deg
from servo.perception import is_factory_reference, plugin_module

WITHIN_M, WITHIN_DEG = 0.01, 3.0
CONVERGE_S, HOLD_SHARE = 5.0, 0.9  # success: converged within 5 s, held 90 % of the moving time
CAMERA_OFFSET_M = np.array([0.0, -0.65, 0.25])  # tripod from the object's start (world)


class PedestalTask:
    """The Task methods the pedestal tasks share (align_track, slip): the object is found
    while it rests, so only the model tracker is not an oracle, and it needs no trained
    model; there is no alignment law to choose. A subclass gives ``_run(seed, spec)``."""

    servo_laws: ClassVar[tuple[str, ...]] = ()

    def check_perception(self, perception: str) -> dict[str, str]:
        """Only the model tracker may be vision or a plug-in on the pedestal."""
        return check_perception(perception)

    def prepare(self, perception: str, progress: bool = True, report=None) -> float:
        """Nothing to train: the pedestal's model tracker needs no learnt model."""
        return 0.0

    def run(self, seed: int, perception: str = "vision", servo: str | None = None) -> dict:
        """One run's record."""
        if servo is not None:
            raise ConfigError(f"{self.mission}: no alignment law to choose (servo={servo!r})")
        return self._run(seed, perception)


@dataclass(frozen=True)
class AlignTrackTask(PedestalTask):
    """What an align-and-track run may look like (see the module docstring)."""

    mission: ClassVar[str] = "align_track"
    prop: str = "rice_package"
    still_s: float = 5.0
    move_s: float = 12.0
    period_s: float = 8.0
    max_speed_m_s: float = 0.05
    max_turn_rad_s: float = math.radians(15.0)

    def __post_init__(self) -> None:
        if self.prop not in prop_catalog():
            raise ConfigError(
                f"AlignTrackTask.prop: unknown prop '{self.prop}'; props: "
                f"{', '.join(prop_catalog())}"
            )
        if min(self.still_s, self.move_s, self.period_s) <= 0:
            raise ConfigError(f"AlignTrackTask: durations must be > 0, got {self}")
        if not (0 <= self.max_speed_m_s <= 0.2 and 0 <= self.max_turn_rad_s <= 1.0):
            raise ConfigError(
                f"AlignTrackTask: speeds must be in [0, 0.2] m/s and [0, 1] rad/s, got {self}"
            )

    def _run(self, seed: int, perception: str) -> dict:
        return run_align_track_safe(self, seed, perception)


@dataclass(frozen=True)
class ObjectMotion:
    """The prop's table-frame pose over time: start (x, y, yaw), amplitudes, period."""

    start: tuple[float, float, float]
    amplitude_m: tuple[float, float]
    amplitude_rad: float
    still_s: float
    period_s: float

    def pose(self, t: float) -> tuple[float, float, float]:
        """(x [m], y [m], yaw [rad]) on the table at time t [s]."""
        u = max(0.0, t - self.still_s)
        s = 1.0 - math.cos(2 * math.pi * u / self.period_s)
        x0, y0, yaw0 = self.start
        return (
            x0 + self.amplitude_m[0] * s,
            y0 + self.amplitude_m[1] * s,
            yaw0 + self.amplitude_rad * s,
        )

    def peak_speed(self) -> tuple[float, float]:
        """Peak speed [m/s] and turn rate [rad/s]."""
        w = 2 * math.pi / self.period_s
        return float(np.hypot(*self.amplitude_m) * w), abs(self.amplitude_rad) * w


def place_tripod(sim: Simulation, prop: str) -> None:
    """The stand-alone camera on its tripod in front of the work area, 0.7 m from the
    object's start, looking at it."""
    centre = sim.T_world_prop(prop)[:3, 3]
    sim.place_camera("standalone", look_at(centre + CAMERA_OFFSET_M, centre), fovy_deg=45.0)


def align_track_setup(task: AlignTrackTask, seed: int) -> tuple[SceneConfig, ObjectMotion]:
    rng = np.random.default_rng([seed, 0xA11])
    start = (
        -0.2 + rng.uniform(-0.05, 0.05),
        rng.uniform(-0.12, 0.12),
        -math.pi / 2 + rng.uniform(-0.4, 0.4),
    )
    w = 2 * math.pi / task.period_s
    speed = rng.uniform(0.5, 1.0) * task.max_speed_m_s
    heading = rng.uniform(-math.pi, math.pi)
    turn = rng.uniform(0.5, 1.0) * task.max_turn_rad_s * rng.choice([-1.0, 1.0])
    a = speed / w  # the displacement A (1 - cos w t) peaks at 2 A (12.7 cm at 5 cm/s)
    amplitude = (a * math.cos(heading), a * math.sin(heading))
    motion = ObjectMotion(start, amplitude, turn / w, task.still_s, task.period_s)
    scene = SceneConfig(scene="pedestal", props=(PropPlacement(task.prop, *start),))
    return scene, motion


def tracking_filter():
    """The model tracker's pose filter on the pedestal tasks (objects resting, then moving)."""
    from servo.pose import PoseFilterConfig

    # The object rests, then moves at up to 5 cm/s and 15 deg/s: a velocity
    # that decays (tau 0.5 s) follows the motion and does not carry the pose
    # away while the object rests.
    return PoseFilterConfig(
        acceleration_m_s2=0.5, angular_acceleration_rad_s2=2.0, velocity_time_constant_s=0.5
    )


def check_perception(perception: str) -> dict:
    """The perception spec (module -> source) of a pedestal task: only the model tracker
    is not an oracle there (the object is found while it rests), so ``vision`` means
    the model tracker in vision; a factory reference may stand for it too."""
    from envs.episode import parse_perception

    spec = parse_perception(
        "model_tracker=vision" if perception.strip() == "vision" else perception
    )
    if any(spec[m] != "oracle" for m in spec if m != "model_tracker"):
        raise ConfigError(
            "the pedestal tasks (align_track, slip) run the model tracker as vision, oracle "
            "or a plug-in; the detector, 2-D tracker and pose initialiser are oracles there "
            "(the object is found while it rests), e.g. --perception model_tracker=vision"
        )
    return spec


def pedestal_modules(
    sim: Simulation, perception: str, rng_seed: list[int], pose_filter=None
) -> dict:
    """Detector, pose initialiser (oracles) and model tracker (vision or oracle) on the
    stand-alone camera; ``pose_filter`` for the edge tracker (default tracking_filter())."""
    from envs import oracles

    spec = check_perception(perception)
    rngs = np.random.default_rng(rng_seed).spawn(3)
    if is_factory_reference(spec["model_tracker"]):
        tracker = plugin_module("model_tracker", spec["model_tracker"])
    elif spec["model_tracker"] == "vision":
        from servo.pose import EdgeModelTracker, EdgeTrackerConfig

        # The initial pose is exact here (oracle initialiser): no coarse
        # pyramid level at the start, which can pull it onto the table's grain.
        config = EdgeTrackerConfig(start_levels=0, filter=pose_filter or tracking_filter())
        tracker = EdgeModelTracker(config)
    else:
        tracker = oracles.OracleModelTracker(sim, "standalone", rng=rngs[2])
    return {
        "detector": oracles.OracleDetector(sim, "standalone", rng=rngs[0]),
        "pose_init": oracles.OraclePoseInitializer(sim, "standalone", rng=rngs[1]),
        "model_tracker": tracker,
    }


def run_align_track(
    task: AlignTrackTask, seed: int, perception: str = "oracle", feed_forward: bool = True
) -> dict:
    """One seeded run; its record (JSON-serialisable) with the error time series."""
    from servo.mission.align_track import AlignTrackConfig

    t_wall = time.perf_counter()
    scene, motion = align_track_setup(task, seed)
    sim = Simulation(scene, observe_cameras=("standalone",))
    sim.reset(seed)
    place_tripod(sim, task.prop)
    obs = sim.observe()
    modules = pedestal_modules(sim, perception, [seed, 0xA12])
    mission = AlignTrackMission(
        task.prop,
        modules["detector"],
        modules["pose_init"],
        modules["model_tracker"],
        AlignTrackConfig(feed_forward=feed_forward),
    )
    T_world_base = sim.T_world_base()
    times, err_m, err_deg, est_m, est_deg = [], [], [], [], []
    try:
        while sim.time < task.still_s + task.move_s:
            command = mission.step(obs)
            x, y, yaw = motion.pose(sim.time + scene.control_period)
            sim.set_prop_pose(task.prop, (x, y), yaw)  # the kinematic mover
            obs = sim.step(command)
            if mission.grasp is None:
                continue
            T_base_obj = invert(T_world_base) @ sim.T_world_prop(task.prop)
            em, ed = pose_error_m_deg(mission.desired_ee(T_base_obj), obs.T_base_ee)
            times.append(round(sim.time, 3))
            err_m.append(em)
            err_deg.append(ed)
            # the estimate the law servoed on (last step's) against the truth now
            pm, pd = pose_error_m_deg(T_base_obj, mission.T_base_obj)
            est_m.append(pm)
            est_deg.append(pd)
    finally:
        sim.close()
    t, em, ed = np.array(times), np.array(err_m), np.array(err_deg)
    pm, pd = np.array(est_m), np.array(est_deg)
    within = (em < WITHIN_M) & (ed < WITHIN_DEG)
    moving = t > task.still_s
    first = np.flatnonzero(within)
    speed, turn = motion.peak_speed()
    converged = float(t[first[0]]) if len(first) else None
    share = float(within[moving].mean()) if moving.any() else 0.0
    success = converged is not None and converged <= CONVERGE_S and share >= HOLD_SHARE
    record = {
        "seed": seed,
        "task": "align_track",
        "success": bool(success),
        "failure": None
        if success
        else ("not_converged" if converged is None or converged > CONVERGE_S else "not_held"),
        "failure_phase": None if success else ("align" if converged is None else "track"),
        "sim_time_s": round(task.still_s + task.move_s, 3),
        "config": {
            "task": asdict(task),
            "perception": perception,
            "feed_forward": feed_forward,
            "peak_speed_m_s": round(speed, 4),
            "peak_turn_deg_s": round(math.degrees(turn), 2),
        },
        "converged_s": None if converged is None else round(converged, 3),
        "moving_mean_mm": round(1000 * float(em[moving].mean()), 2) if moving.any() else None,
        "moving_p95_mm": round(1000 * float(np.percentile(em[moving], 95)), 2)
        if moving.any()
        else None,
        "moving_mean_deg": round(float(ed[moving].mean()), 3) if moving.any() else None,
        "moving_p95_deg": round(float(np.percentile(ed[moving], 95)), 3) if moving.any() else None,
        "moving_within_share": round(share, 4),
        "object_estimate_mean_mm": round(1000 * float(pm.mean()), 2) if len(pm) else None,
        "object_estimate_mean_deg": round(float(pd.mean()), 3) if len(pd) else None,
        "still_estimate_mean_mm": round(1000 * float(pm[~moving].mean()), 2)
        if (~moving).any()
        else None,
        "reinitialisations": mission.reinitialisations,
        "final_phase": mission.phase.value,
        "tracking": mission.phase is AlignPhase.TRACK,
        "series": {
            "t": times,
            "err_mm": [round(1000 * e, 2) for e in err_m],
            "err_deg": [round(e, 3) for e in err_deg],
        },  # fmt: skip
        "wall_time_s": round(time.perf_counter() - t_wall, 3),
    }
    return record


def run_align_track_safe(task: AlignTrackTask, seed: int, perception: str = "oracle") -> dict:
    """run_align_track, but an exception becomes a failed record with its traceback."""
    config = {"task": asdict(task), "perception": perception}
    return run_recorded(
        "align_track", seed, config, lambda: run_align_track(task, seed, perception)
    )
