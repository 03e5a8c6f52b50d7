"""All human trackers of the project (papers 000-003) on the same sequences.

    python -m experiments.human_comparison --out runs/human_comparison
        [--clips 14_24,charleston1,path/to/clip.amc] [--start 0] [--frames 40] [--fps 20]
        [--svm-clips 02_01,07_01,...] [--seed 0]
        [--trackers "002 T1,003 APF + local memorisation"] [--apf-prediction 0.5]
        [--apf-samples previous|template]
        [--mocap DIR]

The capture studio (8 views 320x240, 3 m ring) plays each clip at --fps, frames
--start .. --start + --frames (a clip shorter than that is an error), the person moved
on the floor so that the root's path over that stretch is centred in the studio; a clip
is a name in --mocap or a path to any CMU-skeleton ``.amc`` file. Every tracker sees the
same frames, through the HumanTracker protocol, with the input its paper uses:

- 000 hierarchical SFS: colour views (background subtraction, CSPs); the
  model is the rest pose's CSPs jointed by the body model ("known joints",
  envs.human_library.known_joints_model) and, as in [000], the person
  starts in that pose and moves into the clip's first pose over 30 frames
  (tracked, not scored);
- 001 silhouette XOR + motion field: colour views, from the clip's first pose;
- 002 T1 and T2 (valid-pose SVM trained on the --svm-clips, less the clip scored):
  one stereo head (cam0's depth), from the clip's first pose;
- 003 APF + local memorisation: the visual hull carved at 1 cm from the
  subtracted silhouettes, its template the first frame's hull; "+ fill term"
  with the fill term beyond [003 eqs. 4–6] (ApfConfig.fill_weight = 2,
  servo.human.apf).

Scored from the stretch's second frame on.

Each tracker reports its own joints; they share the shoulders and elbows,
on which all are judged (MPJPE over those 4, "lost": a frame with one of
them beyond 10 cm); also each tracker's MPJPE over its own joints and its
seconds per frame (update() alone: segmentation, carving and fitting; the
rendering excluded). Writes frames.csv (appended as frames finish) and
summary.md.
"""

from __future__ import annotations

import time

import numpy as np

from envs.human_library import known_joints_model, pose_library, transition
from experiments.common import RowLog, clip_paths, experiment_parser, report, required_data
from experiments.common.cli import add_clip_options
from experiments.common.valid_pose import train_svms

COMMON = ("lhumerus", "lradius", "rhumerus", "rradius")  # shoulders and elbows
TRACKERS = ("000 hierarchical SFS", "001 XOR + motion field", "002 T1", "002 T2",
            "003 APF + local memorisation",
            "003 APF + local memorisation + fill term")  # fmt: skip
LEAD_IN = 30  # [000]'s frames from the model's pose into the clip
# The valid-pose SVM's training clips (T2), named: the shared clips but the balances
SVM_CLIPS = ("02_01", "07_01", "08_01", "09_01", "14_24", "16_35", "35_01", "backflip",
             "charleston1", "lambada", "pirouette")  # fmt: skip


