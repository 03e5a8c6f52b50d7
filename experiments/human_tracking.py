"""Multi-view human tracking by silhouette XOR fitting [001 §6] on real motion clips.

    python -m experiments.human_tracking --out runs/human_tracking
        [--clips 35_01,14_24] [--frames 60] [--fps 20] [--mocap DIR]
        [--no-motion-field]

The capture studio (envs/capture.py, 8 views, 320x240) plays each clip on
the simulated person; servo.human.SilhouetteXorTracker follows it from the
clip's first frame (the known initial pose of [001]), on silhouettes
from background subtraction ("subtracted") and, to separate the silhouettes'
share of the error from the fitting's, on the renderer's exact silhouettes
("exact"); on the subtracted silhouettes also with the corrective motion
field of [001 §9] after each fit ("xor + motion field"), and the
luminance PSNR of [001 §10] for both (the model at the estimated pose
textured from the other views, against each segmented input view, over the
two silhouettes' union). Judged against the studio's joint positions: MPJPE per frame
(15 joints), per joint the share of frames within 10 cm and the longest run
of frames beyond it, the mean absolute error of every fitted joint angle
(and the worst joint), the error of four joint angles against frame (the
analogue of [000 Fig. 8]), and the time per frame of every stage.

Writes frames.csv, summary.md, mpjpe.png, joint_angles.png (four joints against
frame) and joint_angle_errors.png (every fitted joint against frame).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from experiments.common import (
    clip_paths,
    experiment_parser,
    longest_run,
    pyplot,
    report,
    required_data,
    save_figure,
    summary_text,
    write_csv,
)
from experiments.common.cli import add_clip_options

ANGLES = ("lfemurrx", "ltibiarx", "rhumerusrx", "rradiusrx")  # hip, knee, shoulder, elbow


def frame_psnr(model, q, cameras, poses, images, silhouettes) -> float:
    """Mean over the views of the luminance PSNR [dB] of the model at pose q, textured from
    the other views' images (leave one view out), against the segmented input view, over
    the union of the model's and the input's silhouettes ([001 §10]'s measure)."""
    from servo.human.common.model_render import cast_views, psnr, render_textured

    geometry = cast_views(model, q, cameras, poses)
    rendered, _ = render_textured(
        model, q, cameras, poses, q, images, geometry=geometry, geometry_source=geometry,
        leave_view_out=True,
    )  # fmt: skip
    values = []
    for ren, img, sil, geo in zip(rendered, images, silhouettes, geometry, strict=True):
        region = sil | geo.mask
        if region.any():  # views without the person (nor the model) have nothing to compare
            values.append(psnr(ren, np.asarray(img) * sil[..., None], region))
    return float(np.mean(values)) if values else float("nan")


def track_clip(
    path: Path, n_frames: int, fps: float, source: str, motion_field: bool, seed: int = 0
) -> dict:
    from envs.capture import JOINT_BODIES, CaptureStudio, StudioConfig
    from envs.motion import load_clip
    from servo.human.common import BackgroundModel
    from servo.human.xor import MotionFieldConfig, SilhouetteXorTracker

    studio = CaptureStudio(StudioConfig(seed=seed))
    clip = load_clip(path, studio.physics, fps=fps).centred()
    q_all = clip.qpos[: n_frames + 1]
    model = studio.body_model()
    empty = studio.empty_views()
    backgrounds = {n: BackgroundModel(empty[n]) for n in studio.camera_names}
    studio.set_pose(q_all[0])
    tracker = SilhouetteXorTracker(
        model, backgrounds, q_all[0], motion_field=MotionFieldConfig() if motion_field else None
    )
    method = "xor + motion field" if motion_field else "xor"
    names = sorted(studio.camera_names)
    angle_adr = [model.joint_qadr[model.joint(n)] for n in ANGLES]
    from servo.human.xor.xor_fit import LEVELS

    fitted = [n for level in LEVELS for group in level for n in group if n != "root"]
    fitted_adr = [model.joint_qadr[model.joint(n)] for n in fitted]
    rows = []
    for k in range(1, len(q_all)):
        studio.set_pose(q_all[k])
        t = time.perf_counter()
        frames = studio.frames(t=k / fps)
        t_render = time.perf_counter() - t
        tracker.prepare(frames)
        t = time.perf_counter()
        if source == "exact":
            sils = [studio.silhouette(n) for n in names]
        else:
            sils = [backgrounds[n].segment(frames[n].image) for n in names]
        t_sil = time.perf_counter() - t if source != "exact" else 0.0
        images = [frames[n].image for n in names]
        t = time.perf_counter()
        pose = tracker.update_silhouettes(sils, images)
        t_track = time.perf_counter() - t
        t_fit = tracker.last_stats["seconds"]
        mf = tracker.last_stats.get("motion_field", {})
        cams = [frames[n].camera for n in names]
        poses = [frames[n].T_base_cam for n in names]
        psnr_db = frame_psnr(model, tracker.q, cams, poses, images, sils)
        truth = studio.joint_positions()
        err = np.linalg.norm(pose.joint_positions - truth, axis=1)
        angle_err = np.degrees(tracker.q[angle_adr] - q_all[k][angle_adr])
        all_err = np.abs(np.degrees(tracker.q[fitted_adr] - q_all[k][fitted_adr]))
        rows.append(
            {
                "clip": clip.name,
                "source": source,
                "method": method,
                "frame": k,
                "mpjpe_mm": 1000 * float(err.mean()),
                "status": pose.status.value,
                **{f"err_{j}_mm": 1000 * float(e) for j, e in zip(JOINT_BODIES, err, strict=True)},
                **{f"angle_err_{a}_deg": float(v) for a, v in zip(ANGLES, angle_err, strict=True)},
                **{f"abs_err_{a}_deg": float(v) for a, v in zip(fitted, all_err, strict=True)},
                "render_s": t_render,
                "silhouette_s": t_sil,
                "fit_s": t_fit,
                "motion_field_s": mf.get("seconds", 0.0),
                "track_s": t_track,
                "mf_vertices_with_flow": mf.get("with_flow", 0),
                "psnr_db": psnr_db,
                "xor_share": tracker.last_stats["xor_share"],
            }
        )
    studio.close()
    mpjpe = np.mean([r["mpjpe_mm"] for r in rows])
    print(clip.name, source, method, f"MPJPE {mpjpe:.1f} mm", flush=True)
    return {"clip": clip.name, "source": source, "method": method, "rows": rows}


def summarise(runs: list[dict]) -> list[dict]:
    from envs.capture import JOINT_BODIES

    out = []
    for run in runs:
        rows = run["rows"]
        mp = np.array([r["mpjpe_mm"] for r in rows])
        per = np.array([[r[f"err_{j}_mm"] for j in JOINT_BODIES] for r in rows])
        within = (per <= 100).mean(axis=0)
        longest = [longest_run(per[:, j] > 100) for j in range(per.shape[1])]
        angle_keys = [k for k in rows[0] if k.startswith("abs_err_")]
        angles = np.array([[r[k] for k in angle_keys] for r in rows]).mean(axis=0)
        out.append(
            {
                "clip": run["clip"],
                "silhouettes": run["source"],
                "method": run["method"],
                "frames": len(rows),
                "MPJPE_mm": round(float(mp.mean()), 1),
                "MPJPE_p95_mm": round(float(np.percentile(mp, 95)), 1),
                "worst_joint_within_10cm": f"{JOINT_BODIES[int(np.argmin(within))]} "
                f"{100 * within.min():.0f} %",
                "longest_run_beyond_10cm": max(longest),
                "joint_angle_error_deg_mean": round(float(angles.mean()), 1),
                "worst_joint_angle": f"{angle_keys[int(np.argmax(angles))][8:-4]} "
                f"{angles.max():.1f} deg",
                "PSNR_dB": round(float(np.mean([r["psnr_db"] for r in rows])), 2),
                "fit_s_per_frame": round(float(np.mean([r["fit_s"] for r in rows])), 2),
                "motion_field_s_per_frame": round(
                    float(np.mean([r["motion_field_s"] for r in rows])), 2
                ),
                "silhouette_ms_per_frame": round(
                    1000 * float(np.mean([r["silhouette_s"] for r in rows])), 1
                ),
                "render_ms_per_frame": round(
                    1000 * float(np.mean([r["render_s"] for r in rows])), 1
                ),
            }
        )
    return out


def plot(runs: list[dict], out: Path) -> None:
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(7, 3.2))
    for run in runs:
        rows = run["rows"]
        ax.plot([r["frame"] for r in rows], [r["mpjpe_mm"] for r in rows],
                label=f"{run['clip']} ({run['source']}, {run['method']})")  # fmt: skip
    ax.axhline(40, color="grey", lw=0.8)
    ax.set_xlabel("frame")
    ax.set_ylabel("MPJPE [mm]")
    ax.legend(fontsize=7)
    save_figure(fig, out / "mpjpe.png", dpi=110)
    subtracted = [r for r in runs if r["source"] == "subtracted"]
    if not subtracted:
        return
    fig, axes = plt.subplots(len(subtracted), 1, figsize=(7, 2.6 * len(subtracted)), squeeze=False)
    for ax, run in zip(axes[:, 0], subtracted, strict=True):
        rows = run["rows"]
        for a in ANGLES:
            ax.plot([r["frame"] for r in rows], [r[f"angle_err_{a}_deg"] for r in rows], label=a)
        ax.set_title(
            f"{run['clip']}, {run['method']}: joint angle error (estimate - truth)", fontsize=9
        )
        ax.set_ylabel("[deg]")
        ax.legend(fontsize=7, ncol=4)
    axes[-1, 0].set_xlabel("frame")
    save_figure(fig, out / "joint_angles.png", dpi=110)
    # every fitted joint against frame: |estimate - truth| as an image per run
    keys = [k for k in subtracted[0]["rows"][0] if k.startswith("abs_err_")]
    fig, axes = plt.subplots(1, len(subtracted), figsize=(3.4 * len(subtracted), 7.5),
                             squeeze=False, sharey=True)  # fmt: skip
    for ax, run in zip(axes[0], subtracted, strict=True):
        err = np.array([[r[k] for k in keys] for r in run["rows"]]).T  # (joints, frames)
        im = ax.imshow(err, aspect="auto", cmap="magma", vmin=0, vmax=45, interpolation="none")
        ax.set_title(f"{run['clip']}\n{run['method']}", fontsize=8)
        ax.set_xlabel("frame")
    axes[0, 0].set_yticks(range(len(keys)), [k[8:-4] for k in keys], fontsize=6)
    fig.colorbar(im, ax=axes[0].tolist(), label="|joint angle error| [deg]", shrink=0.6)
    fig.savefig(out / "joint_angle_errors.png", dpi=110)
    plt.close(fig)


