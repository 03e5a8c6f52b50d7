"""Per-frame update time of the voting tracker and OpenCV's trackers, as JSON.

    python experiments/bench_tracking.py [--frames 300]

A rendered living-room sequence (moving sensor) at 320x240, the target
initialised with a 60 x 60 window; every method runs on the same frames on
one thread. Figures: median and p95 milliseconds per update, rendering excluded.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
from pathlib import Path

import cv2
import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, default=300)
    args = ap.parse_args()
    cv2.setNumThreads(1)
    spec = importlib.util.spec_from_file_location(
        "tracking_cues", Path(__file__).with_name("tracking_cues.py")
    )
    tc = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tc)
    from envs.tasks.tracking import render_sequence

    seq = render_sequence("moving_sensor", seed=0, n_frames=args.frames)
    cu, cv = seq.centre[0]
    box = (cu - 30, cv - 30, 60, 60)
    out = {}
    for m in ("RF", "AF"):
        _, _, t = tc.run_cue_tracker(m, seq.frames, box)
        out[m] = t
    for name, make in tc.opencv_peers().items():
        _, _, t = tc.run_opencv(make, seq.frames, box)
        out[name] = t
    print(
        json.dumps(
            {
                m: {
                    "median_ms": round(1000 * float(np.median(t)), 3),
                    "p95_ms": round(1000 * float(np.percentile(t, 95)), 3),
                }
                for m, t in out.items()
            }
            | {"frames": args.frames, "window": "60x60", "resolution": "320x240"},
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
