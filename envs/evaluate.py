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
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import asdict
from pathlib import Path

import numpy as np

from envs.tasks.base import Task
from envs.tasks.fetch import FetchTaskConfig
from servo.errors import ConfigError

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
def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """95 % Wilson score interval of a binomial proportion."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1 + z**2 / n
    centre = (p + z**2 / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z**2 / (4 * n**2)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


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


def summarise(records: list[dict]) -> dict:
    n = len(records)
    successes = sum(1 for r in records if r["success"])
    failures = Counter(r["failure"] for r in records if not r["success"])
    phases = Counter(r.get("failure_phase") for r in records if not r["success"])
    wall = np.array([r["wall_time_s"] for r in records], float)
    sim = np.array([r.get("sim_time_s", np.nan) for r in records], float)
    low, high = wilson_interval(successes, n)
    extra = {}
    parts = [r["wall_time_by_part_s"] for r in records if r.get("wall_time_by_part_s")]
    if parts:  # fetch: the median wall time [s] per part of an episode
        extra["wall_time_by_part_s"] = {
            k: round(float(np.median([p.get(k, 0.0) for p in parts])), 4) for k in parts[0]
        }
    oks = [r for r in records if r.get("model_track_ok") is not None]
    if oks:  # fetch: of the model tracker's OK reports, the share wrong (envs.status_audit)
        ok = sum(r["model_track_ok"] for r in oks)
        wrong = sum(r["model_track_ok_wrong"] for r in oks)
        extra["model_track_ok"] = {"reports": ok, "wrong": wrong, "share_wrong": wrong / max(ok, 1)}
    latencies = [r["latency_s"] for r in records if r.get("latency_s") is not None]
    if latencies:  # slip runs: detection latency after the true 1 cm [s]
        extra["latency_s"] = {
            "median": float(np.median(latencies)),
            "p95": float(np.percentile(latencies, 95)),
            "max": float(np.max(latencies)),
        }
    handovers = [r for r in records if "closest_base_to_person_m" in r]
    if handovers:  # hand-over: safety, the release and the human tracker
        extra["handover"] = _handover_summary(handovers)
    return {
        **extra,
        "episodes": n,
        "successes": successes,
        "success_rate": successes / n if n else 0.0,
        "ci95": [low, high],
        "failures": dict(sorted(failures.items())),
        "failure_phases": {str(k): v for k, v in sorted(phases.items(), key=str)},
        "wall_time_s": {
            "median": float(np.median(wall)) if n else None,
            "p95": float(np.percentile(wall, 95)) if n else None,
        },
        "sim_time_s": {
            "median": float(np.nanmedian(sim)) if n and np.isfinite(sim).any() else None
        },
        "seeds": sorted(r["seed"] for r in records),
    }


def _handover_summary(records: list[dict]) -> dict:
    """The closest approach of the base to the person over all episodes [m], the episodes
    with a robot-person contact, the release's gap to the palm [m] and time from the
    reach [s], and the human tracker's palm error [m] and delivered rate [Hz] (medians
    over the episodes that have them)."""

    def values(key: str) -> list[float]:
        return [r[key] for r in records if r.get(key) is not None]

    def median(key: str) -> float | None:
        v = values(key)
        return float(np.median(v)) if v else None

    closest = values("closest_base_to_person_m")
    gaps = values("release_gap_m")
    return {
        "closest_base_to_person_m": float(np.min(closest)) if closest else None,
        "episodes_with_contact": sum(1 for r in records if r.get("robot_person_contacts")),
        "release_gap_m_median": median("release_gap_m"),
        "release_gap_m_max": float(np.max(gaps)) if gaps else None,
        "reach_to_release_s_median": median("reach_to_release_s"),
        "palm_error_m_median": median("palm_error_median_m"),
        "human_tracker_rate_hz_median": median("human_tracker_rate_hz"),
    }


def format_summary(summary: dict) -> str:
    lo, hi = summary["ci95"]
    rows = [
        ("episodes", str(summary["episodes"])),
        ("successes", str(summary["successes"])),
        (
            "success rate",
            f"{100 * summary['success_rate']:.1f} %  (95 % CI {100 * lo:.1f}-{100 * hi:.1f} %)",
        ),
        (
            "wall time / episode",
            f"median {summary['wall_time_s']['median']:.1f} s, "
            f"p95 {summary['wall_time_s']['p95']:.1f} s"
            if summary["episodes"]
            else "-",
        ),
    ]
    if "wall_time_by_part_s" in summary:
        by_part = summary["wall_time_by_part_s"]
        rows.append(
            ("  of which (median)", ", ".join(f"{k} {v:.2f} s" for k, v in by_part.items()))
        )
    if "model_track_ok" in summary:
        audit = summary["model_track_ok"]
        rows.append(
            (
                "model tracker OK",
                f"{audit['reports']} reports, {audit['wrong']} beyond 1 cm or 5° of the truth "
                f"({100 * audit['share_wrong']:.2f} %)",
            )
        )
    if "latency_s" in summary:
        lat = summary["latency_s"]
        rows.append(
            (
                "slip detection latency",
                f"median {lat['median']:.2f} s, p95 {lat['p95']:.2f} s, max {lat['max']:.2f} s",
            )
        )
    if "handover" in summary:
        h = summary["handover"]

        def cm(x):
            return "-" if x is None else f"{100 * x:.1f} cm"

        rows += [
            (
                "closest base-person",
                f"{cm(h['closest_base_to_person_m'])} (bumper to trunk or legs, all episodes); "
                f"{h['episodes_with_contact']} episodes with a robot-person contact",
            ),
            (
                "release",
                f"gap to the palm median {cm(h['release_gap_m_median'])}, max "
                f"{cm(h['release_gap_m_max'])}; reach to release median "
                + (
                    "-"
                    if h["reach_to_release_s_median"] is None
                    else f"{h['reach_to_release_s_median']:.1f} s"
                ),
            ),
            (
                "human tracker",
                f"palm error median {cm(h['palm_error_m_median'])}, delivered "
                + (
                    "-"
                    if h["human_tracker_rate_hz_median"] is None
                    else f"{h['human_tracker_rate_hz_median']:.1f} Hz"
                ),
            ),
        ]
    rows += [(f"failure: {k}", str(v)) for k, v in summary["failures"].items()]
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)


def plot_outcomes(records: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    counts = Counter("success" if r["success"] else r["failure"] for r in records)
    labels = sorted(counts, key=lambda k: (k != "success", k))
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.5))
    ax1.bar(
        labels,
        [counts[k] for k in labels],
        color=["tab:green" if k == "success" else "tab:red" for k in labels],
    )
    ax1.set_ylabel("episodes")
    ax1.set_title(f"outcomes ({len(records)} episodes)")
    ax1.tick_params(axis="x", rotation=30)
    ax2.hist([r["wall_time_s"] for r in records], bins=20, color="tab:blue")
    ax2.set_xlabel("wall time per episode [s]")
    ax2.set_ylabel("episodes")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


# ------------------------------------------------------------------ running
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
