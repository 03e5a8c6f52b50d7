"""Align and track a moving object (paper 004 §5.4.1, Figs. 13-14) over seeded runs.

    python experiments/align_track.py --out runs/align_track [--seeds 30] [--workers 2]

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

import argparse
import json
import multiprocessing as mp
import os
from pathlib import Path

import numpy as np

CONFIGS = {
    "vision": ("model_tracker=vision", True),
    "vision, no feed-forward": ("model_tracker=vision", False),
    "oracle": ("oracle", True),
}


def _run(job: tuple) -> dict:
    from envs.tasks.align_track import AlignTrackTask, run_align_track

    name, seed = job
    perception, feed_forward = CONFIGS[name]
    record = run_align_track(AlignTrackTask(), seed, perception, feed_forward)
    record["name"] = name
    return record


def _init(threads: int) -> None:
    os.environ["LP_NUM_THREADS"] = str(threads)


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
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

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
    fig.tight_layout()
    fig.savefig(out / "errors.png", dpi=120)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--out", type=Path, default=Path("runs/align_track"))
    ap.add_argument("--seeds", type=int, default=30)
    ap.add_argument("--workers", type=int, default=max(1, os.cpu_count() or 1))
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "runs.jsonl"
    records = []
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                records.append(json.loads(line))
            except json.JSONDecodeError:
                pass  # a torn last line from a kill
    done = {(r["name"], r["seed"]) for r in records}
    jobs = [(n, s) for n in CONFIGS for s in range(args.seeds) if (n, s) not in done]
    threads = max(1, (os.cpu_count() or 1) // args.workers)
    with (
        open(path, "a") as f,
        mp.get_context("spawn").Pool(args.workers, initializer=_init, initargs=(threads,)) as pool,
    ):
        for record in pool.imap_unordered(_run, jobs):
            f.write(json.dumps(record) + "\n")
            f.flush()
            os.fsync(f.fileno())
            records.append(record)
            print(record["name"], record["seed"], record["converged_s"],
                  record["moving_within_share"], flush=True)  # fmt: skip
    rows = summarise(records)
    keys = list(rows[0])
    md = [
        "# Align and track: gripper-object pose while the object moves",
        "",
        "| " + " | ".join(keys) + " |",
        "|" + "---|" * len(keys),
        *["| " + " | ".join(str(r[k]) for k in keys) + " |" for r in rows],
        "",
    ]
    (args.out / "summary.md").write_text("\n".join(md))
    plot(records, args.out)
    print("\n".join(md))


if __name__ == "__main__":
    main()
