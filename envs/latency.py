"""A slow perception module costs simulated time: its estimates arrive late.

The episode loop calls each module once per control period and the simulation waits
for it, so a module slower than the period would look free. :class:`DeliveredLate`
wraps a human tracker so that what it costs on a robot is what it costs here: its
wall-clock time for an update, measured, delays the delivery of that update's estimate
in simulated time. A tracker within the control period delivers at once, as the other
modules do; a slower one delivers ``ceil(w / period)`` periods later and, busy until
then, skips the frames that come meanwhile (a real tracker would not see them either).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from servo.errors import ConfigError
from servo.interfaces import HumanPose, TrackStatus


class DeliveredLate:
    """``tracker`` (a HumanTracker) with its estimates delivered late by its own time.

    Args:
        tracker: the HumanTracker wrapped.
        now: the simulated time [s] of the frames passed to the next update.
        period_s: the control period [s].
        clock: wall-clock seconds (time.perf_counter; a test may pass its own).

    ``updates`` counts the tracker's own updates, ``delivered`` the estimates handed on,
    ``busy_s`` sums their wall time [s].
    """

    def __init__(
        self,
        tracker,
        now: Callable[[], float],
        period_s: float,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        if not period_s > 0:
            raise ConfigError(f"DeliveredLate: period_s must be > 0, got {period_s}")
        self.tracker, self.now, self.period_s, self.clock = tracker, now, period_s, clock
        self.updates = self.delivered = 0
        self.busy_s = 0.0
        self._last: HumanPose | None = None  # the last estimate delivered
        self._pending: tuple[float, HumanPose] | None = None  # (due [s], estimate)

    def busy_at(self, t: float) -> bool:
        """Whether an update at simulated time ``t`` [s] would find the tracker still busy
        (it then looks at no frames: the episode need not render them)."""
        return self._pending is not None and self._pending[0] > t + 1e-9

    def update(self, frames: dict) -> HumanPose:
        """The latest estimate delivered by now (LOST, with no joints, before the first)."""
        t = self.now()
        if self._pending is not None and self._pending[0] <= t + 1e-9:
            self._last, self._pending = self._pending[1], None
            self.delivered += 1
        if self._pending is None:  # idle: this update runs on these frames
            t0 = self.clock()
            pose = self.tracker.update(frames)
            wall = self.clock() - t0
            self.updates += 1
            self.busy_s += wall
            late = 0 if wall <= self.period_s else math.ceil(wall / self.period_s - 1e-9)
            if late == 0:
                self._last = pose
                self.delivered += 1
            else:
                self._pending = (t + late * self.period_s, pose)
        if self._last is None:
            return HumanPose(np.zeros(0), np.zeros((0, 3)), TrackStatus.LOST, ())
        return self._last
