"""Constraint-based upper-body tracking on stereo points (paper 002 §8, Figs. 3 and 5
analogue): T1 (articulated constraints) against T2 (articulated + valid-pose SVM).

    python experiments/constrained_tracking.py --out runs/constrained_tracking
        [--easy 49_18,49_19,lambada]
        [--hard charleston1,14_24,14_24@100,14_24@200,14_24@300,14_24@400,14_24@500]
        [--whole-body pirouette,backflip] [--frames 100] [--views cam0] [--C 100]
        [--sigma 2] [--seeds 0,1,2] [--joint-prior 0.001] [--mirror] [--svm-rounds 8]
        [--rosen-steps 5] [--svm-gate 25] [--fps 20]
        [--negative-hinges joint-ranges|full-turn] [--mocap ../shared/data/cmu_mocap]

The capture studio plays each sequence at ``--fps`` frames a second (20;
paper 002 tracked at 6–10 Hz) — a clip, or with ``clip@k`` the stretch of a
clip from its frame k (counted at 20 fps, whatever --fps) — for up to
``--frames`` frames; one stereo head (camera ``--views``; depth noise of a
0.12 m baseline with 0.1 px disparity noise) gives the person's points by
depth background subtraction (servo.human.depth).
servo.human.ConstrainedBodyTracker follows the six upper-body limbs from the
sequence's first pose: T1 with the articulated projection only; T2 with the
valid-pose SVM too, trained (C, σ) on a library of clip poses at 20 fps
(with --mirror also their mirror images, left for right) and 6 000 random
poses (hinges uniform in their joint ranges, or over a full turn). Two
libraries, neither holding a tracked pose: "T2 (clip left out)" — the other
clips only; "T2 (stretch left out)" — also the tracked clip's frames more
than 2 s before or after the stretch (the activity is known, the tracked
motion is not; paper 002 trained on 150 000 poses of 200 sequences). Sets,
as paper 002's S1 and S2 (a person in front of a stereo camera): easy — slow
motions, few self-occlusions; hard — fast motions and self-occlusions (a
dance, and 14_24's traffic gestures: waving, pointing, the arms crossing the
body); and, beyond paper 002's setting, whole-body turns and flips
(pirouette, backflip: the torso spins about its axis or turns over, out of
one stereo head's upper-body view). Each sequence's mean upper-body speed
relative to the thorax is printed, and how often a limb is hidden (at the
true pose fewer than the ICP's 15 points within 6 cm of it); the walks and
the run cross the studio and leave a single static stereo head's view, so
they are in none. A frame is tracked correctly when all 8 upper-body
landmarks (thorax, head, shoulders, elbows, wrists) are within 10 cm of the
studio's. --joint-prior weighs the prior that a joint the points leave free
stays as it was (0: eq. 9 alone). Writes frames.csv (appended as it goes),
summary.md, correct.png (Fig. 3 analogue) and decision.png (the SVM's f
along the sequence where T2 gains most over T1, Fig. 5 analogue).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "cmu_mocap"
TRACKERS = ("T1", "T2 (clip left out)", "T2 (stretch left out)")
GUARD_FRAMES = 40  # 2 s at 20 fps kept out of the library either side of a tracked stretch


def segment(name: str) -> tuple[str, int]:
    """A sequence name "clip" or "clip@start" -> (clip, first frame at 20 fps)."""
    clip, _, start = name.partition("@")
    if start and not start.isdigit():
        raise SystemExit(f"sequence {name!r}: expected clip or clip@first_frame")
    return clip, int(start or 0)


def at_rate(start: int, frames: int, fps: float) -> tuple[int, int]:
    """A stretch from frame ``start`` (at 20 fps) tracked for ``frames`` frames at ``fps``:
    its first frame at fps, and the frames at 20 fps it spans (the library's rate)."""
    return int(round(start * fps / 20.0)), int(np.ceil(frames * 20.0 / fps))


def pose_library(mocap: Path, model, studio, mirror: bool = False) -> dict:
    """Clip name -> features (n, k, F) of its poses at 20 fps: k = 1, or 2 with the pose
    mirrored left for right when ``mirror``."""
    from envs.motion import load_clip
    from servo.human.pose_prior import pose_features

    def features(q):
        f = pose_features(model, q)
        return np.stack([f, pose_features(model, q, mirror=True)] if mirror else [f], axis=1)

    return {
        p.stem: features(load_clip(p, studio.physics, fps=20.0).qpos)
        for p in sorted(mocap.glob("*.amc"))
    }


def library_without(library: dict, clip: str, stretch: tuple[int, int] | None) -> np.ndarray:
    """(M, F) library features without ``clip`` — or, with ``stretch`` (first, last frame),
    without the clip's frames from GUARD_FRAMES before the stretch to GUARD_FRAMES after."""
    parts = [f for name, f in library.items() if name != clip]
    if stretch is not None:
        own = library[clip]
        keep = np.ones(len(own), dtype=bool)
        keep[max(stretch[0] - GUARD_FRAMES, 0) : stretch[1] + GUARD_FRAMES + 1] = False
        parts.append(own[keep])
    return np.concatenate(parts).reshape(-1, next(iter(library.values())).shape[-1])


def train_svms(
    library, sequences, frames, model, ranges, C: float, sigma: float, seed: int, stretch=True
):
    """Per sequence name: (SVM without its clip, SVM without its stretch — None unless
    ``stretch``); ranges: (J, 2) hinge ranges [rad] for the random negatives."""
    from servo.human.pose_prior import ValidPoseSvm, pose_features, random_poses

    negatives = pose_features(model, random_poses(model, ranges, 6000, np.random.default_rng(seed)))
    clip_out, out = {}, {}
    for name in sequences:
        clip, start = segment(name)
        if clip not in clip_out:
            clip_out[clip] = ValidPoseSvm(C, sigma).fit(
                library_without(library, clip, None), negatives
            )
        stretch_out = None
        if stretch:
            valid = library_without(library, clip, (start, start + frames))
            stretch_out = ValidPoseSvm(C, sigma).fit(valid, negatives)
        out[name] = (clip_out[clip], stretch_out)
    return out


def hidden_limbs(model, q, points_m) -> int:
    """How many of the six upper-body limbs the stereo points (M, 3) [m] leave unseen at the
    true pose q (nq,): fewer than the ICP's MIN_LIMB_POINTS (15) within its gate (6 cm) of
    the limb — hidden by another limb, turned away, or out of view."""
    from servo.human.limb_icp import MIN_LIMB_POINTS, UpperBody, icp_motions

    body, R, p = UpperBody.of_body(model, q)
    return int(np.sum(icp_motions(body, R, p, points_m)[2] < MIN_LIMB_POINTS))


def track_clip(
    studio, model, q, views, backgrounds, svms, seed: int, write, config, fps: float
) -> float:
    """Track the poses q (n, nq) with T1 and both T2; write a row per frame and tracker.
    Returns the clip's mean upper-body speed relative to the thorax [m/s]."""
    from servo.human.constrained_tracker import ConstrainedBodyTracker
    from servo.human.depth import person_points
    from servo.human.limb_icp import LANDMARKS

    ids = [model.body(b) for b in LANDMARKS]
    trackers = {
        name: ConstrainedBodyTracker(model, q[0], svm, backgrounds, config, seed=seed)
        for name, svm in zip(TRACKERS, (None, *svms), strict=True)
    }
    truth = np.array([model.forward(x)[0][ids] for x in q])
    for k in range(1, len(q)):
        studio.set_pose(q[k])
        frames = studio.frames(t=k / fps, cameras=tuple(views), depth=True)
        points = person_points(frames, backgrounds)  # once for the count and every tracker
        hidden = hidden_limbs(model, q[k], points)
        for name, tracker in trackers.items():
            pose = tracker.update_points(points)
            err = np.linalg.norm(pose.joint_positions - truth[k], axis=1)
            write({
                "tracker": name, "frame": k, "correct": int(err.max() <= 0.10),
                "mean_err_mm": 1000 * err.mean(), "max_err_mm": 1000 * err.max(),
                "decision": float(svms[1].decision(tracker.features(tracker.R))[0]),
                "seconds": tracker.last_stats["seconds"],
                "svm_steps": tracker.last_stats["svm_steps"],
                "svm_rejected": tracker.last_stats["svm_rejected"],
                "hidden_limbs": hidden,
            })  # fmt: skip
    rel = truth - truth[:, :1]
    return float(np.linalg.norm(np.diff(rel, axis=0), axis=2).mean() * fps)


def main() -> None:
    from servo.human.pose_prior import NEGATIVE_HINGES

    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--out", type=Path, default=Path("runs/constrained_tracking"))
    ap.add_argument("--easy", default="49_18,49_19,lambada")
    ap.add_argument(
        "--hard", default="charleston1,14_24,14_24@100,14_24@200,14_24@300,14_24@400,14_24@500"
    )
    ap.add_argument("--whole-body", default="pirouette,backflip")
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--views", default="cam0")
    ap.add_argument("--C", type=float, default=100.0)
    ap.add_argument("--sigma", type=float, default=2.0)
    ap.add_argument("--seeds", default="0,1,2", help="depth-noise and SVM seeds, one run each")
    ap.add_argument("--joint-prior", type=float, default=0.001)
    ap.add_argument("--mirror", action="store_true", help="mirrored poses in the library too")
    ap.add_argument("--svm-rounds", type=int, default=8, help="T2's SVM step on the last N rounds")
    ap.add_argument("--rosen-steps", type=int, default=5, help="gradient-projection steps a round")
    ap.add_argument("--svm-gate", type=float, default=25.0, help="largest eq. 11 cost (inf: none)")
    ap.add_argument("--fps", type=float, default=20.0, help="tracked frames a second")
    ap.add_argument(
        "--negative-hinges", choices=NEGATIVE_HINGES, default="joint-ranges",
        help="the random negatives' hinges: uniform in the joint ranges, or over a full turn",
    )  # fmt: skip
    ap.add_argument("--mocap", type=Path, default=SHARED)
    args = ap.parse_args()
    if not (args.fps > 0 and np.isfinite(args.fps)):
        raise SystemExit(f"--fps must be > 0, got {args.fps}")
    from envs.capture import CaptureStudio, StudioConfig
    from envs.motion import load_clip
    from servo.human.constrained_tracker import ConstrainedConfig
    from servo.human.depth import DepthBackground
    from servo.human.pose_prior import negative_ranges

    sets = {"easy": args.easy, "hard": args.hard, "whole-body": args.whole_body}
    sets = {k: v.split(",") for k, v in sets.items() if v}
    clips = [segment(c)[0] for names in sets.values() for c in names]
    missing = [c for c in clips if not (args.mocap / f"{c}.amc").exists()]
    if missing:
        raise SystemExit(
            f"clips not found in {args.mocap}: {missing} (see ../shared/data/README.md)"
        )
    seeds = [int(v) for v in args.seeds.split(",")]
    sequences = [c for names in sets.values() for c in names]
    config = ConstrainedConfig(
        joint_prior=args.joint_prior,
        svm_rounds=args.svm_rounds,
        rosen_steps=args.rosen_steps,
        svm_gate=args.svm_gate,
    )
    views = args.views.split(",")
    args.out.mkdir(parents=True, exist_ok=True)
    from row_log import RowLog

    speeds = {}
    with (args.out / "frames.csv").open("w", newline="") as fh:
        log = RowLog(fh)
        rows, write = log.rows, log.write

        studio = CaptureStudio()
        model = studio.body_model()
        ranges = negative_ranges(
            [studio.model.joint(n).range for n in model.joint_names], args.negative_hinges
        )
        library = pose_library(args.mocap, model, studio, args.mirror)
        studio.close()
        for seed in seeds:
            span = at_rate(0, args.frames, args.fps)[1]
            svms = train_svms(library, sequences, span, model, ranges, args.C, args.sigma, seed)
            for set_name, names in sets.items():
                for clip in names:  # a studio per clip: its noise does not depend on the order
                    name, start = segment(clip)
                    studio = CaptureStudio(StudioConfig(seed=seed))
                    backgrounds = {n: DepthBackground(studio.empty_depth(n)) for n in views}
                    q = load_clip(args.mocap / f"{name}.amc", studio.physics, fps=args.fps)
                    first = at_rate(start, args.frames, args.fps)[0]
                    q = q.centred().qpos[first : first + args.frames + 1]
                    if len(q) < 2:
                        raise SystemExit(f"sequence {clip!r}: the clip ends before frame {start}")
                    speeds[clip] = track_clip(
                        studio, model, q, views, backgrounds, svms[clip], seed,
                        lambda row, c=clip, s=set_name, sd=seed: write(
                            {"seed": sd, "set": s, "clip": c, **row}), config, args.fps,
                    )  # fmt: skip
                    studio.close()
                    for name in TRACKERS:
                        sel = [r for r in rows if (r["clip"], r["tracker"], r["seed"]) ==
                               (clip, name, seed)]  # fmt: skip
                        ok = 100 * np.mean([r["correct"] for r in sel])
                        err = np.mean([r["mean_err_mm"] for r in sel])
                        print(f"seed {seed} {set_name} {clip} {name}: {ok:.0f} % correct, "
                              f"{err:.0f} mm", flush=True)  # fmt: skip
    write_summary(rows, speeds, sets, args)
    plot(rows, sets, args.out)


def write_summary(rows, speeds, sets, args) -> None:
    from servo.human.constrained_tracker import ConstrainedConfig

    seeds = sorted({r["seed"] for r in rows})

    def share(sel):
        return 100 * np.mean([r["correct"] for r in sel]) if sel else float("nan")

    def cell(sel):
        """pooled share, and each seed's ("–" without frames)"""
        if not sel:
            return "–"
        per = " / ".join(
            f"{v:.0f}" if np.isfinite(v) else "–"
            for v in (share([r for r in sel if r["seed"] == sd]) for sd in seeds)
        )
        return f"{share(sel):.1f} % ({per})"

    lines = [
        "# Constraint-based upper-body tracking (paper 002): T1 against T2",
        "",
        f"Stereo view(s) {args.views}, {args.fps:g} fps, up to {args.frames} frames a clip; "
        f"SVM C = {args.C:g}, σ = {args.sigma:g}, mirrored poses {'in' if args.mirror else 'out'}, "
        f"negatives' hinges over {args.negative_hinges}; "
        f"joint prior {args.joint_prior:g}; T2's SVM step on the last {args.svm_rounds} of "
        f"{ConstrainedConfig().iterations} rounds, {args.rosen_steps} gradient-projection steps "
        f"each, gate {args.svm_gate:g}; correct: all 8 landmarks within 10 cm; seeds "
        f"{', '.join(map(str, seeds))} (depth noise, SVM negatives, point subsets): the "
        "share over all of them, and each seed's in brackets.",
        "",
        "| set | " + " | ".join(TRACKERS) + " |",
        "|---|" + "---|" * len(TRACKERS),
    ]
    for set_name in sets:
        cells = [cell([r for r in rows if r["set"] == set_name and r["tracker"] == t])
                 for t in TRACKERS]  # fmt: skip
        lines.append(f"| {set_name} | " + " | ".join(cells) + " |")
    lines += ["", "| set | clip | speed [m/s] | limb hidden [% of frames] | frames | " +
        " | ".join(f"{t} correct, mean error" for t in TRACKERS) + " |",
        "|---|---|---|---|---|" + "---|" * len(TRACKERS)]  # fmt: skip
    for set_name, names in sets.items():
        for clip in names:
            cells = []
            for t in TRACKERS:
                sel = [r for r in rows if r["clip"] == clip and r["tracker"] == t]
                cells.append(f"{cell(sel)}, {np.mean([r['mean_err_mm'] for r in sel]):.0f} mm")
            t1 = [r for r in rows if (r["clip"], r["tracker"]) == (clip, "T1")]
            n = len([r for r in t1 if r["seed"] == seeds[0]])
            hidden = 100 * np.mean([r["hidden_limbs"] > 0 for r in t1])
            lines.append(
                f"| {set_name} | {clip} | {speeds[clip]:.2f} | {hidden:.0f} | {n} | "
                + " | ".join(cells)
                + " |"
            )
    paper = [r for r in rows if r["set"] != "whole-body"]  # paper 002's setting
    lines += ["", "Frames by self-occlusion (a limb hidden at the true pose; every sequence "
              "but the whole-body set's):",
              "", "| frames | share | " + " | ".join(TRACKERS) + " |",
              "|---|---|" + "---|" * len(TRACKERS)]  # fmt: skip
    groups = [("", paper)] + [(f"{name}: ", [r for r in paper if r["set"] == name])
                              for name in sets if name != "whole-body"]  # fmt: skip
    for prefix, group in groups:  # all of them, then each set (share: within the set)
        t1 = [r for r in group if r["tracker"] == "T1"]
        for label, hidden in (("no limb hidden", False), ("a limb hidden", True)):
            cells = [cell([r for r in group if r["tracker"] == t
                           and (r["hidden_limbs"] > 0) == hidden]) for t in TRACKERS]  # fmt: skip
            share_frames = 100 * np.mean([(r["hidden_limbs"] > 0) == hidden for r in t1])
            lines.append(f"| {prefix}{label} | {share_frames:.0f} % | " + " | ".join(cells) + " |")
    lines += ["", "| tracker | median s/frame | frames/s |", "|---|---|---|"]
    for t in TRACKERS:
        s = float(np.median([r["seconds"] for r in rows if r["tracker"] == t]))
        lines.append(f"| {t} | {s:.3f} | {1 / s:.1f} |")
    lines.append("")
    (args.out / "summary.md").write_text("\n".join(lines))
    print("\n".join(lines))


def plot(rows, sets, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3))
    width = 0.8 / len(TRACKERS)
    for k, t in enumerate(TRACKERS):
        vals = [100 * np.mean([r["correct"] for r in rows if r["set"] == s and r["tracker"] == t])
                for s in sets]  # fmt: skip
        ax.bar(np.arange(len(sets)) + (k - 1) * width, vals, width, label=t)
    ax.set_xticks(range(len(sets)), list(sets))
    ax.set_ylabel("frames correctly tracked [%]")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "correct.png", dpi=110)
    plt.close(fig)

    first = min(r["seed"] for r in rows)
    rows = [r for r in rows if r["seed"] == first]  # the decision plot: one seed's runs

    def gap(clip):
        c = {t: np.mean([r["correct"] for r in rows if r["clip"] == clip and r["tracker"] == t])
             for t in TRACKERS}  # fmt: skip
        return c[TRACKERS[2]] - c["T1"]

    clip = max((c for names in sets.values() for c in names), key=gap)
    fig, ax = plt.subplots(figsize=(7, 3))
    for t in TRACKERS:
        sel = [r for r in rows if r["clip"] == clip and r["tracker"] == t]
        ax.plot([r["frame"] for r in sel], [r["decision"] for r in sel], label=f"f, {t}")
    t1 = [r for r in rows if r["clip"] == clip and r["tracker"] == "T1"]
    lost = [r["frame"] for r in t1 if not r["correct"]]
    ax.scatter(lost, np.full(len(lost), ax.get_ylim()[0]), marker="|", color="k", label="T1 wrong")
    ax.axhline(0.0, color="grey", lw=0.8)
    ax.set_xlabel("frame")
    ax.set_ylabel("SVM decision f (stretch left out)")
    ax.set_title(clip, fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "decision.png", dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
