"""Slippage detection by vision while carrying and placing [004 §6.2], [004 Figs. 17–19].

    python -m experiments.slip --out runs/slip [--seeds 30] [--workers 2]
                               [--perception model_tracker=vision] [--no-gripper-mask]

Runs the slip task (envs/tasks/slip.py: grasp, lift 10 cm, carry 15 cm
sideways, put down, the slip monitor on the model tracker's hand-object
transform from the stand-alone camera) for each seed in three scenarios:
``stable`` (nothing disturbs the grasp), ``pull`` (a person takes the object
out of the gripper; the robot opens its hand) and ``heavy`` (a heavy object
held too weakly slides; the robot grips harder and goes on).

Writes to --out: runs.jsonl (one record per run, appended as each finishes:
a killed run keeps them, a rerun skips them), runs.csv, summary.md (per
scenario: true slips, detected, missed, false alarms, detection latency after
the true displacement passes 1 cm, the largest estimated change on grasps
that did not slip, placements) and slip_series.png (dX, dY, dZ of the
hand-object transform against frame, estimated and true, one run per
scenario: the analogue of [004 Figs. 18–19]).
"""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

from experiments.common import (
    experiment_parser,
    pyplot,
    rounded,
    save_figure,
    summary_text,
)
from experiments.common.runs import read_records, run_pool

SCENARIOS = ("stable", "pull", "heavy")


def _run(job: tuple) -> dict:
    from envs.tasks.slip import SlipTask

    scenario, seed, perception, mask = job
    return SlipTask(scenario=scenario, mask_gripper=mask).run(seed, perception)


def summarise(records: list[dict]) -> list[dict]:
    rows = []
    for scenario in SCENARIOS:
        rs = [r for r in records if r.get("scenario") == scenario]
        if not rs:
            continue
        slipped = [r for r in rs if r.get("true_slip_s") is not None]
        detected = [r for r in rs if r.get("detected_s") is not None]
        lat = [r["latency_s"] for r in rs if r.get("latency_s") is not None]
        held = [r for r in rs if r.get("true_slip_s") is None and "max_est_mm" in r]  # no slip
        rows.append(
            {
                "scenario": scenario,
                "runs": len(rs),
                "true_slips": len(slipped),
                "detected": len(detected),
                "missed": sum(r.get("failure") == "missed" for r in rs),
                "false_alarms": sum(r.get("failure") == "false_alarm" for r in rs),
                "other_failures": sum(
                    r["failure"] not in (None, "missed", "false_alarm") for r in rs
                ),
                "latency_s_median": rounded(lat, np.median),
                "latency_s_p95": rounded(lat, lambda v: np.percentile(v, 95)),
                "latency_s_max": rounded(lat, np.max),
                "held_max_est_mm_median": rounded([r["max_est_mm"] for r in held], np.median, 2),
                "held_max_est_mm_worst": rounded([r["max_est_mm"] for r in held], np.max, 2),
                "held_max_monitor_mm_worst": rounded(
                    [r.get("max_monitor_mm") for r in held], np.max, 2
                ),
                "held_max_true_mm_worst": rounded([r["max_true_mm"] for r in held], np.max, 2),
                "placed": sum(bool(r.get("placed")) for r in rs),
                "place_error_mm_median": rounded(
                    [r["place_error_mm"] for r in rs if r.get("placed")], np.median, 1
                ),
                "success": sum(bool(r["success"]) for r in rs),
                "wall_s_per_run": rounded([r["wall_time_s"] for r in rs], np.mean, 1),
            }
        )
    return rows