def build(name: str, studio, model, q0, views: dict, svm, args):
    """The tracker ``name`` and the body names of the joints it reports."""
    from envs.capture import JOINT_BODIES
    from servo.human.apf import ApfConfig
    from servo.human.apf.volume_tracker import VolumeApfTracker
    from servo.human.common import BackgroundModel, VoxelGrid
    from servo.human.common.depth import DepthBackground
    from servo.human.constrained.constrained_tracker import ConstrainedBodyTracker
    from servo.human.constrained.limb_icp import LANDMARKS
    from servo.human.xor import MotionFieldConfig, SilhouetteXorTracker

    backgrounds = {n: BackgroundModel(v) for n, v in views.items()}
    if name.startswith("000"):
        from servo.human.sfs import HierarchicalSfsTracker
        from servo.human.sfs.articulated_model import JOINT_BODY, JOINTS

        return HierarchicalSfsTracker(known_joints_model(studio, backgrounds), backgrounds), [
            JOINT_BODY[j] for j in JOINTS
        ]
    if name.startswith("001"):
        tracker = SilhouetteXorTracker(model, backgrounds, q0, motion_field=MotionFieldConfig())
        return tracker, list(JOINT_BODIES)
    if name.startswith("002"):
        depth = {"cam0": DepthBackground(studio.empty_depth("cam0"))}
        return ConstrainedBodyTracker(model, q0, svm if name.endswith("T2") else None,
                                      depth), list(LANDMARKS)  # fmt: skip
    grid = VoxelGrid.cube((-1.1, -1.1, 0.0), (1.1, 1.1, 2.2), 220)  # 1 cm voxels
    tracker = VolumeApfTracker(
        model, q0, grid, backgrounds, landmark_bodies=JOINT_BODIES,
        prediction=args.apf_prediction, samples_from=args.apf_samples,
        config=ApfConfig(fill_weight=2.0 if name.endswith("fill term") else 0.0),
    )  # fmt: skip
    return tracker, list(JOINT_BODIES)


def run_clip(path, args, svm, write) -> None:
    from envs.capture import CaptureStudio, StudioConfig
    from envs.motion import load_clip

    studio = CaptureStudio(StudioConfig(seed=args.seed))
    model = studio.body_model()
    clip = path.stem
    played = load_clip(path, studio.physics, fps=args.fps)
    q = played.stretch(args.start, args.frames + 1).centred().qpos
    views = studio.empty_views()
    lead = transition(studio.model.qpos0.copy(), q[0], LEAD_IN)
    trackers = {n: build(n, studio, model, q[0], views, svm, args) for n in args.trackers}
    ids = {n: [model.body(b) for b in bodies] for n, (_, bodies) in trackers.items()}
    for k in range(len(lead) if TRACKERS[0] in trackers else 0):  # [000]'s lead-in
        studio.set_pose(lead[k])
        trackers[TRACKERS[0]][0].update(studio.frames(t=k / args.fps))
    for k in range(len(q)):
        studio.set_pose(q[k])
        t = (LEAD_IN + k) / args.fps
        frames = studio.frames(t=t)
        if k == 0:  # the clip's first pose: 000's lead-in ends there, 003 takes its template
            for name in {TRACKERS[0], *TRACKERS[-2:]} & set(trackers):
                trackers[name][0].update(frames)
            continue
        depth = studio.frames(t=t, cameras=("cam0",), depth=True)
        pos, _ = model.forward(q[k])
        for name, (tracker, bodies) in trackers.items():
            t0 = time.perf_counter()
            pose = tracker.update(depth if name.startswith("002") else frames)
            seconds = time.perf_counter() - t0
            err = np.linalg.norm(pose.joint_positions - pos[ids[name]], axis=1)
            common = err[[bodies.index(b) for b in COMMON]]
            write({
                "clip": clip, "tracker": name, "frame": k,
                "common_mpjpe_mm": 1000 * float(common.mean()),
                "common_max_mm": 1000 * float(common.max()),
                "own_mpjpe_mm": 1000 * float(err.mean()), "own_joints": len(bodies),
                "status": pose.status.value, "seconds": seconds,
            })  # fmt: skip
    studio.close()


def svms_for(clips: list[str], args) -> dict:
    """Paper 002's T2 SVM for each clip: the --svm-clips' poses but the clip's own, and
    random negatives (the pose library read once for all clips)."""
    from envs.capture import CaptureStudio

    studio = CaptureStudio()
    model = studio.body_model()
    ranges = np.array([studio.model.joint(n).range for n in model.joint_names])
    training = clip_paths(args.mocap, args.svm_clips.split(","))
    library = pose_library(args.mocap, model, studio, clips=training)
    studio.close()
    svms = train_svms(library, clips, args.frames, model, ranges, 100.0, 2.0, args.seed, False)
    return {clip: clip_left_out for clip, (clip_left_out, _) in svms.items()}


