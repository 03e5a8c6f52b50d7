"""Hierarchical articulated tracking with the acquired 9-part model [000 §4.2], [000 Fig. 8].

    python -m experiments.articulated_tracking --out runs/articulated_tracking
        [--model runs/kinematics/model.npz] [--clips 35_01,14_24] [--frames 60]
        [--transition 30] [--fps 20] [--radius 3.0] [--mocap DIR]

The capture studio (8 views, 320x240) plays each clip on the simulated
person. As in [000], the person starts in the pose the model was
acquired in (the rest pose, time t0), then moves into the clip's first pose
over ``--transition`` frames (a smooth blend) and plays the clip.
servo.human.HierarchicalSfsTracker follows every frame from t0 on
silhouettes by background subtraction: the torso by temporal SFS, then each
limb's two joints together. Two models:

- "acquired": the model assembled by ``experiments.kinematics`` from
  the joints' acquisitions one at a time (its ``model.npz``);
- "known joints": the same rest-pose CSPs labelled by the body model's
  capsules, with the studio's own joint centres and hinge axes — the
  tracking's own share of the error.

Judged against the studio's joint centres (the 8 joints of the model:
shoulders, elbows, hips, knees): the mean error per frame (MPJPE, mm), per
joint the share of frames within 10 cm and the longest run beyond it; the
elbow and knee angles against the clip's, and the shoulder and hip
rotations (the upper part's turn relative to the torso since t0, thorax
for the arms, pelvis for the legs) as rotation vectors against the true
ones — the analogue of [000 Fig. 8] (left arm, right leg); seconds per
frame of every stage. Evaluated over the clip's frames (after the
transition); the transition's frames are tracked but reported apart.

Writes frames.csv (row by row as frames finish), summary.md, fig8.png.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from envs.human_library import known_joints_model, transition
from experiments.common import (
    RowLog,
    clip_paths,
    experiment_parser,
    longest_run,
    pyplot,
    report,
    required_data,
    save_figure,
    summary_text,
)
from experiments.common.cli import add_clip_options

ARM_PARENT, LEG_PARENT = "thorax", "root"


def true_joints(body, q: np.ndarray) -> np.ndarray:
    from servo.human.sfs.articulated_model import JOINT_BODY, JOINTS

    pos, _ = body.forward(q)
    return np.array([pos[body.body(JOINT_BODY[j])] for j in JOINTS])


def true_rotations(body, q0: np.ndarray, q: np.ndarray) -> dict:
    """The true values of the tracked rotations: per limb the upper part's turn relative to
    its parent since t0 (rotation vector in the world frame at t0) and the hinge's angle."""
    from servo.geometry.se3 import so3_log
    from servo.human.sfs.articulated_model import HINGE_JOINT, JOINT_BODY, LIMBS

    _, R0 = body.forward(q0)
    _, R1 = body.forward(q)
    out = {}
    for j_prox, j_hinge, _, _ in LIMBS:
        b = body.body(JOINT_BODY[j_prox])
        p = body.body(ARM_PARENT if "shoulder" in j_prox else LEG_PARENT)
        turn_parent = R1[p] @ R0[p].T
        turn_limb = R1[b] @ R0[b].T
        out[j_prox] = so3_log(turn_parent.T @ turn_limb)
        h = body.joint_qadr[body.joint(HINGE_JOINT[j_hinge])]
        out[j_hinge] = float(q[h] - q0[h])
    return out