def plot(records: list[dict], out: Path) -> None:
    plt = pyplot()

    chosen = []
    for scenario in SCENARIOS:
        rs = sorted(
            (r for r in records if r.get("scenario") == scenario and r.get("series")),
            key=lambda r: r["seed"],
        )
        if rs:
            chosen.append(rs[0])
    if not chosen:
        return
    fig, axes = plt.subplots(
        3, len(chosen), figsize=(4.2 * len(chosen), 6.5), sharex="col", squeeze=False
    )
    for col, r in enumerate(chosen):
        s = r["series"]
        frames = np.arange(len(s["t"]))
        true = np.array(s["true_mm"], dtype=float)
        est = np.array(
            [v if v is not None else [np.nan] * 3 for v in s["est_mm"]], dtype=float
        ).reshape(-1, 3)
        detected = [k for k, flag in enumerate(s["slip"]) if flag]
        for row, axis in enumerate("XYZ"):
            ax = axes[row, col]
            ax.plot(frames, est[:, row], lw=1.0, label="vision (monitor)")
            ax.plot(frames, true[:, row], "--", lw=0.9, label="ground truth")
            if detected:
                ax.axvline(detected[0], color="r", lw=0.8, label="slip reported")
            ax.set_ylabel(f"d{axis} [mm]")
            if row == 0:
                ax.set_title(f"{r['scenario']} (seed {r['seed']})", fontsize=9)
        axes[2, col].set_xlabel("frame number (25 Hz, from the monitor's reference)")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Change of the hand-object transform (gripper frame: x closing, z approach)")
    save_figure(fig, out / "slip_series.png", dpi=110)


CSV_KEYS = (
    "scenario", "seed", "success", "failure", "pull_onset_s", "true_slip_s", "detected_s",
    "latency_s", "max_true_mm", "max_est_mm", "max_monitor_mm", "track_gaps", "final_phase",
    "placed", "place_error_mm", "wall_time_s",
)  # fmt: skip


def main() -> None:
    ap = experiment_parser(
        "slip", __doc__, "1 seed of the stable scenario",
        seed_help="the first seed (runs seed .. seed + seeds - 1)",
    )  # fmt: skip
    ap.add_argument("--seeds", type=int, default=30, help="how many seeds")
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument("--perception", default="model_tracker=vision")
    ap.add_argument(
        "--no-gripper-mask",
        action="store_true",
        help="ablation: the model tracker is not told where the gripper is",
    )
    ap.add_argument("--workers", type=int, default=max(1, os.cpu_count() or 1))
    args = ap.parse_args()
    if args.quick:
        args.seeds, args.scenarios = 1, "stable"
    scenarios = [s for s in args.scenarios.split(",") if s]
    unknown = set(scenarios) - set(SCENARIOS)
    if unknown:
        ap.error(f"unknown scenarios {sorted(unknown)}; scenarios: {', '.join(SCENARIOS)}")
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "runs.jsonl"
    records = read_records(path)
    done = {(r.get("scenario"), r["seed"]) for r in records}
    jobs = [
        (sc, s, args.perception, not args.no_gripper_mask)
        for sc in scenarios
        for s in range(args.seed, args.seed + args.seeds)
        if (sc, s) not in done
    ]

    def report(record: dict) -> None:
        record.setdefault("scenario", record.get("config", {}).get("task", {}).get("scenario"))
        print(record["scenario"], record["seed"], record["failure"],
              record.get("latency_s"), record.get("max_est_mm"), flush=True)  # fmt: skip

    records += run_pool(_run, jobs, path, args.workers, report)
    with open(args.out / "runs.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(CSV_KEYS)
        for r in sorted(records, key=lambda r: (str(r.get("scenario")), r["seed"])):
            w.writerow([r.get(k) for k in CSV_KEYS])
    setting = (
        f"perception: {args.perception}; gripper mask: {not args.no_gripper_mask}; a true "
        "slip: the object moved 1 cm in the hand (ground truth); latency: first slip report "
        "minus that moment."
    )
    title = "Slip detection by vision while carrying and placing"
    report(args.out, "summary.md", summary_text(title, summarise(records), setting))
    plot(records, args.out)


if __name__ == "__main__":
    main()
