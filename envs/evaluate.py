"""``servo eval``: many seeded episodes, resumable, in parallel, with a summary.

Records: ``DIR/episodes.jsonl``, one JSON object per finished episode, written
with a single append and fsync as each episode finishes, so killing the run
at any moment loses no finished episode; a torn last line (a kill during the
write) is dropped on resume. Re-running with the same DIR skips the seeds it
holds, and says how many it found; Ctrl-C raises :class:`Interrupted` with
the number saved. ``DIR/summary.json`` (and a printed table, and
``DIR/outcomes.png``) summarise the run. ``--baseline`` compares with an earlier summary and fails
when the success rate is significantly lower (one-sided two-proportion z-test).
"""

from __future__ import annotations

import json
import math
import os
import signal
import time
from collections.abc import Callable, Iterable
from dataclasses import asdict
from pathlib import Path

from envs.summary import format_summary, plot_outcomes, summarise, wilson_interval
from envs.tasks.base import Task
from envs.tasks.fetch import FetchTaskConfig
from servo.errors import ConfigError

__all__ = [
    "RECORDS", "SUMMARY", "Interrupted", "baseline_gate", "evaluate", "format_summary",
    "read_baseline", "read_records", "summarise", "wilson_interval", "worse_than_baseline",
]  # fmt: skip

RECORDS = "episodes.jsonl"
SUMMARY = "summary.json"


class Interrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`evaluate`: ``saved`` episodes of the run are in ``records``."""

    def __init__(self, saved: int, records: Path) -> None:
        super().__init__(f"{saved} episodes saved in {records}")
        self.saved = saved
        self.records = records


# ------------------------------------------------------------------ records
def read_records(path: Path) -> list[dict]:
    """Finished records in a JSONL file; a torn (unterminated) last line is cut off."""
    if not path.exists():
        return []
    data = path.read_bytes()
    end = data.rfind(b"\n") + 1
    if end < len(data):  # a write was interrupted: drop the partial line
        with open(path, "r+b") as f:
            f.truncate(end)
        data = data[:end]
    records = []
    for line in data.splitlines():
        if line.strip():
            records.append(json.loads(line))
    return records


def append_record(path: Path, record: dict) -> None:
    """Append one record as a single write, flushed to disk."""
    line = (json.dumps(record, sort_keys=True, allow_nan=True) + "\n").encode()
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        os.write(fd, line)
        os.fsync(fd)
    finally:
        os.close(fd)


# ------------------------------------------------------------------ statistics
def worse_than_baseline(
    successes: int, n: int, base_successes: int, base_n: int, alpha: float = 0.05
) -> tuple[bool, float]:
    """One-sided two-proportion z-test of H1: p_new < p_base. Returns (significant, p-value)."""
    from scipy.stats import norm

    if n == 0 or base_n == 0:
        return False, 1.0
    p1, p2 = successes / n, base_successes / base_n
    pooled = (successes + base_successes) / (n + base_n)
    se = math.sqrt(pooled * (1 - pooled) * (1 / n + 1 / base_n))
    if se == 0:
        return False, 1.0 if p1 >= p2 else 0.0
    p_value = float(norm.cdf((p1 - p2) / se))
    return p_value < alpha, p_value


def _worker_init(threads: int) -> None:
    # Mesa's llvmpipe rasteriser threads: size them so workers share the cores.
    os.environ["LP_NUM_THREADS"] = str(threads)
    # Ctrl-C reaches the whole process group: the parent alone handles it (and
    # terminates the pool), so the workers print no tracebacks.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run(args: tuple) -> dict:
    task, seed, perception, servo = args
    return task.run(seed, perception, servo)


def _local_results(jobs: list[tuple], workers: int) -> Iterable[dict]:
    if workers <= 1:
        for job in jobs:
            yield _run(job)
        return
    import multiprocessing as mp

    threads = max(1, (os.cpu_count() or 1) // workers)
    ctx = mp.get_context("spawn")
    with ctx.Pool(
        workers, initializer=_worker_init, initargs=(threads,), maxtasksperchild=20
    ) as pool:
        yield from pool.imap_unordered(_run, jobs)


def _ray_results(jobs: list[tuple], address: str | None, workers: int) -> Iterable[dict]:
    try:
        import ray
    except ImportError as exc:
        raise ConfigError("--backend ray needs ray: pip install 'servo-testbed[ray]'") from exc
    started = not ray.is_initialized()
    if started:
        if address:
            ray.init(address=address)
        else:
            ray.init(num_cpus=max(1, workers), include_dashboard=False, log_to_driver=False)
    try:
        remote = ray.remote(num_cpus=1)(_run)
        pending = [remote.remote(job) for job in jobs]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            yield ray.get(done[0])
    finally:
        if started:
            ray.shutdown()


def evaluate(
    out_dir: str | Path,
    episodes: int,
    seed_start: int = 0,
    workers: int = 1,
    backend: str = "local",
    perception: str = "oracle",
    task: FetchTaskConfig | None = None,
    ray_address: str | None = None,
    progress: bool = True,
    on_record: Callable[[dict], None] | None = None,
    servo: str | None = None,
    report: Callable[[str], None] | None = None,
) -> dict:
    """Run or resume the episodes seed_start .. seed_start + episodes - 1; return the summary.

    ``servo``: the alignment law of a task that has one (fetch: pbvs by default, or
    ibvs); ``report`` receives one line when the run resumes (how many episodes it found)
    and the vision models' loading.
    Ctrl-C raises :class:`Interrupted`; the finished episodes stay in ``DIR/episodes.jsonl``.
    """
    if backend not in ("local", "ray"):
        raise ConfigError(f"unknown backend '{backend}'; backends: local, ray")
    if episodes < 1 or workers < 1:
        raise ConfigError(f"episodes and workers must be >= 1, got {episodes}, {workers}")
    if isinstance(seed_start, bool) or not isinstance(seed_start, int) or seed_start < 0:
        raise ConfigError(f"seed_start must be an integer >= 0, got {seed_start!r}")
    task = task or FetchTaskConfig()
    if not isinstance(task, Task):
        raise ConfigError(f"evaluate: {task!r} is not a task (envs.tasks.base.Task)")
    mission = task.mission
    task.check_perception(perception)
    if servo is not None and servo not in task.servo_laws:
        laws = ", ".join(task.servo_laws)
        raise ConfigError(
            f"unknown servo law '{servo}'; laws: {laws}"
            if laws
            else f"{mission}: no alignment law to choose (servo={servo!r})"
        )
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    records_path = out / RECORDS
    done = {r["seed"]: r for r in read_records(records_path)}
    wanted = range(seed_start, seed_start + episodes)
    seeds = [s for s in wanted if s not in done]
    if report is not None and len(seeds) < episodes:
        report(
            f"resuming {records_path}: found {episodes - len(seeds)} of the {episodes} "
            f"episodes, running the other {len(seeds)}"
        )
    jobs = [(task, s, perception, servo) for s in seeds]
    training_s = 0.0
    if seeds:
        training_s = task.prepare(perception, progress, report)
    t0 = time.perf_counter()
    results = (
        _ray_results(jobs, ray_address, workers)
        if backend == "ray"
        else _local_results(jobs, workers)
    )
    bar = None
    if progress and jobs:
        from tqdm import tqdm

        bar = tqdm(total=len(jobs), desc="episodes", unit="ep")
    try:
        for record in results:
            record["task_config"] = {
                k: (list(v) if isinstance(v, tuple) else v)
                for k, v in asdict(task).items()
                if k != "randomization"
            }
            append_record(records_path, record)
            done[record["seed"]] = record
            if on_record is not None:
                on_record(record)
            if bar is not None:
                bar.update(1)
                bar.set_postfix(success=sum(r["success"] for r in done.values()))
    except KeyboardInterrupt:
        results.close()  # stops the workers before the count is reported
        saved = sum(1 for r in read_records(records_path) if r["seed"] in wanted)  # the truth
        raise Interrupted(saved, records_path) from None
    finally:
        if bar is not None:
            bar.close()
    selected = [done[s] for s in wanted if s in done]
    summary = summarise(selected)
    summary.update(
        {
            "mission": mission,
            "perception": perception,
            "servo": servo,
            "backend": backend,
            "workers": workers,
            "run_wall_time_s": round(time.perf_counter() - t0, 2),
            "training_wall_time_s": round(training_s, 2),
        }
    )
    (out / SUMMARY).write_text(json.dumps(summary, indent=2) + "\n")
    plot_outcomes(selected, out / "outcomes.png")
    return summary


def read_baseline(baseline_path: str | Path) -> dict:
    """An earlier run's summary, checked: a JSON object with integer episodes >= 1 and
    successes in [0, episodes]. Raises ConfigError naming the file and what is wrong."""
    path = Path(baseline_path)
    expected = "expected a summary.json that servo eval wrote"
    if not path.is_file():
        raise ConfigError(f"baseline summary '{path}' not found; {expected}")
    try:
        base = json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(f"baseline summary '{path}' is not JSON ({exc}); {expected}") from None
    if not isinstance(base, dict):
        raise ConfigError(f"baseline summary '{path}' is not a JSON object; {expected}")
    for key in ("episodes", "successes"):
        if key not in base:
            raise ConfigError(f"baseline summary '{path}' has no '{key}'; {expected}")
    n, k = base["episodes"], base["successes"]
    if not all(isinstance(v, int) and not isinstance(v, bool) for v in (n, k)) or not (
        0 <= k <= n and n >= 1
    ):
        raise ConfigError(
            f"baseline summary '{path}': episodes {n!r}, successes {k!r}; expected integers "
            "with 0 <= successes <= episodes and episodes >= 1"
        )
    return base


def baseline_gate(summary: dict, baseline_path: str | Path) -> tuple[bool, str]:
    """(passed, message): fails when the success rate is significantly below the baseline's."""
    base = read_baseline(baseline_path)
    worse, p = worse_than_baseline(
        summary["successes"], summary["episodes"], base["successes"], base["episodes"]
    )
    msg = (
        f"success {summary['successes']}/{summary['episodes']} vs baseline "
        f"{base['successes']}/{base['episodes']}: one-sided p = {p:.4f}"
    )
    return (not worse), ("REGRESSION: " if worse else "ok: ") + msg
