"""The one episode runner: observe -> mission -> command -> step, judged from ground truth.

Every task (fetch, align_track, slip, handover) runs its episodes here. A task
builds one seeded :class:`Episode` — the scene from the seed, the simulation,
the perception from the spec, the mission on it, the judge — and
:func:`run_episode` steps it: the mission's command from the observation, the
task's own side of the world before and after each physics step (a scripted
person, a mover, a disturbance, the judge), a video or a Rerun recording on
request. The record is the task's fields plus what every record has: seed,
task, simulated and wall time, and where the wall time went (each perception
module, controller, rendering, physics). An episode is fully determined by
(task, seed, perception spec, alignment law).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Protocol

import numpy as np
from tqdm import tqdm

from envs.records import run_recorded
from envs.sim import Simulation
from envs.timing import Stopwatch
from servo.errors import ConfigError
from servo.interfaces import Observation

# The demo's progress bar: simulated seconds and the mission's phase.
BAR = "{l_bar}{bar}| {n:.1f}/{total:.0f} sim s [{elapsed}{postfix}]"


class Episode(Protocol):
    """One seeded episode of a task, as :func:`run_episode` steps it.

    Attributes:
        sim: the simulation (its ``timing`` is the runner's stopwatch).
        mission: the controller: ``step(obs) -> Command``, ``phase``.
        obs: the observation the next step starts from.
        modules: the perception modules the mission calls (timed apart from it).
        time_limit: simulated seconds the progress bar runs to.
    """

    sim: Simulation
    mission: object
    obs: Observation
    modules: tuple[str, ...]
    time_limit: float

    def done(self) -> bool:
        """Whether the episode is over (before the next step)."""

    def before_step(self, obs: Observation) -> None:
        """The task's side at the time of ``obs``, after the mission's step and before
        the physics: judging the mission's estimates, moving scripted bodies."""

    def after_step(self, obs: Observation) -> None:
        """The task's side after the physics step (``obs`` the new observation)."""

    def record(self) -> dict:
        """The task's fields of the record (the runner adds seed, task and times)."""

    def video_frame(self, obs: Observation) -> np.ndarray:
        """(H, W, 3) uint8 the video's frame after a step."""


def timed_step(mission, obs: Observation, watch: Stopwatch, modules: tuple[str, ...]):
    """mission.step(obs), its own time (less its perception ``modules``') as
    ``controller``."""
    t0, before = time.perf_counter(), sum(watch.seconds[m] for m in modules)
    command = mission.step(obs)
    perception = sum(watch.seconds[m] for m in modules) - before
    watch.seconds["controller"] += time.perf_counter() - t0 - perception
    return command


def check_servo(task, servo: str | None) -> str | None:
    """``servo`` when ``task`` has that alignment law (None: the task's default, its
    first law, or none); a ConfigError otherwise."""
    laws = task.servo_laws
    if servo is None:
        return laws[0] if laws else None
    if not laws:
        raise ConfigError(f"{task.mission}: no alignment law to choose (servo={servo!r})")
    if servo not in laws:
        raise ConfigError(f"{task.mission}: no alignment law '{servo}'; laws: {', '.join(laws)}")
    return servo


def run_episode(
    task,
    seed: int,
    perception: str = "oracle",
    servo: str | None = None,
    video: str | None = None,
    progress: bool = False,
    rerun: str | None = None,
    on_step: Callable | None = None,
) -> dict:
    """Run one episode of ``task`` (an envs.tasks.base.Task); its record (JSON-serialisable).

    ``servo``: the alignment law where the task has one (``pbvs`` [004 §5.4.1] or ``ibvs``
    [004 §5.4.2]; default its first); ``video``: an MP4 of the task's frames;
    ``progress``: a bar of the simulated time and the mission's phase (stderr);
    ``rerun``: an .rrd file to record the episode into (envs.rerun_log; missions with
    a 2-D track and an object pose, the living room's); ``on_step(episode, obs)``: called
    after every step, for pictures and custom logs (it must not change the simulation).
    """
    t_wall = time.perf_counter()
    servo = check_servo(task, servo)
    if rerun is not None and task.mission != "fetch":
        raise ConfigError(f"{task.mission}: a Rerun recording is made of fetch episodes only")
    watch = Stopwatch()
    episode = task.episode(seed, perception, servo, watch)
    sim = episode.sim
    writer = recorder = None
    bar = tqdm(total=episode.time_limit, unit="sim s", disable=not progress, bar_format=BAR)
    try:
        if video is not None:
            from envs.video import Mp4Writer

            writer = Mp4Writer(video, fps=1.0 / sim.config.control_period)
        if rerun is not None:
            from envs.rerun_log import RerunRecorder

            recorder = RerunRecorder(rerun, task.target)
        obs = episode.obs
        while not episode.done():
            bar.update(sim.time - bar.n)
            bar.set_postfix_str(episode.mission.phase.name, refresh=False)
            command = timed_step(episode.mission, obs, watch, episode.modules)
            episode.before_step(obs)
            if recorder is not None:
                recorder.log(sim, obs, episode.mission)
            obs = episode.obs = sim.step(command)
            episode.after_step(obs)
            if writer is not None:
                writer.write(episode.video_frame(obs))
            if on_step is not None:
                on_step(episode, obs)
        record = {"seed": seed, "task": task.mission, **episode.record()}
        record["sim_time_s"] = round(sim.time, 3)
        record["wall_time_s"] = round(wall_s := time.perf_counter() - t_wall, 3)
        record["wall_time_by_part_s"] = watch.record(wall_s)
        return record
    finally:
        bar.close()
        if writer is not None:
            writer.close()
        if recorder is not None:
            recorder.close()
        sim.close()


def run_episode_safe(task, seed: int, perception: str = "oracle", servo: str | None = None):
    """run_episode, but an exception becomes a failed record with its traceback (a
    ``servo`` the task does not have is a ConfigError, not a record)."""
    servo = check_servo(task, servo)
    config = {"task": task.mission, "perception": perception, "servo": servo}
    for name in ("target", "prop", "scenario", "conditions"):
        if hasattr(task, name):
            config[name] = getattr(task, name)
    return run_recorded(
        task.mission, seed, config, lambda: run_episode(task, seed, perception, servo)
    )
