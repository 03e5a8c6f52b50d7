"""Episode records of runs that raised: an evaluation records the failure and goes on."""

from __future__ import annotations

import math
import time
import traceback
from collections.abc import Callable


def exception_record(task: str, seed: int, exc: Exception, config: dict, t0: float) -> dict:
    """The failed record of a run that raised ``exc`` (call inside the except block);
    t0: the run's start, time.perf_counter() [s]."""
    return {
        "seed": seed,
        "task": task,
        "success": False,
        "failure": "exception",
        "failure_phase": None,
        "error": f"{type(exc).__name__}: {exc}",
        "traceback": traceback.format_exc(),
        "config": config,
        "wall_time_s": round(time.perf_counter() - t0, 3),
        "sim_time_s": math.nan,
    }


def run_recorded(task: str, seed: int, config: dict, run: Callable[[], dict]) -> dict:
    """``run()``'s record, or, where it raises, the failed record of the exception
    (``exception_record`` of task, seed and config) with its traceback."""
    t0 = time.perf_counter()
    try:
        return run()
    except Exception as exc:  # noqa: BLE001 - the evaluation records it and goes on
        return exception_record(task, seed, exc, config, t0)
