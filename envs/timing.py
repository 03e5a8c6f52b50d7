"""Where an episode's wall time goes: per perception module, controller, rendering, physics.

A :class:`Stopwatch` sums wall time [s] per named part; :class:`TimedModule` wraps a
perception module so that the calls of its Protocol's methods go to the part named
after the module; the simulation times its renders and its physics steps into the
stopwatch it is given (``Simulation.timing``).
"""

from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Iterator
from contextlib import contextmanager

from servo.perception import PROTOCOLS, protocol_methods

PARTS = (
    "detector", "tracker", "pose_init", "model_tracker", "window_refiner", "slip_monitor",
    "human_tracker",
    "controller", "render", "physics",
)  # fmt: skip


class Stopwatch:
    """Wall time [s] summed per part."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)

    @contextmanager
    def part(self, name: str) -> Iterator[None]:
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] += time.perf_counter() - t0

    def record(self, wall_s: float) -> dict[str, float]:
        """Every part's seconds (rounded to 0.1 ms) and ``other``: what ``wall_s`` [s]
        leaves (set-up, judging, the episode loop itself)."""
        out = {p: round(self.seconds.get(p, 0.0), 4) for p in PARTS}
        out["other"] = round(max(0.0, wall_s - sum(self.seconds.get(p, 0.0) for p in PARTS)), 4)
        return out


class TimedModule:
    """``module`` with the wall time of its Protocol methods' calls summed under the
    module's name in ``watch``; everything else passes through."""

    def __init__(self, module: object, name: str, watch: Stopwatch) -> None:
        self._module, self._name, self._watch = module, name, watch
        self._timed = set(protocol_methods(PROTOCOLS[name]))

    def __getattr__(self, attr: str):
        value = getattr(self._module, attr)
        if attr not in self._timed:
            return value

        def timed(*args, **kwargs):
            with self._watch.part(self._name):
                return value(*args, **kwargs)

        return timed
