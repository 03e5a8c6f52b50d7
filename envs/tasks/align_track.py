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
from dataclasses import asdict, dataclass
from typing import ClassVar

import numpy as np

from envs.assets import prop_catalog
from envs.config import PropPlacement, SceneConfig
from envs.perception_sources import build_perception
from envs.sim import Simulation
from envs.tasks.base import EpisodeTask
from envs.timing import Stopwatch, TimedModule
from servo.errors import ConfigError
from servo.geometry.se3 import invert, look_at
from servo.interfaces import Observation
from servo.mission.align_track import (
    AlignPhase,
    AlignTrackConfig,
    AlignTrackMission,
    pose_error_m_deg,
)
from servo.perception import TASK_MODULES, Perception, parse_perception

WITHIN_M, WITHIN_DEG = 0.01, 3.0
CONVERGE_S, HOLD_SHARE = 5.0, 0.9  # success: converged within 5 s, held 90 % of the moving time
CAMERA_OFFSET_M = np.array([0.0, -0.65, 0.25])  # tripod from the object's start (world)


class PedestalTask(EpisodeTask):
    """The Task methods the pedestal tasks share (align_track, slip): the object is found
    while it rests, so only the model tracker (and the slip monitor, where the task has
    one) is not an oracle, and it needs no trained model; there is no alignment law to
    choose."""

    servo_laws: ClassVar[tuple[str, ...]] = ()

    def check_perception(self, perception: str) -> dict[str, str]:
        """Only the model tracker and the slip monitor may be vision or a plug-in."""
        return check_perception(perception, TASK_MODULES[self.mission])

    def prepare(self, perception: str, progress: bool = True, report=None) -> float:
        """Nothing to train: the pedestal's model tracker needs no learnt model."""
        return 0.0

    def perception_on(self, sim: Simulation, perception: str, seed: int, salt: int) -> Perception:
        """The run's modules on the stand-alone camera (the pedestal's vision settings)."""
        spec = self.check_perception(perception)
        return build_perception(sim, spec, seed, self.prop, "standalone", self.mission, salt)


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
    feed_forward: bool = True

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

    def episode(self, seed: int, perception: str, servo: str | None, watch: Stopwatch):
        """One align-and-track run (:class:`AlignTrackEpisode`)."""
        return AlignTrackEpisode(self, seed, perception, watch)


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


def check_perception(perception: str, modules: tuple[str, ...]) -> dict:
    """The perception spec (module -> source) of a pedestal task: only the model tracker
    and the slip monitor are not oracles there (the object is found while it rests), so
    ``vision`` means those in vision; a factory reference may stand for them too."""
    free = ("model_tracker", "slip_monitor")
    spec = parse_perception(
        "model_tracker=vision" if perception.strip() == "vision" else perception, modules
    )
    if any(spec[m] != "oracle" for m in spec if m not in free):
        raise ConfigError(
            "the pedestal tasks (align_track, slip) run the model tracker (and slip's slip "
            "monitor) as vision, oracle or a plug-in; the detector, 2-D tracker and pose "
            "initialiser are oracles there (the object is found while it rests), e.g. "
            "--perception model_tracker=vision"
        )
    return spec


