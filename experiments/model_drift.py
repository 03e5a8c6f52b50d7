"""Does the edge tracker [004 §5] know when it is wrong? Injected drift, against rendered truth.

    python -m experiments.model_drift --out runs/model_drift [--seeds 4] [--seed 0] [--quick]

On the model-tracking sequences of :mod:`envs.tasks.model_tracking` (without the
occluder, full light, 60 frames), per prop and seed, a clean run (started from the
truth) and three kinds of injected drift, each at a few frames of the sequence:

- ``start``: the track is started from the truth moved by 3-6 cm and 15-40 deg
  (random directions, beyond the refinement's basin; the wrong initial pose a
  pose initialiser can hand over);
- ``jump``: an unmodelled fast motion, 8 frames of the sequence skipped at once
  (the camera moves 7-12 cm and about 13 deg between two frames);
- ``blur``: 6 frames smeared by a 25-pixel linear motion blur.

A frame is *wrong* when the estimate is more than 1 cm or 5 deg from the truth
(cylinders: the angle between the axes, their spin being free; boxes: the nearer of
the pose and its half-turn about the box's z axis, which its edges cannot tell apart
and its grasps do not mind). A case is *caught*
when no frame from the 6th after the injection on (to 15 frames after it) reports
OK while wrong: the tracker reported LOST within 5 frames, or came back to the
truth. Writes ``cases.csv``, ``drift.md`` / ``drift.csv`` (per kind: cases, caught, LOST
within 5 frames, recovered, median frames to the first LOST) and ``ok_precision.md`` (of
the frames reported OK, the share wrong, clean runs and injected cases apart, over all
distances and at the fetch mission's working range, 0.3-0.8 m).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from envs.status_audit import WRONG_DEG, WRONG_M, symmetric_pose_error
from experiments.common import experiment_parser, write_table
from experiments.model_tracking import frame
from servo.geometry.se3 import se3_exp
from servo.interfaces import TrackStatus
from servo.objects import object_models
from servo.pose import EdgeModelTracker, EdgeTrackerConfig

CATCH_FRAMES = 5  # a drift must be reported (or undone) within this many frames
WATCH_FRAMES = 15  # frames watched after an injection
JUMP_FRAMES = 8  # frames skipped by the fast motion
BLUR_PX, BLUR_FRAMES = 25, 6


def motion_blur(image: np.ndarray, length_px: int, angle_rad: float) -> np.ndarray:
    """``image`` smeared along a line of ``length_px`` pixels at ``angle_rad``."""
    k = np.zeros((length_px, length_px), np.float32)
    c = (length_px - 1) / 2
    d = np.array([math.cos(angle_rad), math.sin(angle_rad)]) * c
    cv2.line(k, (round(c - d[0]), round(c - d[1])), (round(c + d[0]), round(c + d[1])), 1.0, 1)
    return cv2.filter2D(image, -1, k / k.sum())


def offset_pose(T: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """T moved by 3-6 cm and turned by 15-40 deg about its centre (random directions)."""
    v, w = rng.normal(size=3), rng.normal(size=3)
    xi = np.concatenate(
        [
            rng.uniform(0.03, 0.06) * v / np.linalg.norm(v),
            math.radians(rng.uniform(15, 40)) * w / np.linalg.norm(w),
        ]
    )
    return T @ se3_exp(xi)


def run_case(seq, kind: str, k0: int, rng: np.random.Generator, config=None) -> list[dict]:
    """Per frame from k0 on: (status, wrong) of a track with the drift ``kind`` at k0
    (``clean``: none, started from the truth at frame 0)."""
    tracker = EdgeModelTracker(config)
    n = len(seq.frames)
    order = list(range(n))
    if kind == "jump":
        order = list(range(k0 + 1)) + list(range(k0 + 1 + JUMP_FRAMES, n))
    if kind == "start":
        order = order[k0:]
    blur_angle = rng.uniform(0, math.pi)
    rows = []
    for i, k in enumerate(order):
        image = seq.frames[k]
        if kind == "blur" and k0 <= k < k0 + BLUR_FRAMES:
            image = motion_blur(image, BLUR_PX, blur_angle)
        f = frame(image, seq.camera, 0.04 * i)
        if i == 0:
            T0 = offset_pose(seq.T_cam_obj[k], rng) if kind == "start" else seq.T_cam_obj[k]
            track = tracker.start(f, seq.prop, T0)
        else:
            track = tracker.update(f)
        et, er = symmetric_pose_error(track.T_cam_obj, seq.T_cam_obj[k], seq.prop)
        after = i - order.index(k0) if kind != "clean" else i
        if kind == "jump":
            after -= 1  # the injection is the first frame after the skip
        m = tracker.last
        rows.append(
            {
                "after": after,
                "distance_m": round(float(np.linalg.norm(seq.T_cam_obj[k][:3, 3])), 3),
                "ok": track.status is TrackStatus.OK,
                "wrong": et > WRONG_M or er > WRONG_DEG,
                "t_err_mm": round(et * 1000, 2),
                "r_err_deg": round(er, 2),
                "match_share": round(m.match_share, 3),
                "residual_px": round(m.fit.scale, 3) if m.fit is not None else None,
                "projection_error_deg": round(m.projection_error_deg, 2),
                "nodes": len(m.nodes.pixels),
            }
        )
    return rows


def judge(rows: list[dict]) -> dict:
    """One injected case: caught, LOST within CATCH_FRAMES, recovered, first LOST."""
    watched = [r for r in rows if 0 <= r["after"] <= WATCH_FRAMES]
    first_lost = next((r["after"] for r in watched if not r["ok"]), None)
    late_wrong_ok = any(r["ok"] and r["wrong"] for r in watched if r["after"] > CATCH_FRAMES)
    drifted = any(r["wrong"] for r in watched)
    return {
        "drifted": drifted,
        "caught": not late_wrong_ok,
        "lost_in_time": first_lost is not None and first_lost <= CATCH_FRAMES,
        "recovered": not late_wrong_ok
        and not any(r["wrong"] for r in watched if r["after"] > CATCH_FRAMES),
        "first_lost": first_lost,
    }


def main() -> None:
    ap = experiment_parser(
        "model_drift", __doc__, "2 props, 1 seed",
        seed_help="the first sequence seed (seeds seed .. seed + seeds - 1)",
    )  # fmt: skip
    ap.add_argument("--seeds", type=int, default=4, help="how many seeds")
    ap.add_argument("--frames", type=int, default=60)
    args = ap.parse_args()
    from envs.tasks.model_tracking import render_model_sequence

    args.out.mkdir(parents=True, exist_ok=True)
    props = [p for p in object_models() if p != "pasta_box"]
    seeds = range(args.seed, args.seed + args.seeds)
    if args.quick:
        props, seeds = ["rice_package", "soda_can"], range(args.seed, args.seed + 1)
    config = EdgeTrackerConfig()
    cases, ok_rows = [], {"clean": [], "injected": []}
    for prop in props:
        for seed in seeds:
            rng = np.random.default_rng([seed, 0xD21F7])
            seq = render_model_sequence(
                prop, seed, args.frames, occlusion=False, lighting_change=False
            )
            ok_rows["clean"] += run_case(seq, "clean", 0, rng, config)
            for kind in ("start", "jump", "blur"):
                for k0 in (10, 25, 40):
                    rows = run_case(seq, kind, k0, rng, config)
                    ok_rows["injected"] += rows
                    case = {"prop": prop, "seed": seed, "kind": kind, "frame": k0}
                    cases.append(case | judge(rows))
            caught = sum(c["caught"] for c in cases)
            print(prop, seed, "caught", caught, "/", len(cases), flush=True)
    write_table(cases, args.out, "cases", "Injected drift, one row per case")
    summary = []
    for kind in ("start", "jump", "blur", "all"):
        cs = [c for c in cases if kind in ("all", c["kind"])]
        lost = [c["first_lost"] for c in cs if c["first_lost"] is not None]
        summary.append(
            {
                "kind": kind,
                "cases": len(cs),
                "drifted": sum(c["drifted"] for c in cs),
                "caught": round(np.mean([c["caught"] for c in cs]), 3),
                "lost_within_5": round(np.mean([c["lost_in_time"] for c in cs]), 3),
                "recovered": round(np.mean([c["recovered"] for c in cs]), 3),
                "median_frames_to_lost": float(np.median(lost)) if lost else None,
            }
        )
    write_table(summary, args.out, "drift", "Injected drift: caught within 5 frames")
    precision = []
    for name, rows in ok_rows.items():
        for near in (False, True):
            rs = [r for r in rows if not near or 0.3 <= r["distance_m"] <= 0.8]
            ok = [r for r in rs if r["ok"]]
            precision.append(
                {
                    "frames": name,
                    "distances": "0.3-0.8 m" if near else "all",
                    "frames_total": len(rs),
                    "reported_ok": len(ok),
                    "ok_and_wrong": sum(r["wrong"] for r in ok),
                    "share_wrong": round(sum(r["wrong"] for r in ok) / max(len(ok), 1), 4),
                }
            )
    write_table(precision, args.out, "ok_precision", "Of the frames reported OK, the share wrong")
    print((args.out / "drift.md").read_text())
    print((args.out / "ok_precision.md").read_text())


if __name__ == "__main__":
    main()
