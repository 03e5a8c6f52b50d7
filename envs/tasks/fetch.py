"""Task "fetch" [004 §6.1]: bring the target from the dinner table.

The robot starts 1.5-3 m from the table, roughly facing it; the target stands
on the near half of the table among 2-4 distractors at random positions and
yaws; lighting is randomised. Everything random is drawn from the seed.

Success (judged from ground truth by :class:`FetchJudge`): the target held at
least 10 cm above its resting height for 2 s, the base driven 0.5 m away with
it, and no other prop knocked off the table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from envs.assets import prop_catalog
from envs.conditions import conditions
from envs.config import (
    TABLE_HALF_X_M,
    TABLE_HALF_Y_M,
    PropPlacement,
    Randomization,
    SceneConfig,
    footprint_radius,
    footprints_clear,
)
from envs.tasks.base import EpisodeTask
from servo.errors import ConfigError
from servo.mission.fetch_config import SERVO_LAWS

TABLE_CENTRE_XY = (2.6, 0.0)  # living_room.xml: dinner_table


@dataclass(frozen=True)
class FetchTaskConfig(EpisodeTask):
    """What a fetch episode may look like.

    Attributes:
        target: the prop to fetch.
        distractors: (min, max) number of other props on the table.
        start_distance: (min, max) distance of the base centre from the table's near edge [m].
        start_lateral: max |y| of the start [m]; start_heading: max heading error [rad].
        target_depth: (min, max) distance of the target's centre from the near edge [m].
        randomization: lighting, texture hue and camera noise (prop poses are drawn here).
        time_limit: of simulated time [s].
        lift_height, hold_time, drive_distance: success thresholds [m, s, m].
        conditions: the appearance conditions' preset (envs.conditions: clean, paper, hard).
    """

    target: str = "rice_package"
    distractors: tuple[int, int] = (2, 4)
    start_distance: tuple[float, float] = (1.5, 3.0)
    start_lateral: float = 0.5
    start_heading: float = math.radians(20.0)
    target_depth: tuple[float, float] = (0.08, 0.22)
    randomization: Randomization = field(
        default_factory=lambda: Randomization(light=0.3, camera_noise=0.0)
    )
    time_limit: float = 120.0
    lift_height: float = 0.10
    hold_time: float = 2.0
    drive_distance: float = 0.5
    conditions: str = "clean"
    mission: ClassVar[str] = "fetch"
    servo_laws: ClassVar[tuple[str, ...]] = SERVO_LAWS

    def __post_init__(self) -> None:
        conditions(self.conditions)  # names an unknown preset
        names = list(prop_catalog())
        if self.target not in names:
            raise ConfigError(
                f"FetchTaskConfig.target: unknown prop '{self.target}'; "
                f"valid props: {', '.join(names)}"
            )
        lo, hi = self.distractors
        if not 0 <= lo <= hi <= len(names) - 1:
            raise ConfigError(
                f"FetchTaskConfig.distractors must satisfy 0 <= min <= max <= "
                f"{len(names) - 1}, got {self.distractors}"
            )
        if not 0.8 <= self.start_distance[0] <= self.start_distance[1] <= 3.5:
            raise ConfigError(
                f"FetchTaskConfig.start_distance must lie in [0.8, 3.5] m, got "
                f"{self.start_distance}"
            )

    def check_perception(self, perception: str) -> dict[str, str]:
        """Every module may be vision, oracle or a plug-in here."""
        from servo.perception import FETCH_MODULES, parse_perception

        return parse_perception(perception, FETCH_MODULES)

    def prepare(self, perception: str, progress: bool = True, report=None) -> float:
        """Load or train the vision detector's and pose initialiser's models [s]."""
        from envs.training import cache_dir, prepare_vision

        spec = self.check_perception(perception)
        vision = [m for m, source in spec.items() if source == "vision"]
        if not {"detector", "pose_init"} & set(vision):
            return 0.0
        say = report or (lambda line: None)
        say(f"vision models: loading from {cache_dir()} (trained once when missing, then cached)")
        return prepare_vision(self.target, vision, log=say, progress=progress)

    def episode(self, seed: int, perception: str, servo: str | None, watch):
        """One fetch episode (envs.tasks.fetch_episode; ``servo``: pbvs, the default, or ibvs)."""
        from envs.tasks.fetch_episode import FetchEpisode

        return FetchEpisode(self, seed, perception, servo or "pbvs", watch)


def fetch_scene(task: FetchTaskConfig, seed: int) -> SceneConfig:
    """The scene of episode ``seed``: robot start and props on the table."""
    rng = np.random.default_rng([seed, 0xFE7C])
    others = [n for n in prop_catalog() if n != task.target]
    n = int(rng.integers(task.distractors[0], task.distractors[1] + 1))
    distractors = list(rng.choice(others, size=n, replace=False))
    for _ in range(500):
        depth = rng.uniform(*task.target_depth)
        placed = [
            PropPlacement(
                task.target,
                -TABLE_HALF_X_M + depth,
                rng.uniform(-0.3, 0.3),
                rng.uniform(-math.pi, math.pi),
            )
        ]
        for name in distractors:
            rd = footprint_radius(name)
            placed.append(
                PropPlacement(
                    name,
                    rng.uniform(-TABLE_HALF_X_M + rd, TABLE_HALF_X_M - rd),
                    rng.uniform(-TABLE_HALF_Y_M + rd, TABLE_HALF_Y_M - rd),
                    rng.uniform(-math.pi, math.pi),
                )
            )
        # Keep 4 cm between footprints, and a clear lane around the target for the fingers.
        ok = footprints_clear(
            {p.name: (p.x, p.y) for p in placed},
            lambda a, b: 0.08 if task.target in (a, b) else 0.04,
        )
        if ok:
            break
    else:  # pragma: no cover - the table has room for 5 props
        raise ConfigError("could not place the fetch props without overlap")
    distance = rng.uniform(*task.start_distance)
    y0 = rng.uniform(-task.start_lateral, task.start_lateral)
    x0 = TABLE_CENTRE_XY[0] - TABLE_HALF_X_M - distance
    heading = math.atan2(TABLE_CENTRE_XY[1] - y0, TABLE_CENTRE_XY[0] - x0)
    yaw = heading + rng.uniform(-task.start_heading, task.start_heading)
    return SceneConfig(
        scene="living_room",
        props=tuple(placed),
        robot_start=(x0, y0, yaw),
        randomization=task.randomization,
        conditions=conditions(task.conditions),
    )


class FetchJudge:
    """Success of a fetch episode from ground truth, updated every control step."""

    def __init__(self, sim, task: FetchTaskConfig) -> None:
        self.sim, self.task = sim, task
        self.z_rest = sim.T_world_prop(task.target)[2, 3]
        self.table_z = sim.table_top_z
        self.held_since: float | None = None
        self.base_at_lift: np.ndarray | None = None
        self.best_hold = 0.0
        self.best_drive = 0.0
        self.succeeded = False

    def update(self) -> None:
        sim, task = self.sim, self.task
        lifted = sim.T_world_prop(task.target)[2, 3] - self.z_rest >= task.lift_height
        base_xy = sim.T_world_base()[:2, 3]
        if lifted:
            if self.held_since is None:
                self.held_since, self.base_at_lift = sim.time, base_xy.copy()
            hold = sim.time - self.held_since
            drive = float(np.linalg.norm(base_xy - self.base_at_lift))
            self.best_hold = max(self.best_hold, hold)
            self.best_drive = max(self.best_drive, drive)
            if hold >= task.hold_time and drive >= task.drive_distance:
                self.succeeded = True
        else:
            self.held_since = None

    def knocked_off(self) -> list[str]:
        """Props other than the target whose centre is below the table top."""
        return [
            n
            for n in self.sim.prop_names
            if n != self.task.target and self.sim.T_world_prop(n)[2, 3] < self.table_z
        ]

    def success(self) -> bool:
        return self.succeeded and not self.knocked_off()