class AlignTrackEpisode:
    """Run ``seed`` of ``task``: the gripper to the pre-grasp of the resting object, then
    kept there while the mover pushes and turns it; judged every control step."""

    def __init__(self, task: AlignTrackTask, seed: int, perception: str, watch: Stopwatch):
        self.task, self.perception = task, perception
        self.scene, self.motion = align_track_setup(task, seed)
        self.sim = Simulation(self.scene, observe_cameras=("standalone",))
        self.sim.reset(seed)
        place_tripod(self.sim, task.prop)
        self.obs = self.sim.observe()
        modules = task.perception_on(self.sim, perception, seed, 0xA12)
        self.sim.timing = watch
        self.modules = modules.modules
        self.mission = AlignTrackMission.from_perception(
            task.prop,
            modules.wrapped(lambda name, m: TimedModule(m, name, watch)),
            AlignTrackConfig(feed_forward=task.feed_forward),
        )
        self.time_limit = task.still_s + task.move_s
        self.T_world_base = self.sim.T_world_base()
        self.times: list[float] = []
        self.err_m: list[float] = []
        self.err_deg: list[float] = []
        self.est_m: list[float] = []
        self.est_deg: list[float] = []

    def done(self) -> bool:
        return self.sim.time >= self.time_limit

    def before_step(self, obs: Observation) -> None:
        x, y, yaw = self.motion.pose(self.sim.time + self.scene.control_period)
        self.sim.set_prop_pose(self.task.prop, (x, y), yaw)  # the kinematic mover

    def after_step(self, obs: Observation) -> None:
        if self.mission.grasp is None:
            return
        T_base_obj = invert(self.T_world_base) @ self.sim.T_world_prop(self.task.prop)
        em, ed = pose_error_m_deg(self.mission.desired_ee(T_base_obj), obs.T_base_ee)
        self.times.append(round(self.sim.time, 3))
        self.err_m.append(em)
        self.err_deg.append(ed)
        # the estimate the law servoed on (last step's) against the truth now
        pm, pd = pose_error_m_deg(T_base_obj, self.mission.T_base_obj)
        self.est_m.append(pm)
        self.est_deg.append(pd)

    def record(self) -> dict:
        task, mission = self.task, self.mission
        t, em, ed = np.array(self.times), np.array(self.err_m), np.array(self.err_deg)
        pm, pd = np.array(self.est_m), np.array(self.est_deg)
        within = (em < WITHIN_M) & (ed < WITHIN_DEG)
        moving = t > task.still_s
        first = np.flatnonzero(within)
        speed, turn = self.motion.peak_speed()
        converged = float(t[first[0]]) if len(first) else None
        share = float(within[moving].mean()) if moving.any() else 0.0
        success = converged is not None and converged <= CONVERGE_S and share >= HOLD_SHARE
        failure = None
        if not success:
            failure = "not_converged" if converged is None or converged > CONVERGE_S else "not_held"

        def mean(x, scale=1.0, digits=2):
            return round(scale * float(x.mean()), digits) if len(x) else None

        def p95(x, scale=1.0, digits=2):
            return round(scale * float(np.percentile(x, 95)), digits) if len(x) else None

        return {
            "success": bool(success),
            "failure": failure,
            "failure_phase": None if success else ("align" if converged is None else "track"),
            "config": {
                "task": asdict(task),
                "perception": self.perception,
                "feed_forward": task.feed_forward,
                "peak_speed_m_s": round(speed, 4),
                "peak_turn_deg_s": round(math.degrees(turn), 2),
            },
            "converged_s": None if converged is None else round(converged, 3),
            "moving_mean_mm": mean(em[moving], 1000),
            "moving_p95_mm": p95(em[moving], 1000),
            "moving_mean_deg": mean(ed[moving], digits=3),
            "moving_p95_deg": p95(ed[moving], digits=3),
            "moving_within_share": round(share, 4),
            "object_estimate_mean_mm": mean(pm, 1000),
            "object_estimate_mean_deg": mean(pd, digits=3),
            "still_estimate_mean_mm": mean(pm[~moving], 1000),
            "reinitialisations": mission.reinitialisations,
            "final_phase": mission.phase.value,
            "tracking": mission.phase is AlignPhase.TRACK,
            "series": {
                "t": self.times,
                "err_mm": [round(1000 * e, 2) for e in self.err_m],
                "err_deg": [round(e, 3) for e in self.err_deg],
            },  # fmt: skip
        }

    def video_frame(self, obs: Observation) -> np.ndarray:
        """The stand-alone camera with the phase and the time."""
        from envs.video import label

        lines = [f"phase: {self.mission.phase.value}", f"t = {obs.t:5.2f} s"]
        return label(obs.frames["standalone"].image.copy(), lines)
