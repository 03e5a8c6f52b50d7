"""Task "slip" [004 §6.2], [004 Figs. 17–19]: carry and place, a slip detected by vision.

The arm on its pedestal and the stand-alone camera (calibrated, eye-to-hand)
about 0.6 m from the work area, seeing it from the front and the side (two
faces of a box: depth is far better conditioned than face-on). A prop stands
on the table at a random position and yaw; the robot grasps it, lifts it
10 cm, carries it 15 cm sideways and puts it down (servo/mission/carry.py),
while its slip monitor watches the hand-object transform estimated by the
model tracker, which is told where the gripper is (``mask_gripper``).
Scenarios:

* ``stable``: nothing disturbs the grasp; any slip report is a false alarm.
* ``pull``: a person takes the object out of the gripper [004 Fig. 17]: once it
  is lifted 2 cm, after a random delay in ``pull_delay_s``, their hand grabs
  it and draws it away along the pads, sideways and up to ``pull_tilt_deg``
  downwards, at a random speed in ``pull_speed_m_s`` for a random distance
  in ``pull_distance_m`` — a spring-damper from the object to that moving
  hand point, its force bounded by a random strength in ``pull_force_n``
  (above the grip's friction capacity), so the object follows the hand once
  the friction gives. The robot's reaction: open the hand (``release``).
* ``heavy``: a heavy object (mass in ``heavy_mass_kg``) held with too little
  force: the grip's friction capacity (2 pads x friction x grip force) is a
  random share ``heavy_hold_ratio`` of its weight, so it slides out when
  lifted. The reaction: grip harder (``tighten``) and go on.

Judged from ground truth: the true hand-object transform's change since the
monitor's reference (the tool centre point frame against the prop's), the
moment its translation first exceeds 1 cm (a true slip), the detection
latency (first slip report minus that moment), and where the object ends up.
A slip run succeeds when the object truly slipped and the slip was reported
no earlier than the disturbance began (else ``missed``, ``false_alarm`` or
``no_true_slip``); a stable run when the object is placed within 2 cm of its
place with no alarm. After a reaction (stop or release) the run goes on
``after_slip_s`` with the object still tracked ([004 Fig. 19]'s sequence). The
record format is that of ``servo eval``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import ClassVar

import numpy as np

from envs.assets import prop_catalog
from envs.config import PropPlacement, SceneConfig
from envs.sim import Simulation
from envs.tasks.align_track import PedestalTask
from envs.timing import Stopwatch, TimedModule
from servo.errors import ConfigError
from servo.geometry.se3 import invert, look_at, so3_log
from servo.interfaces import Observation
from servo.mission.carry import AFTER_SLIP, CarryConfig, CarryMission, CarryPhase

SCENARIOS = ("stable", "pull", "heavy")
REACTIONS = {"stable": "stop", "pull": "release", "heavy": "tighten"}
TRUE_SLIP_M = 0.01  # a true slip: the object moved 1 cm in the hand
PLACED_M = 0.02  # a stable run puts the object within 2 cm of its place
PAD_FRICTION = 1.2  # the finger pads' sliding friction (parallel_gripper.xml)
GRAVITY_M_S2 = 9.81
CAMERA_OFFSET_M = np.array([0.35, -0.45, 0.25])  # tripod from the work area's centre (world)


@dataclass(frozen=True)
class SlipTask(PedestalTask):
    """What a carry-and-place run may look like (see the module docstring)."""

    mission: ClassVar[str] = "slip"
    prop: str = "rice_package"
    scenario: str = "stable"
    grip_force_n: float = 15.0
    pull_force_n: tuple[float, float] = (45.0, 80.0)
    pull_tilt_deg: float = 30.0
    pull_speed_m_s: tuple[float, float] = (0.1, 0.3)
    pull_distance_m: tuple[float, float] = (0.12, 0.2)
    pull_delay_s: tuple[float, float] = (0.2, 2.0)
    heavy_mass_kg: tuple[float, float] = (1.0, 1.5)
    heavy_hold_ratio: tuple[float, float] = (0.4, 0.8)
    max_time_s: float = 40.0
    after_slip_s: float = 1.5
    mask_gripper: bool = True

    def __post_init__(self) -> None:
        if self.prop not in prop_catalog():
            raise ConfigError(
                f"SlipTask.prop: unknown prop '{self.prop}'; props: {', '.join(prop_catalog())}"
            )
        if self.scenario not in SCENARIOS:
            raise ConfigError(
                f"SlipTask.scenario: unknown scenario '{self.scenario}'; scenarios: "
                f"{', '.join(SCENARIOS)}"
            )
        for name in (
            "pull_force_n",
            "pull_speed_m_s",
            "pull_distance_m",
            "pull_delay_s",
            "heavy_mass_kg",
            "heavy_hold_ratio",
        ):
            lo, hi = getattr(self, name)
            if not (0 <= lo <= hi):
                raise ConfigError(f"SlipTask.{name} must be a range 0 <= lo <= hi, got {(lo, hi)}")
        if not (0 < self.heavy_hold_ratio[1] < 1):
            raise ConfigError("SlipTask.heavy_hold_ratio must stay below 1 (the object slides)")
        if (
            min(self.grip_force_n, self.max_time_s) <= 0
            or self.after_slip_s < 0
            or not 0 <= self.pull_tilt_deg <= 90
        ):
            raise ConfigError(
                "SlipTask: grip force and max time must be > 0, after_slip_s >= 0, tilt in "
                f"[0, 90] deg, got {self}"
            )

    def episode(self, seed: int, perception: str, servo: str | None, watch: Stopwatch):
        """One carry-and-place run (:class:`SlipEpisode`)."""
        return SlipEpisode(self, seed, perception, watch)


@dataclass(frozen=True)
class Disturbance:
    """What the seed drew: the prop's start, and the pull or the heavy load."""

    start: tuple[float, float, float]  # (x [m], y [m], yaw [rad]) on the table
    pull_force_n: float = 0.0  # the person's strength
    pull_tilt_rad: float = 0.0  # downwards from the pads' direction
    pull_side: float = 1.0  # +1: along the gripper's +y, -1: along -y
    pull_speed_m_s: float = 0.0
    pull_distance_m: float = 0.0
    pull_delay_s: float = 0.0
    mass_kg: float | None = None
    grip_force_n: float = 15.0