def track(clip_path: Path, model_kind: str, model_path: Path | None, args, out_csv) -> dict:
    from envs.capture import CaptureStudio, StudioConfig
    from envs.motion import load_clip
    from servo.human.common import BackgroundModel
    from servo.human.sfs import HierarchicalConfig, HierarchicalSfsTracker
    from servo.human.sfs.articulated_model import JOINTS, LIMBS, ArticulatedModel

    studio = CaptureStudio(StudioConfig(radius_m=args.radius, seed=args.seed))
    clip = load_clip(clip_path, studio.physics, fps=args.fps).centred()
    body = studio.body_model()
    q0 = studio.model.qpos0.copy()
    q_clip = clip.qpos[: args.frames]
    q_all = np.vstack([transition(q0, q_clip[0], args.transition), q_clip])
    empty = studio.empty_views()
    names = sorted(studio.camera_names)
    backgrounds = {n: BackgroundModel(empty[n]) for n in names}
    if model_kind == "acquired":
        model = ArticulatedModel.load(model_path)
    else:
        model = known_joints_model(studio, backgrounds)
    tracker = HierarchicalSfsTracker(
        model, backgrounds, config=HierarchicalConfig(smoothness=args.smoothness)
    )
    rows = []
    for k in range(1, len(q_all)):
        studio.set_pose(q_all[k])
        frames = studio.frames(t=k / args.fps)
        t = time.perf_counter()
        pose = tracker.update(frames)
        t_total = time.perf_counter() - t
        err = np.linalg.norm(pose.joint_positions - true_joints(body, q_all[k]), axis=1)
        truth = true_rotations(body, q0, q_all[k])
        x = pose.joint_angles
        row = {
            "clip": clip.name,
            "model": model_kind,
            "frame": k,
            "phase": "transition" if k < args.transition else "clip",
            "mpjpe_mm": round(1000 * float(err.mean()), 2),
            "status": pose.status.value,
            **{f"err_{j}_mm": round(1000 * float(e), 2) for j, e in zip(JOINTS, err, strict=True)},
        }
        for i, (j_prox, j_hinge, _, _) in enumerate(LIMBS):
            for a, (est, true) in enumerate(zip(x[6 + 3 * i : 9 + 3 * i], truth[j_prox],
                                               strict=True)):  # fmt: skip
                row[f"{j_prox}_{'xyz'[a]}_est"], row[f"{j_prox}_{'xyz'[a]}_true"] = est, true
            row[f"{j_hinge}_est"], row[f"{j_hinge}_true"] = x[18 + i], truth[j_hinge]
        row |= {
            "track_s": round(t_total, 3),
            "visibility_s": round(tracker.last_stats["visibility_s"], 3),
            "torso_s": round(tracker.last_stats["torso_s"], 3),
            "limbs_s": round(tracker.last_stats["limbs_s"], 3),
            "outside_share": round(tracker.last_stats["outside_share"], 4),
            "views_used": tracker.last_stats["views_used"],
        }
        rows.append(row)
        out_csv(row)
    studio.close()
    clip_rows = [r for r in rows if r["phase"] == "clip"]
    print(f"{clip.name} {model_kind}: MPJPE {np.mean([r['mpjpe_mm'] for r in clip_rows]):.1f} mm",
          flush=True)  # fmt: skip
    return {"clip": clip.name, "model": model_kind, "rows": rows}


def summarise(runs: list[dict]) -> list[dict]:
    from servo.human.sfs.articulated_model import JOINTS, LIMBS

    out = []
    for run in runs:
        rows = [r for r in run["rows"] if r["phase"] == "clip"]
        trans = [r for r in run["rows"] if r["phase"] == "transition"]
        e = np.array([[r[f"err_{j}_mm"] for j in JOINTS] for r in rows])
        within = (e <= 100).mean(axis=0)
        runs_beyond = [longest_run(e[:, i] > 100) for i in range(len(JOINTS))]
        worst = int(np.argmin(within))
        hinge_err = [np.degrees(np.mean([abs(r[f"{j}_est"] - r[f"{j}_true"]) for r in rows]))
                     for _, j, _, _ in LIMBS]  # fmt: skip
        prox_err = []
        for j, *_ in LIMBS:
            d = [np.linalg.norm([r[f"{j}_{a}_est"] - r[f"{j}_{a}_true"] for a in "xyz"])
                 for r in rows]  # fmt: skip
            prox_err.append(np.degrees(np.mean(d)))
        out.append(
            {
                "clip": run["clip"],
                "model": run["model"],
                "frames": len(rows),
                "MPJPE mean / p95 [mm]": f"{e.mean():.1f} / "
                f"{np.percentile(e.mean(axis=1), 95):.1f}",
                "worst joint within 10 cm": f"{JOINTS[worst]} {100 * within[worst]:.0f} %",
                "longest run beyond 10 cm": max(runs_beyond),
                "shoulder/hip rotation error [deg] (l/r sh, l/r hip)": " / ".join(
                    f"{v:.1f}" for v in prox_err
                ),  # fmt: skip
                "elbow/knee angle error [deg]": " / ".join(f"{v:.1f}" for v in hinge_err),
                "transition MPJPE [mm]": round(float(np.mean([r["mpjpe_mm"] for r in trans])), 1)
                if trans
                else "-",  # fmt: skip
                "s/frame (torso / limbs)": f"{np.mean([r['track_s'] for r in rows]):.2f} "
                f"({np.mean([r['torso_s'] for r in rows]):.2f} / "
                f"{np.mean([r['limbs_s'] for r in rows]):.2f})",
                "LOST frames": sum(r["status"] == "lost" for r in rows),
            }
        )
    return out


