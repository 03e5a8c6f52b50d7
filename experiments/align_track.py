"""Align and track a moving object [004 §5.4.1], [004 Figs. 13–14] over seeded runs.

    python -m experiments.align_track --out runs/align_track [--seeds 30] [--workers 2]

Runs the align-and-track task (envs/tasks/align_track.py: the object rests
for 5 s, then is pushed and turned for 12 s at peak speeds of 2.5-5 cm/s and
7.5-15 °/s) for each seed with:

- ``vision``: the edge model tracker on the stand-alone camera, PBVS with the
  object's velocity fed forward (the configuration the task is about);
- ``vision, no feed-forward``: the proportional law alone (it lags);
- ``oracle``: exact object poses, with feed-forward.

Writes to --out: runs.jsonl (one record per run, appended as each finishes:
a killed run keeps them, a rerun skips them), summary.md (per configuration:
the share of runs converged within 5 s, the share of the moving time within
1 cm / 3° (mean and worst run), mean and p95 errors while moving) and
errors.png (the gripper-object error against time for a few seeds).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from experiments.common import experiment_parser, pyplot, save_figure, summary_text
from experiments.common.runs import read_records, run_pool

CONFIGS = {
    "vision": ("model_tracker=vision", True),
    "vision, no feed-forward": ("model_tracker=vision", False),
    "oracle": ("oracle", True),
}


def _run(job: tuple) -> dict:
    from envs.episode import run_episode
    from envs.tasks.align_track import AlignTrackTask

    name, seed = job
    perception, feed_forward = CONFIGS[name]
    record = run_episode(AlignTrackTask(feed_forward=feed_forward), seed, perception)
    record["name"] = name
    return record


def summarise(records: list[dict]) -> list[dict]:
    rows = []
    for name in CONFIGS:
        rs = [r for r in records if r["name"] == name]
        if not rs:
            continue
        conv = [r["converged_s"] for r in rs]
        within = np.array([r["moving_within_share"] for r in rs])
        rows.append(
            {
                "configuration": name,
                "runs": len(rs),
                "converged_within_5s": round(
                    float(np.mean([c is not None and c <= 5.0 for c in conv])), 3
                ),
                "converged_s_median": round(
                    float(np.median([c for c in conv if c is not None]))
                    if any(c is not None for c in conv)
                    else float("nan"),
                    2,
                ),  # fmt: skip
                "moving_within_1cm_3deg_mean": round(float(within.mean()), 3),
                "moving_within_1cm_3deg_worst": round(float(within.min()), 3),
                "moving_mean_mm": round(float(np.mean([r["moving_mean_mm"] for r in rs])), 2),
                "moving_p95_mm": round(float(np.median([r["moving_p95_mm"] for r in rs])), 2),
                "moving_mean_deg": round(float(np.mean([r["moving_mean_deg"] for r in rs])), 3),
                "moving_p95_deg": round(float(np.median([r["moving_p95_deg"] for r in rs])), 3),
            }
        )
    return rows


def plot(records: list[dict], out: Path) -> None:
    plt = pyplot()

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), sharex=True)
    for name, style in zip(CONFIGS, ("-", "--", ":"), strict=True):
        for r in [r for r in records if r["name"] == name][:3]:
            s = r["series"]
            axes[0].plot(s["t"], s["err_mm"], style, lw=0.9, label=f"{name} #{r['seed']}")
            axes[1].plot(s["t"], s["err_deg"], style, lw=0.9)
    for ax, unit, lim in ((axes[0], "mm", 10), (axes[1], "deg", 3)):
        ax.axhline(lim, color="grey", lw=0.8)
        ax.axvline(5.0, color="k", lw=0.6, ls="--")
        ax.set_yscale("log")
        ax.set_xlabel("time [s] (the object moves after 5 s)")
        ax.set_ylabel(f"gripper-object pose error [{unit}]")
    axes[0].legend(fontsize=6)
    save_figure(fig, out / "errors.png", dpi=120)


def main() -> None:
    ap = experiment_parser(
        "align_track", __doc__, "1 seed", seed_help="the first seed (runs seed .. seed + seeds - 1)"
    )
    ap.add_argument("--seeds", type=int, default=30, help="how many seeds")
    ap.add_argument("--workers", type=int, default=max(1, os.cpu_count() or 1))
    args = ap.parse_args()
    if args.quick:
        args.seeds = 1
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "runs.jsonl"
    records = read_records(path)
    done = {(r["name"], r["seed"]) for r in records}
    seeds = range(args.seed, args.seed + args.seeds)
    jobs = [(n, s) for n in CONFIGS for s in seeds if (n, s) not in done]

    def report(record: dict) -> None:
        print(record["name"], record["seed"], record["converged_s"],
              record["moving_within_share"], flush=True)  # fmt: skip

    records += run_pool(_run, jobs, path, args.workers, report)
    title = "Align and track: gripper-object pose while the object moves"
    report(args.out, "summary.md", summary_text(title, summarise(records)))
    plot(records, args.out)


if __name__ == "__main__":
    main()
