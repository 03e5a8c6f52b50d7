"""Seeded episodes in a process pool, one JSON line each as it finishes.

A killed run keeps the records it finished (``runs.jsonl`` is flushed and synced after
each); a rerun reads them back and runs only the jobs it lacks.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
from collections.abc import Callable, Iterable
from pathlib import Path


def read_records(path: Path) -> list[dict]:
    """The records of a ``runs.jsonl``; none when it is not there; a torn last line (from a
    kill) left out."""
    records = []
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                records.append(json.loads(line))
            except json.JSONDecodeError:
                pass  # a torn last line from a kill
    return records


def _init(threads: int) -> None:
    os.environ["LP_NUM_THREADS"] = str(threads)


def run_pool(
    run: Callable[[tuple], dict],
    jobs: Iterable[tuple],
    path: Path,
    workers: int,
    on_record: Callable[[dict], None] | None = None,
) -> list[dict]:
    """``run(job)`` for every job in ``workers`` spawned processes (Mesa's rasteriser given
    an equal share of the cores each), each record appended to ``path`` as it comes.

    Args:
        run: a module-level function (it is pickled to the workers) job -> record.
        on_record: called on each record before it is written (to fill in or print).

    Returns:
        The new records, in the order they finished.
    """
    threads = max(1, (os.cpu_count() or 1) // workers)
    records = []
    with (
        open(path, "a") as f,
        mp.get_context("spawn").Pool(workers, initializer=_init, initargs=(threads,)) as pool,
    ):
        for record in pool.imap_unordered(run, list(jobs)):
            if on_record is not None:
                on_record(record)
            f.write(json.dumps(record) + "\n")
            f.flush()
            os.fsync(f.fileno())
            records.append(record)
    return records
