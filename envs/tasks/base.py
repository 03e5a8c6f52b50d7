"""The interface every task implements, and the tasks by mission name.

A task is a frozen dataclass of what its episodes may look like; with a seed it
is one episode: ``run(seed, perception, servo)`` builds the scene from the seed,
the mission from the perception spec, judges the episode on ground truth and
returns its record (JSON-serialisable; a run that raises becomes a failed record
with its traceback, so an evaluation goes on). ``servo eval MISSION`` and the
scorecard see tasks only through this interface.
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

    def run(self, seed: int, perception: str, servo: str | None = None) -> dict:
        """One episode's record; ``servo`` the alignment law where the task has one."""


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
