"""Why action fusion ranks below the best single cues here: its vote's bins.

    python -m experiments.af_quantisation --out runs/af_quantisation [--runs 30]

Action fusion ([004 §4.4.2], [004 eqs. 20–25]) moves the prediction by the
voted direction (8 sectors of 45°) at the voted speed (20 bins of 0.5 px, so
at most 9.75 px a frame). On the same seeded sequences as
``tracking_cues.py`` (the three configurations, occluder, same-coloured
distractor, target out of view) this script runs AF on the paper's four cues (no
correlation filter) with the paper's bins and
with finer or wider ones, and measures on the paper's bins:

- the motion the vote has to represent: |true centre - prediction| per frame,
  and the share of frames beyond the last speed bin;
- the error floor of the bins: the error left if every cue voted exactly the
  true motion (``voting.quantised_action``), against AF's own measurement error.

Writes to --out: af_quantisation.md / .csv (success as in [004 Table 2] and RMS
error per bin setting) and floor.md (the measurement figures).
"""

from __future__ import annotations

import numpy as np

from experiments import tracking_cues  # the shared scoring of [004 Tables 1–2]
from experiments.common import experiment_parser, write_table
from servo.interfaces import Detection, TrackStatus
from servo.tracking import CueTracker
from servo.tracking.voting import (
    PAPER_BINS,
    ActionBins,
    bin_speed,
    quantised_action,
)

VARIANTS = {
    "paper: 8 directions, 20 x 0.5 px": PAPER_BINS,
    "16 directions, 20 x 0.5 px": ActionBins(directions=16),
    "8 directions, 40 x 0.5 px": ActionBins(speeds=40),
    "16 directions, 40 x 0.5 px": ActionBins(directions=16, speeds=40),
}


def run_af(frames, box0, bins: ActionBins, centre, visible):
    """Positions (N, 2), boxes (N, 4), and per tracked frame in view: (required motion
    [px], error of the ideal vote [px], error of AF's measurement [px])."""
    tracker = CueTracker("AF", "texture", action_bins=bins, correlation=False)  # the paper's cues
    track = tracker.start(tracking_cues.frame_of(frames[0], 0.0), Detection("t", tuple(box0), 2.0))
    pos, boxes, floor = [track.position], [track.window], []
    for k in range(1, len(frames)):
        track = tracker.update(tracking_cues.frame_of(frames[k], 0.04 * k))
        ok = track.status is not TrackStatus.LOST
        pos.append(track.position if ok else np.full(2, np.nan))
        boxes.append(track.window)
        if ok and visible[k] and tracker.predicted is not None and tracker.measured is not None:
            need = centre[k] - tracker.predicted
            if np.linalg.norm(need) <= 30.0:  # not a jump after a reacquisition
                ideal = tracker.predicted + quantised_action(need, bins) - centre[k]
                floor.append(
                    (
                        float(np.linalg.norm(need)),
                        float(np.linalg.norm(ideal)),
                        float(np.linalg.norm(tracker.measured - centre[k])),
                    )
                )
    return np.array(pos), np.array(boxes, float), floor


def main() -> None:
    ap = experiment_parser(
        "af_quantisation", __doc__, "2 runs of 40 frames",
        seed_help="the first sequence's seed (run i renders seed + i)",
    )  # fmt: skip
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--frames", type=int, default=150)
    args = ap.parse_args()
    if args.quick:
        args.runs, args.frames = 2, 40
    from envs.tasks.tracking import CONFIGURATIONS, render_sequence

    args.out.mkdir(parents=True, exist_ok=True)
    results = {name: [] for name in VARIANTS}
    floor = []
    for i in range(args.seed, args.seed + args.runs):
        config = CONFIGURATIONS[i % len(CONFIGURATIONS)]
        seq = render_sequence(config, seed=i, n_frames=args.frames)
        for name, bins in VARIANTS.items():
            pos, boxes, f = run_af(seq.frames, seq.target_box[0], bins, seq.centre, seq.visible)
            rms, _, ok, _, _ = tracking_cues.score(pos, boxes, seq.centre, seq.visible)
            results[name].append((ok, rms))
            if bins is PAPER_BINS:
                floor += f
        print(
            f"run {i - args.seed + 1}/{args.runs} {config}: "
            + " ".join(f"[{n}] {'ok' if results[n][-1][0] else 'fail'}" for n in VARIANTS),
            flush=True,
        )
    rows = [
        {
            "action bins": name,
            "success": sum(ok for ok, _ in r),
            "runs": len(r),
            "mean rms error [px]": round(float(np.nanmean([e for _, e in r])), 2),
        }
        for name, r in results.items()
    ]
    write_table(rows, args.out, "af_quantisation", "Action fusion against its bins")
    need, ideal, actual = (np.array(c) for c in zip(*floor, strict=True))
    last = bin_speed(PAPER_BINS.speeds - 1)  # the largest step the vote can make [px]
    text = "\n".join(
        [
            "# The paper's bins on these sequences",
            "",
            f"tracked frames in view: {len(need)}",
            f"motion from the prediction: median {np.median(need):.2f} px, "
            f"p95 {np.percentile(need, 95):.2f} px; beyond the last speed bin "
            f"({last:.2f} px): {100 * np.mean(need > last):.1f} %",
            f"error if every cue voted the true motion: median {np.median(ideal):.2f} px, "
            f"p95 {np.percentile(ideal, 95):.2f} px, rms {np.sqrt(np.mean(ideal**2)):.2f} px",
            f"AF's measurement error: median {np.median(actual):.2f} px, "
            f"p95 {np.percentile(actual, 95):.2f} px, rms {np.sqrt(np.mean(actual**2)):.2f} px",
            "",
        ]
    )
    (args.out / "floor.md").write_text(text)
    print((args.out / "af_quantisation.md").read_text())
    print(text)


if __name__ == "__main__":
    main()
