"""The interface every task implements, and the tasks by mission name.

A task is a frozen dataclass of what its episodes may look like; with a seed it
is one episode: ``episode(seed, perception, servo, watch)`` builds the scene from
the seed, the simulation, the perception from the spec and the mission on it, and
the judge on ground truth (an envs.episode.Episode); the one runner,
envs.episode.run_episode, steps it and returns its record (JSON-serialisable).
``run(seed, perception, servo)`` is that record, where a run that raises becomes a
failed record with its traceback, so an evaluation goes on. ``servo eval MISSION``,
``servo demo`` and the scorecard see tasks only through this interface.
"""

from __future__ import annotations

from typing import ClassVar, Protocol, runtime_checkable


@runtime_checkable
class Task(Protocol):
    mission: ClassVar[str]  # the name in records, summaries and on the command line
    servo_laws: ClassVar[tuple[str, ...]]  # the alignment laws ``run`` may be given

    def check_perception(self, perception: str) -> dict[str, str]:
        """The spec's module -> source for this task; a ConfigError when it cannot run it."""

    def prepare(self, perception: str, progress: bool, report) -> float:
        """Load or train, before the first episode, the models the perception needs;
        the wall time spent [s] (0 when none)."""

    def episode(self, seed: int, perception: str, servo: str | None, watch):
        """Episode ``seed`` on the perception spec (an envs.episode.Episode); ``servo`` the
        alignment law where the task has one; ``watch`` the envs.timing.Stopwatch its
        modules and simulation time themselves into."""

    def run(self, seed: int, perception: str, servo: str | None = None) -> dict:
        """One episode's record; ``servo`` the alignment law where the task has one."""


class EpisodeTask:
    """The ``run`` every task shares: its episode through the one runner, an exception a
    failed record."""

    def run(self, seed: int, perception: str = "vision", servo: str | None = None) -> dict:
        """One episode's record (envs.episode.run_episode_safe)."""
        from envs.episode import run_episode_safe

        return run_episode_safe(self, seed, perception, servo)


def tasks() -> dict[str, type]:
    """The task classes by mission name."""
    from envs.tasks.align_track import AlignTrackTask
    from envs.tasks.fetch import FetchTaskConfig
    from envs.tasks.handover import HandoverTask
    from envs.tasks.slip import SlipTask

    classes = (FetchTaskConfig, AlignTrackTask, SlipTask, HandoverTask)
    return {cls.mission: cls for cls in classes}


def task_for(mission: str, target: str, conditions: str | None = None, scenario: str | None = None):
    """The task ``servo eval MISSION`` and ``servo demo`` run: the object, and the
    appearance conditions (fetch, handover) or the slip scenario (slip; default stable)."""
    cls = tasks()[mission]
    if mission == "align_track":
        return cls(prop=target)
    if mission == "slip":
        return cls(prop=target, scenario=scenario or "stable")
    return cls(target=target, conditions=conditions or "clean")