class PersonPull:
    """A person's hand drawing a prop away: a spring-damper to a point moving along ``direction``.

    Called before every physics step (Simulation.substep_hook) from ``start``
    on; the force is bounded by the person's strength.
    """

    STIFFNESS_N_M, DAMPING_N_S_M = 1500.0, 60.0

    def __init__(self, prop: str, direction: np.ndarray, d: Disturbance) -> None:
        self.prop, self.direction, self.d = prop, direction / np.linalg.norm(direction), d
        self.t0: float | None = None
        self.anchor: np.ndarray | None = None

    def start(self, sim: Simulation) -> None:
        self.t0, self.anchor = sim.time, sim.T_world_prop(self.prop)[:3, 3].copy()

    def __call__(self, sim: Simulation) -> None:
        t = sim.time - self.t0
        moving = t < self.d.pull_distance_m / self.d.pull_speed_m_s
        travel = min(self.d.pull_speed_m_s * t, self.d.pull_distance_m)
        target = self.anchor + self.direction * travel
        v_target = self.direction * (self.d.pull_speed_m_s if moving else 0.0)
        x, v = sim.T_world_prop(self.prop)[:3, 3], sim.prop_velocity(self.prop)[:3]
        f = self.STIFFNESS_N_M * (target - x) - self.DAMPING_N_S_M * (v - v_target)
        norm = np.linalg.norm(f)
        if norm > self.d.pull_force_n:
            f *= self.d.pull_force_n / norm
        sim.apply_prop_force(self.prop, f)


def slip_setup(task: SlipTask, seed: int) -> tuple[SceneConfig, Disturbance]:
    rng = np.random.default_rng([seed, 0x511])
    start = (
        -0.2 + rng.uniform(-0.04, 0.04),
        -0.08 + rng.uniform(-0.04, 0.04),
        -math.pi / 2 + rng.uniform(-0.4, 0.4),
    )
    scene = SceneConfig(scene="pedestal", props=(PropPlacement(task.prop, *start),))
    if task.scenario == "pull":
        d = Disturbance(
            start,
            pull_force_n=float(rng.uniform(*task.pull_force_n)),
            pull_tilt_rad=math.radians(task.pull_tilt_deg) * float(rng.uniform(0, 1)),
            pull_side=float(rng.choice([-1.0, 1.0])),
            pull_speed_m_s=float(rng.uniform(*task.pull_speed_m_s)),
            pull_distance_m=float(rng.uniform(*task.pull_distance_m)),
            pull_delay_s=float(rng.uniform(*task.pull_delay_s)),
            grip_force_n=task.grip_force_n,
        )
    elif task.scenario == "heavy":
        mass = float(rng.uniform(*task.heavy_mass_kg))
        ratio = float(rng.uniform(*task.heavy_hold_ratio))
        grip = ratio * mass * GRAVITY_M_S2 / (2 * PAD_FRICTION)
        d = Disturbance(start, mass_kg=mass, grip_force_n=grip)
    else:
        d = Disturbance(start, grip_force_n=task.grip_force_n)
    return scene, d