def main() -> None:
    ap = experiment_parser(
        "human_comparison", __doc__, "clip 14_24, 3 frames, trackers 001 and 002 T1",
        seed_help="the studio's pixel and depth noise, the SVM's negatives, APF's particles",
    )  # fmt: skip
    add_clip_options(ap, "14_24,charleston1", 40)
    ap.add_argument("--start", type=int, default=0, help="the stretch's first frame at --fps")
    ap.add_argument("--svm-clips", default=",".join(SVM_CLIPS),
                    help="002 T2's SVM's training clips (names or .amc paths)")  # fmt: skip
    ap.add_argument("--trackers", default=",".join(TRACKERS), help="of: " + ", ".join(TRACKERS))
    ap.add_argument(
        "--apf-prediction",
        type=float,
        default=0.5,
        help="VolumeApfTracker's constant-velocity share for the search's start",
    )
    ap.add_argument(
        "--apf-samples",
        choices=("previous", "template"),
        default="previous",
        help="VolumeApfTracker's sample model: the last frame's hull or the first",
    )
    args = ap.parse_args()
    if args.quick:
        args.clips, args.frames, args.trackers = "14_24", 3, ",".join(TRACKERS[1:3])
    args.trackers = args.trackers.split(",")
    unknown = [t for t in args.trackers if t not in TRACKERS]
    if unknown:
        raise SystemExit(f"unknown trackers {unknown}; known: {', '.join(TRACKERS)}")
    if args.start < 0 or args.frames < 1:
        raise SystemExit(f"--start must be >= 0 and --frames >= 1, got {args.start}, {args.frames}")
    args.mocap = required_data(args.mocap, "cmu_mocap")
    paths = clip_paths(args.mocap, args.clips.split(","))
    clips = [p.stem for p in paths]
    args.out.mkdir(parents=True, exist_ok=True)
    with (args.out / "frames.csv").open("w", newline="") as fh:
        log = RowLog(fh)
        svms = svms_for(clips, args) if TRACKERS[3] in args.trackers else {}
        for path in paths:
            run_clip(path, args, svms.get(path.stem), log.write)
    rows = log.rows
    lines = [
        "# Human trackers of papers 000-003 on the same sequences",
        "",
        f"8 views 320x240, {args.fps:g} fps, frames {args.start}..{args.start + args.frames} "
        f"of each clip (scored from the second), seed {args.seed}, "
        + (
            f"002 T2's SVM trained on {args.svm_clips.replace(',', ', ')} (less the clip scored), "
            if TRACKERS[3] in args.trackers
            else ""
        )
        + f"APF prediction {args.apf_prediction:g}, APF samples from the {args.apf_samples} "
        "frame's hull; "
        "judged on the shoulders and elbows (all trackers report them); lost: one of them "
        "beyond 10 cm; s/frame: update() alone, rendering excluded.",
        "",
        "| clip | tracker | MPJPE shoulders+elbows [mm] | frames lost | MPJPE own joints [mm] "
        "(joints) | status LOST | median s/frame |",
        "|---|---|---|---|---|---|---|",
    ]
    for clip in clips:
        for name in args.trackers:
            sel = [r for r in rows if r["clip"] == clip and r["tracker"] == name]
            lost = sum(r["common_max_mm"] > 100.0 for r in sel)
            lines.append(
                f"| {clip} | {name} | {np.mean([r['common_mpjpe_mm'] for r in sel]):.0f} | "
                f"{lost} of {len(sel)} | {np.mean([r['own_mpjpe_mm'] for r in sel]):.0f} "
                f"({sel[0]['own_joints']}) | {sum(r['status'] == 'lost' for r in sel)} | "
                f"{np.median([r['seconds'] for r in sel]):.3f} |"
            )
    lines.append("")
    report(args.out, "summary.md", "\n".join(lines))


if __name__ == "__main__":
    main()