def plot(runs: list[dict], out: Path) -> None:
    """[000 Fig. 8] analogue: left arm and right leg joint angles, estimated and true, per run."""
    plt = pyplot()

    series = [("lshoulder_x", "l. shoulder x"), ("lshoulder_y", "l. shoulder y"),
              ("lshoulder_z", "l. shoulder z"), ("lelbow", "l. elbow"),
              ("rhip_x", "r. hip x"), ("rhip_y", "r. hip y"), ("rhip_z", "r. hip z"),
              ("rknee", "r. knee")]  # fmt: skip
    fig, axes = plt.subplots(len(runs), len(series), figsize=(2.4 * len(series), 2.2 * len(runs)),
                             squeeze=False)  # fmt: skip
    for row_axes, run in zip(axes, runs, strict=True):
        frames = [r["frame"] for r in run["rows"]]
        for ax, (key, label) in zip(row_axes, series, strict=True):
            ax.plot(frames, np.degrees([r[f"{key}_true"] for r in run["rows"]]), "k-", lw=1.2,
                    label="true")  # fmt: skip
            ax.plot(frames, np.degrees([r[f"{key}_est"] for r in run["rows"]]), "r--", lw=1.0,
                    label="estimated")  # fmt: skip
            ax.set_title(f"{run['clip']} ({run['model']}): {label}", fontsize=7)
            ax.tick_params(labelsize=6)
        row_axes[0].set_ylabel("deg", fontsize=7)
    axes[0, 0].legend(fontsize=6)
    save_figure(fig, out / "fig8.png", dpi=100)


def main() -> None:
    ap = experiment_parser(
        "articulated_tracking", __doc__, "the known-joints model on 14_24, 2 + 3 frames",
        seed_help="the studio's pixel noise",
    )  # fmt: skip
    ap.add_argument("--model", type=Path, default=Path("runs/kinematics/model.npz"))
    ap.add_argument("--models", default="acquired,known joints")
    add_clip_options(ap, "35_01,14_24", 60, "frames of each clip after the transition")
    ap.add_argument("--transition", type=int, default=30)
    ap.add_argument("--smoothness", type=float, default=1.0, help="HierarchicalConfig.smoothness")
    ap.add_argument("--radius", type=float, default=3.0, help="the camera ring's radius [m]")
    args = ap.parse_args()
    if args.quick:
        args.models, args.clips, args.frames, args.transition = "known joints", "14_24", 3, 2
    args.mocap = required_data(args.mocap, "cmu_mocap")
    paths = clip_paths(args.mocap, [c for c in args.clips.split(",") if c])
    kinds = [m for m in args.models.split(",") if m]
    bad = [m for m in kinds if m not in ("acquired", "known joints")]
    if bad:
        raise SystemExit(f"unknown models {bad}; known: acquired, known joints")
    if "acquired" in kinds and not args.model.is_file():
        raise SystemExit(f"{args.model} not found: run python -m experiments.kinematics first "
                         "(or --models 'known joints')")  # fmt: skip
    args.out.mkdir(parents=True, exist_ok=True)
    runs = []
    with (args.out / "frames.csv").open("w", newline="") as fh:
        log = RowLog(fh)  # a killed run keeps every finished frame
        for path in paths:
            for kind in kinds:
                runs.append(track(path, kind, args.model, args, log.write))
    setting = (
        f"{args.fps:g} fps, camera ring radius {args.radius:g} m; from the rest pose (t0), "
        f"{args.transition} frames of transition, "
        f"then up to {args.frames} frames of the clip (judged); 8 joints"
    )
    title = "Hierarchical articulated tracking with the 9-part model (8 views, 320x240)"
    report(args.out, "summary.md", summary_text(title, summarise(runs), setting))
    plot(runs, args.out)


if __name__ == "__main__":
    main()