def _person_pull(sim: Simulation, prop: str, d: Disturbance) -> PersonPull:
    """The person's pull from now: along the pads (gripper y), tilted down, horizontal part kept."""
    y = sim.T_world_tcp()[:3, 1] * d.pull_side
    y[2] = 0.0
    y /= max(np.linalg.norm(y), 1e-9)
    direction = math.cos(d.pull_tilt_rad) * y - math.sin(d.pull_tilt_rad) * np.array([0, 0, 1.0])
    pull = PersonPull(prop, direction, d)
    pull.start(sim)
    return pull


def _change_mm_deg(T_ee_obj_ref: np.ndarray, T_ee_obj: np.ndarray) -> tuple[np.ndarray, float]:
    """How the object moved in the hand: its origin's displacement (3,) [mm] in the gripper
    frame (x closing, z approach), and the angle [deg] it turned."""
    d = T_ee_obj[:3, 3] - T_ee_obj_ref[:3, 3]
    angle = np.linalg.norm(so3_log(T_ee_obj_ref[:3, :3].T @ T_ee_obj[:3, :3]))
    return 1000 * d, math.degrees(float(angle))


class SlipStage:
    """A run's world after the reset: the prop's mass (``heavy``), the stand-alone camera
    on its tripod facing the carry, where the prop starts and where it is to be put, and
    the person's pull (``pull``): started on ground truth once the prop is lifted 2 cm,
    after the drawn delay. Shared by the evaluation's episode and servo/Slip-v0."""

    def __init__(self, sim: Simulation, task: SlipTask, dist: Disturbance, place_offset_m):
        self.task, self.dist = task, dist
        if dist.mass_kg is not None:
            sim.set_prop_mass(task.prop, dist.mass_kg)
        self.start = sim.T_world_prop(task.prop)[:3, 3]  # [m, world]
        self.T_world_base = sim.T_world_base()
        self.place = self.start + self.T_world_base[:3, :3] @ np.asarray(place_offset_m)
        centre = 0.5 * (self.start + self.place)
        centre[2] += 0.05
        sim.place_camera("standalone", look_at(centre + CAMERA_OFFSET_M, centre), fovy_deg=45.0)
        self.lifted_at: float | None = None
        self.onset: float | None = None  # when the person began to pull [s]

    def script(self, sim: Simulation) -> None:
        """Before a physics step: start the pull when its time has come."""
        if self.task.scenario != "pull" or self.onset is not None:
            return
        if self.lifted_at is None and sim.T_world_prop(self.task.prop)[2, 3] > self.start[2] + 0.02:
            self.lifted_at = sim.time
        if self.lifted_at is not None and sim.time >= self.lifted_at + self.dist.pull_delay_s:
            self.onset = sim.time
            sim.substep_hook = _person_pull(sim, self.task.prop, self.dist)


class SlipEpisode:
    """Run ``seed`` of ``task``: grasp, lift, carry and place the prop while the slip
    monitor watches, the scenario's disturbance scripted on ground truth."""

    def __init__(self, task: SlipTask, seed: int, perception: str, watch: Stopwatch):
        self.task, self.perception = task, perception
        scene, self.dist = slip_setup(task, seed)
        self.scene = scene
        self.sim = sim = Simulation(scene, observe_cameras=("standalone",))
        sim.reset(seed)
        self.config = CarryConfig(
            grip_force_n=self.dist.grip_force_n,
            on_slip=REACTIONS[task.scenario],
            mask_gripper=task.mask_gripper,
        )
        self.stage = SlipStage(sim, task, self.dist, self.config.place_offset_m)
        self.start = self.stage.start
        self.obs = sim.observe()
        modules = task.perception_on(sim, perception, seed, 0x512)
        sim.timing = watch
        self.modules = modules.modules
        self.mission = CarryMission.from_perception(
            task.prop, modules.wrapped(lambda name, m: TimedModule(m, name, watch)), self.config
        )
        self.time_limit = self.end = task.max_time_s
        self.T_ref_true: np.ndarray | None = None  # the true T_ee_obj at the monitor's reference
        self.true_slip_t: float | None = None
        self.series = {
            "t": [],
            "true_mm": [],
            "true_deg": [],
            "est_mm": [],
            "est_deg": [],
            "slip": [],
        }
        self.n_samples = 0

    def done(self) -> bool:
        """At the time limit, or once the mission ended; after a reaction that keeps the
        object tracked (AFTER_SLIP), ``after_slip_s`` later."""
        if self.sim.time >= self.end:
            return True
        if self.mission.finished:
            if self.mission.phase not in AFTER_SLIP:
                return True
            self.end = min(self.end, self.sim.time + self.task.after_slip_s)
        return False

    def before_step(self, obs: Observation) -> None:
        sim, task, mission = self.sim, self.task, self.mission
        self.stage.script(sim)  # the disturbance, scripted on ground truth
        # the judge: the true hand-object change since the monitor's reference, at the
        # time of the observation the mission just used (before stepping on)
        if len(mission.samples) > self.n_samples:
            T_true = invert(sim.T_world_tcp()) @ sim.T_world_prop(task.prop)
            if self.T_ref_true is None:
                self.T_ref_true = T_true
            series = self.series
            for s in mission.samples[self.n_samples :]:
                true_mm, true_deg = _change_mm_deg(self.T_ref_true, T_true)
                series["t"].append(round(s.t, 3))
                series["true_mm"].append([round(float(v), 2) for v in true_mm])
                series["true_deg"].append(round(true_deg, 3))
                if s.T_ee_obj is None:
                    series["est_mm"].append(None)
                    series["est_deg"].append(None)
                else:  # the estimate against the first grasp's [004 Figs. 18–19]
                    est_mm, est_deg = _change_mm_deg(mission.T_ee_obj_grasp, s.T_ee_obj)
                    series["est_mm"].append([round(float(v), 2) for v in est_mm])
                    series["est_deg"].append(round(est_deg, 3))
                series["slip"].append(bool(s.slipping))
                if self.true_slip_t is None and np.linalg.norm(true_mm) > 1000 * TRUE_SLIP_M:
                    self.true_slip_t = s.t
            self.n_samples = len(mission.samples)

    def after_step(self, obs: Observation) -> None:
        pass

    def record(self) -> dict:
        T_world_obj = self.sim.T_world_prop(self.task.prop)
        place_error_m = float(np.linalg.norm(T_world_obj[:2, 3] - self.stage.place[:2]))
        on_table = bool(abs(T_world_obj[2, 3] - self.start[2]) < 0.01)
        return _record(
            self.task, self.perception, self.dist, self.mission, self.series, self.stage.onset,
            self.true_slip_t, place_error_m, on_table, self.sim.prop_mass(self.task.prop),
        )  # fmt: skip

    def video_frame(self, obs: Observation) -> np.ndarray:
        """The stand-alone camera with the phase, the time and the monitor's verdict."""
        from envs.video import label

        slipping = bool(self.series["slip"] and self.series["slip"][-1])
        lines = [f"phase: {self.mission.phase.value}", f"t = {obs.t:5.2f} s"]
        lines.append("slip!" if slipping else "no slip")
        return label(obs.frames["standalone"].image.copy(), lines)