def main() -> None:
    ap = experiment_parser(
        "human_tracking", __doc__, "clip 14_24, 2 frames", seed_help="the studio's pixel noise"
    )
    add_clip_options(ap, "35_01,14_24", 60)
    ap.add_argument("--no-motion-field", action="store_true", help="silhouette fitting only")
    args = ap.parse_args()
    if args.quick:
        args.clips, args.frames = "14_24", 2
    args.mocap = required_data(args.mocap, "cmu_mocap")
    args.out.mkdir(parents=True, exist_ok=True)
    runs = []
    variants = [("subtracted", False), ("subtracted", True), ("exact", False)]
    if args.no_motion_field:
        variants = [v for v in variants if not v[1]]
    for path in clip_paths(args.mocap, [c for c in args.clips.split(",") if c]):
        for source, mf in variants:
            runs.append(track_clip(path, args.frames, args.fps, source, mf, args.seed))
    write_csv(args.out / "frames.csv", [r for run in runs for r in run["rows"]])
    setting = (
        f"{args.fps:g} fps, up to {args.frames} frames per clip, started from the clip's "
        "first pose; 15 joints"
    )
    title = "Human tracking by silhouette XOR fitting (8 views, 320x240)"
    report(args.out, "summary.md", summary_text(title, summarise(runs), setting))
    plot(runs, args.out)


if __name__ == "__main__":
    main()
