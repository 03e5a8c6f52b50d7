"""Constraint-based upper-body tracking on stereo points ([002 §8], [002 Figs. 3 and 5]
analogue): T1 (articulated constraints) against T2 (articulated + valid-pose SVM).

    python -m experiments.constrained_tracking --out runs/constrained_tracking
        [--candidates CLIP,...] [--slow 0.2] [--occluded 15]
        [--easy SEQ,... --hard SEQ,...] [--whole-body pirouette,backflip]
        [--frames 100] [--views cam0] [--C 100] [--sigma 2] [--seeds 0,1,2]
        [--joint-prior 0.001] [--mirror] [--svm-rounds 8] [--rosen-steps 5]
        [--svm-gate 25] [--fps 20] [--negative-hinges joint-ranges|full-turn]
        [--mocap DIR]
    python -m experiments.constrained_tracking --merge runs/a,runs/b --out runs/c [settings]

The capture studio plays each sequence at ``--fps`` frames a second (20;
[002] tracked at 6–10 Hz) — a clip, or with ``clip@k`` the stretch of a
clip from its frame k (counted at 20 fps, whatever --fps) — for up to
``--frames`` frames; one stereo head (camera ``--views``; depth noise of a
0.12 m baseline with 0.1 px disparity noise) gives the person's points by
depth background subtraction (servo.human.depth). The walks and runs
(IN_PLACE) are played in place, as on a treadmill: crossing the studio they
would leave a single static stereo head's view.
servo.human.ConstrainedBodyTracker follows the six upper-body limbs from the
sequence's first pose: T1 with the articulated projection only; T2 with the
valid-pose SVM too, trained (C, σ) on a library of clip poses at 20 fps
(with --mirror also their mirror images, left for right) and 6 000 random
poses (hinges uniform in their joint ranges, or over a full turn). Two
libraries, neither holding a tracked pose: "T2 (clip left out)" — the other
clips only; "T2 (stretch left out)" — also the tracked clip's frames more
than 2 s before or after the stretch (the activity is known, the tracked
motion is not; [002] trained on 150 000 poses of 200 sequences).

Sets, as [002]'s S1 and S2 (a person in front of a stereo camera): easy —
slow motions, few self-occlusions; hard — fast motions and self-occlusions.
By default they are measured: every stretch of ``--frames`` of each
candidate clip (all but the whole-body ones) is played once (seed 0's
noise) and sorted by its mean upper-body speed relative to the thorax and
the share of its frames in which a limb is hidden (at the true pose fewer
than the ICP's 15 points within 6 cm of it: behind another limb, turned
away, out of view) — SETS_RULE with --slow and --occluded; the stretches
that are slow with self-occlusions, or fast without, are the set "other".
--easy and --hard give the sets instead. One more set, beyond [002]'s
setting: whole-body turns and flips (pirouette, backflip: the torso spins
about its axis or turns over, out of one stereo head's upper-body view). A
frame is tracked correctly when all 8 upper-body landmarks (thorax, head,
shoulders, elbows, wrists) are within 10 cm of the studio's. --joint-prior
weighs the prior that a joint the points leave free stays as it was (0:
[002 eq. 9] alone). Writes sequences.csv (each sequence's set, speed and
self-occlusion), frames.csv (appended as it goes), summary.md, correct.png
([002 Fig. 3] analogue) and decision.png (the SVM's f along the sequence where T2
gains most over T1, [002 Fig. 5] analogue). --merge summarises runs made apart
with the same settings but --seeds (one process a core).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from envs.human_library import pose_library
from experiments.common import (
    RowLog,
    clip_paths,
    experiment_parser,
    pyplot,
    read_rows,
    report,
    required_data,
    save_figure,
    write_rows,
)
from experiments.common.sequences import (
    SETS_RULE,
    at_rate,
    candidate_stretches,
    hidden_limbs,
    landmark_truth,
    measure,
    measured_sets,
    segment,
    sequence_poses,
)
from experiments.common.valid_pose import train_svms

TRACKERS = ("T1", "T2 (clip left out)", "T2 (stretch left out)")


def track_clip(
    studio, model, q, views, backgrounds, svms, seed: int, write, config, fps: float
) -> None:
    """Track the poses q (n, nq) with T1 and both T2; write a row per frame and tracker."""
    from servo.human.common.depth import person_points
    from servo.human.constrained.constrained_tracker import ConstrainedBodyTracker

    trackers = {
        name: ConstrainedBodyTracker(model, q[0], svm, backgrounds, config, seed=seed)
        for name, svm in zip(TRACKERS, (None, *svms), strict=True)
    }
    truth = landmark_truth(model, q)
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


def parse_args(argv=None) -> argparse.Namespace:
    from servo.human.constrained.pose_prior import NEGATIVE_HINGES

    ap = experiment_parser(
        "constrained_tracking", __doc__, "the easy set 14_24, 10 frames, seed 0, no whole-body set",
        seed="0,1,2", seed_help="depth-noise and SVM seeds",
    )  # fmt: skip
    ap.add_argument("--easy", default=None, help="the easy set given (else measured)")
    ap.add_argument("--hard", default=None, help="the hard set given (else measured)")
    ap.add_argument(
        "--candidates", default="",
        help="clips whose stretches the sets are measured from (default: all but --whole-body)",
    )  # fmt: skip
    ap.add_argument("--slow", type=float, default=0.2, help="easy below this speed [m/s]")
    ap.add_argument("--occluded", type=float, default=15.0, help="hard from this limb hidden [%%]")
    ap.add_argument("--whole-body", default="pirouette,backflip")
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--views", default="cam0")
    ap.add_argument("--C", type=float, default=100.0)
    ap.add_argument("--sigma", type=float, default=2.0)
    ap.add_argument("--joint-prior", type=float, default=0.001)
    ap.add_argument("--mirror", action="store_true", help="mirrored poses in the library too")
    ap.add_argument("--svm-rounds", type=int, default=8, help="T2's SVM step on the last N rounds")
    ap.add_argument("--rosen-steps", type=int, default=5, help="gradient-projection steps a round")
    ap.add_argument(
        "--svm-gate", type=float, default=25.0, help="largest [002 eq. 11] cost (inf: none)"
    )
    ap.add_argument("--fps", type=float, default=20.0, help="tracked frames a second")
    ap.add_argument(
        "--negative-hinges", choices=NEGATIVE_HINGES, default="joint-ranges",
        help="the random negatives' hinges: uniform in the joint ranges, or over a full turn",
    )  # fmt: skip
    ap.add_argument("--merge", default="", help="runs (folders) to summarise together")
    ap.add_argument("--mocap", type=Path, default=None, help="motion clips (default: cmu_mocap)")
    args = ap.parse_args(argv)
    if args.quick:
        args.easy, args.hard, args.frames, args.seeds, args.whole_body = "14_24", None, 10, [0], ""
    if not (args.fps > 0 and np.isfinite(args.fps)):
        raise SystemExit(f"--fps must be > 0, got {args.fps}")
    return args


def main() -> None:
    args = parse_args()
    if args.merge:
        merge([Path(d) for d in args.merge.split(",")], args)
        return
    from envs.capture import CaptureStudio, StudioConfig
    from servo.human.common.depth import DepthBackground
    from servo.human.constrained.constrained_tracker import ConstrainedConfig
    from servo.human.constrained.pose_prior import negative_ranges

    mocap = required_data(args.mocap, "cmu_mocap")
    available = sorted(p.stem for p in mocap.glob("*.amc"))
    whole_body = [c for c in args.whole_body.split(",") if c]
    span = at_rate(0, args.frames, args.fps)[1]  # a stretch's frames at 20 fps
    given = args.easy is not None or args.hard is not None
    if given:
        sets = {"easy": args.easy or "", "hard": args.hard or ""}
        sets = {k: v.split(",") for k, v in sets.items() if v}
        clips = [segment(c)[0] for names in sets.values() for c in names]
    else:
        clips = [c for c in args.candidates.split(",") if c] or [
            c for c in available if c not in whole_body
        ]
    clip_paths(mocap, clips + whole_body)
    config = ConstrainedConfig(
        joint_prior=args.joint_prior,
        svm_rounds=args.svm_rounds,
        rosen_steps=args.rosen_steps,
        svm_gate=args.svm_gate,
    )
    views = args.views.split(",")
    args.out.mkdir(parents=True, exist_ok=True)
    studio = CaptureStudio()
    model = studio.body_model()
    ranges = negative_ranges(
        [studio.model.joint(n).range for n in model.joint_names], args.negative_hinges
    )
    library = pose_library(mocap, model, studio, args.mirror)
    studio.close()
    if not given:
        lengths = {c: len(library[c]) for c in dict.fromkeys(clips)}
        candidates = candidate_stretches(lengths, span)
    else:
        candidates = [c for names in sets.values() for c in names]
    studio = CaptureStudio(StudioConfig(seed=0))  # the sets measured once, whatever --seeds
    backgrounds = {n: DepthBackground(studio.empty_depth(n)) for n in views}
    measures = {
        seq: measure(
            studio, model, sequence_poses(mocap, studio, seq, args.frames, args.fps),
            views, backgrounds, args.fps,
        )
        for seq in candidates + whole_body
    }  # fmt: skip
    studio.close()
    if given:
        sets = {**sets, "whole-body": whole_body} if whole_body else sets
    else:
        sets = measured_sets(measures, candidates, whole_body, args.slow, args.occluded)
    write_sequences(args.out / "sequences.csv", measures, sets, measured=not given)
    sequences = [c for names in sets.values() for c in names]
    with (args.out / "frames.csv").open("w", newline="") as fh:
        log = RowLog(fh)
        rows, write = log.rows, log.write
        for seed in args.seeds:
            svms = train_svms(library, sequences, span, model, ranges, args.C, args.sigma, seed)
            for set_name, names in sets.items():
                for clip in names:  # a studio per clip: its noise does not depend on the order
                    studio = CaptureStudio(StudioConfig(seed=seed))
                    backgrounds = {n: DepthBackground(studio.empty_depth(n)) for n in views}
                    q = sequence_poses(mocap, studio, clip, args.frames, args.fps)
                    track_clip(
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
    write_summary(rows, measures, sets, args, measured=not given)
    plot(rows, sets, args.out)


def write_sequences(path: Path, measures: dict, sets: dict, measured: bool) -> None:
    """sequences.csv: each tracked sequence's set, frames, speed and self-occlusion, and
    whether the sets were measured or given."""
    import csv

    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["set", "clip", "frames", "speed_mps", "limb_hidden_pct", "sets"])
        for set_name, names in sets.items():
            for c in names:
                m = measures[c]
                w.writerow([set_name, c, m["frames"], f"{m['speed']:.4f}", f"{m['hidden']:.2f}",
                            "measured" if measured else "given"])  # fmt: skip


def merge(run_dirs: list[Path], args) -> None:
    """One summary of runs made apart with the same settings but --seeds (one process a
    core): their frames.csv rows together in args.out, the sets of the first's
    sequences.csv (measured sets sorted again by args' --slow and --occluded: every
    candidate was tracked), summary.md and the figures."""
    rows = [r for d in run_dirs for r in read_rows(d / "frames.csv", ("set", "clip", "tracker"))]
    sequences = read_rows(run_dirs[0] / "sequences.csv", ("set", "clip", "sets"))
    sets: dict[str, list[str]] = {}
    for s in sequences:
        sets.setdefault(s["set"], []).append(s["clip"])
    measures = {
        s["clip"]: {
            "speed": s["speed_mps"],
            "hidden": s["limb_hidden_pct"],
            "frames": int(s["frames"]),
        }
        for s in sequences
    }
    measured = sequences[0]["sets"] == "measured"
    if measured:  # every candidate was tracked: sorted again by this --slow and --occluded
        sorted_ = [c for k, v in sets.items() if k != "whole-body" for c in v]
        sets = measured_sets(
            measures, sorted_, sets.get("whole-body", []), args.slow, args.occluded
        )
    set_of = {c: k for k, v in sets.items() for c in v}
    strays = sorted({r["clip"] for r in rows} - set(set_of))
    if strays:
        raise SystemExit(f"sequences {strays} are not in {run_dirs[0] / 'sequences.csv'}")
    for r in rows:
        r["set"], r["seed"] = set_of[r["clip"]], int(r["seed"])
    args.out.mkdir(parents=True, exist_ok=True)
    write_sequences(args.out / "sequences.csv", measures, sets, measured)
    write_rows(args.out / "frames.csv", rows)
    write_summary(rows, measures, sets, args, measured=measured)
    plot(rows, sets, args.out)


def write_summary(rows, measures, sets, args, measured: bool = False) -> None:
    """summary.md of a run's rows; measures: sequence -> {"speed" [m/s], "hidden" [%],
    "frames"} (measure()); measured: the sets were sorted by SETS_RULE (else given)."""
    from servo.human.constrained.constrained_tracker import ConstrainedConfig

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
        "# Constraint-based upper-body tracking [002]: T1 against T2",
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
        "Sets "
        + (
            "measured (seed 0's noise): " + SETS_RULE.format(slow=args.slow, occluded=args.occluded)
            if measured
            else "given"
        )
        + ".",
        "",
        "| set | " + " | ".join(TRACKERS) + " |",
        "|---|" + "---|" * len(TRACKERS),
    ]
    for set_name in sets:
        cells = [cell([r for r in rows if r["set"] == set_name and r["tracker"] == t])
                 for t in TRACKERS]  # fmt: skip
        lines.append(f"| {set_name} | " + " | ".join(cells) + " |")
    margins = []
    for set_name in sets:
        t1 = share([r for r in rows if r["set"] == set_name and r["tracker"] == "T1"])
        gains = [share([r for r in rows if r["set"] == set_name and r["tracker"] == t]) - t1
                 for t in TRACKERS[1:]]  # fmt: skip
        margins.append(f"{set_name} " + " / ".join(f"{g:+.1f}" for g in gains))
    lines += ["", "T2's margin over T1 [points] (clip / stretch left out): "
              + "; ".join(margins) + "."]  # fmt: skip
    lines += ["", "| set | clip | speed [m/s] | limb hidden [% of frames] | frames | " +
        " | ".join(f"{t} correct, mean error" for t in TRACKERS) + " |",
        "|---|---|---|---|---|" + "---|" * len(TRACKERS)]  # fmt: skip
    for set_name, names in sets.items():
        for clip in names:
            cells = []
            for t in TRACKERS:
                sel = [r for r in rows if r["clip"] == clip and r["tracker"] == t]
                cells.append(f"{cell(sel)}, {np.mean([r['mean_err_mm'] for r in sel]):.0f} mm")
            m = measures[clip]
            lines.append(
                f"| {set_name} | {clip} | {m['speed']:.2f} | {m['hidden']:.0f} | "
                f"{m['frames']:.0f} | " + " | ".join(cells) + " |"
            )
    paper = [r for r in rows if r["set"] in ("easy", "hard")]  # [002]'s S1 and S2
    lines += ["", "Frames by self-occlusion (a limb hidden at the true pose, each seed's "
              "noise; the easy and hard sets', then each set's but the whole-body one):",
              "", "| frames | share | " + " | ".join(TRACKERS) + " |",
              "|---|---|" + "---|" * len(TRACKERS)]  # fmt: skip
    groups = [("", paper)] + [(f"{name}: ", [r for r in rows if r["set"] == name])
                              for name in sets if name != "whole-body"]  # fmt: skip
    for prefix, group in groups:  # all of them, then each set (share: within the set)
        t1 = [r for r in group if r["tracker"] == "T1"]
        if not t1:
            continue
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
    report(args.out, "summary.md", "\n".join(lines))


def plot(rows, sets, out: Path) -> None:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5, 3))
    width = 0.8 / len(TRACKERS)
    for k, t in enumerate(TRACKERS):
        vals = [100 * np.mean([r["correct"] for r in rows if r["set"] == s and r["tracker"] == t])
                for s in sets]  # fmt: skip
        ax.bar(np.arange(len(sets)) + (k - 1) * width, vals, width, label=t)
    ax.set_xticks(range(len(sets)), list(sets))
    ax.set_ylabel("frames correctly tracked [%]")
    ax.legend(fontsize=7)
    save_figure(fig, out / "correct.png", dpi=110)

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
    save_figure(fig, out / "decision.png", dpi=110)


if __name__ == "__main__":
    main()