def _verdict(
    scenario: str,
    detected_t: float | None,
    onset_t: float | None,
    true_slip_t: float | None,
    placed: bool,
    mission_failure: str | None,
) -> str | None:
    """A run's failure, None for a success (the module docstring's criteria)."""
    if scenario == "stable":
        if detected_t is not None:
            return "false_alarm"
        return None if placed else (mission_failure or "not_placed")
    if detected_t is None:
        return mission_failure or ("missed" if true_slip_t is not None else "no_true_slip")
    if scenario == "pull" and (onset_t is None or detected_t < onset_t):
        return "false_alarm"  # reported before the person pulled
    return None if true_slip_t is not None else "no_true_slip"


def _record(
    task, perception, dist, mission, series, onset, true_slip_t, place_error_m, on_table, mass,
) -> dict:  # fmt: skip
    detected_t = mission.slip_t
    placed = mission.phase is CarryPhase.DONE and on_table and place_error_m < PLACED_M
    failure = _verdict(task.scenario, detected_t, onset, true_slip_t, placed, mission.failure)
    latency = (
        round(detected_t - true_slip_t, 3)
        if detected_t is not None and true_slip_t is not None
        else None
    )
    est = [v for v in series["est_mm"] if v is not None]
    monitor_mm = [
        1000 * float(np.linalg.norm(s.dT_ee_obj[:3, 3]))
        for s in mission.samples
        if s.dT_ee_obj is not None
    ]
    return {
        "success": failure is None,
        "failure": failure,
        "failure_phase": None if failure is None else mission.phase.value,
        "config": {
            "task": asdict(task),
            "perception": perception,
            "disturbance": asdict(dist),
            "mass_kg": round(mass, 3),
        },
        "scenario": task.scenario,
        "pull_onset_s": None if onset is None else round(onset, 3),
        "true_slip_s": None if true_slip_t is None else round(true_slip_t, 3),
        "detected_s": None if detected_t is None else round(detected_t, 3),
        "latency_s": latency,
        "max_true_mm": round(
            max((float(np.linalg.norm(v)) for v in series["true_mm"]), default=0.0), 2
        ),
        "max_est_mm": round(max((float(np.linalg.norm(v)) for v in est), default=0.0), 2),
        "max_monitor_mm": round(max(monitor_mm, default=0.0), 2),  # the filtered change
        "track_gaps": sum(v is None for v in series["est_mm"]),
        "final_phase": mission.phase.value,
        "mission_failure": mission.failure,
        "placed": bool(placed),
        "place_error_mm": round(1000 * place_error_m, 1),
        "phase_durations": mission.durations,
        "series": series,
    }
