"""Per-frame update time of the voting tracker and OpenCV's trackers, as JSON.

    python -m experiments.bench_tracking [--frames 300]

A rendered living-room sequence (moving sensor) at 320x240, the target
initialised with a 60 x 60 window; every method runs on the same frames on
one thread (RF with the correlation-filter cue, RF-paper with the paper's four cues).
Figures: median and p95 milliseconds per update, rendering excluded;
for the voting tracker also split into tracking frames (the track was OK or
REACQUIRED before the update) and search frames (it was LOST: the whole image
is searched), as the sequence has the target out of view for a third of it.
"""

from __future__ import annotations

import json

import cv2
import numpy as np

from experiments import tracking_cues as tc
from experiments.common import experiment_parser, report


def time_cue_tracker(method: str, frames, box):
    """Update times [s] of the voting tracker: all (N-1,) and, by the status before
    each update, {"tracking": ..., "search": ...}."""
    import time

    from servo.interfaces import Detection, TrackStatus

    tracker = tc.cue_tracker(method)
    tracker.start(tc.frame_of(frames[0], 0.0), Detection("target", tuple(box), 2.0))
    times, kinds = [], {"tracking": [], "search": []}
    for k in range(1, len(frames)):
        frame = tc.frame_of(frames[k], 0.04 * k)
        searching = tracker.status is TrackStatus.LOST
        t0 = time.perf_counter()
        tracker.update(frame)
        dt = time.perf_counter() - t0
        times.append(dt)
        kinds["search" if searching else "tracking"].append(dt)
    return np.array(times), kinds


def main() -> None:
    ap = experiment_parser(
        "bench_tracking", __doc__, "30 frames", seed_help="the rendered sequence's seed"
    )
    ap.add_argument("--frames", type=int, default=300)
    args = ap.parse_args()
    if args.quick:
        args.frames = 30
    cv2.setNumThreads(1)
    from envs.tasks.tracking import render_sequence

    seq = render_sequence("moving_sensor", seed=args.seed, n_frames=args.frames)
    cu, cv = seq.centre[0]
    box = (cu - 30, cv - 30, 60, 60)
    out = {}
    split = {}
    for m in ("RF", tc.PAPER_RF, "AF"):
        t, split[m] = time_cue_tracker(m, seq.frames, box)
        out[m] = t
    for name, make in tc.opencv_peers().items():
        _, _, t = tc.run_opencv(make, seq.frames, box)
        out[name] = t
    text = json.dumps(
        {
            m: {
                "median_ms": round(1000 * float(np.median(t)), 3),
                "p95_ms": round(1000 * float(np.percentile(t, 95)), 3),
            }
            for m, t in out.items()
        }
        | {
            f"{m} {kind}": {
                "frames": len(t),
                "median_ms": round(1000 * float(np.median(t)), 3),
                "p95_ms": round(1000 * float(np.percentile(t, 95)), 3),
            }
            for m, kinds in split.items()
            for kind, t in kinds.items()
            if len(t)
        }
        | {"frames": args.frames, "window": "60x60", "resolution": "320x240"},
        indent=2,
    )
    report(args.out, "bench_tracking.json", text)


if __name__ == "__main__":
    main()
