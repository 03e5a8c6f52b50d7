"""Articulated tracking through visual hulls: APF against APF with local memorisation
([003 §IV], [003 Figs. 5–11] analogue) on fast motion clips.

    python -m experiments.apf_tracking --out runs/apf_tracking
        [--clips charleston1,pirouette,backflip] [--frames 0] [--fps 20]
        [--voxel 0.01] [--silhouettes subtracted|exact] [--seed 0]
        [--velocity-spread 0.5] [--fixed-root] [--fill-weight 2] [--sigma-root 0.06]
        [--methods "true segment motions;apf"] [--mocap DIR]
    python -m experiments.apf_tracking --merge runs/a,runs/b --out runs/apf_tracking

The capture studio (envs/capture.py, 8 views, 320x240) plays each clip;
every frame's visual hull is carved (10 mm voxels, as in the paper) from
background-subtracted silhouettes (or the renderer's exact ones) once, and
each method tracks the same hull sequence from the clip's first frame (the
template: its hull's mesh segmented into 15 parts, servo.human.VolumeApfTracker):

* ``true segment motions``: the previous frame's labelled model moved by each
  segment's true rigid motion (fitted to its bodies' frames in the studio) —
  what a perfect tracker of this model scores, the ceiling of the measures;
* ``no motion``: the previous frame's labelled model left where it was — the
  paper's first comparison, the mismatch between consecutive hulls;
* ``apf``: Deutscher and Reid's annealed particle filter, M = 10, N = 300;
* ``apf + local memorisation``: the paper's variant [003 §IV-D];
* ``apf + local memorisation + fill term``: the same with the fill term beyond
  [003 eqs. 4–6] (servo.human.apf, ApfConfig.fill_weight = ``--fill-weight``): the
  share of the hull's 4 cm cells the samples leave empty, added to every
  segment's Diff, so that a limb held inside the body no longer scores as
  well as one in its place;
* ``apf + local memorisation, template samples``: the same with the first
  frame's labelled hull as the sample model throughout (no relabelling).

The three former filters take their sample model from the previous frame's hull,
labelled by the surface moved by the estimate and refined to the
silhouettes [003 §V], [003 eq. 8], as the paper does.

Per frame: the mismatch of every segment, Diff(X_χ(i), Z) of [003 eq. 4] over all
the model's labelled voxels moved by the estimate against the new hull; its
mean (SDiff, [003 eq. 5]); the share of the model inside the hull (1 − Diff of the
whole model, the paper's "cover about 93 %"); the share of the hull's voxels
the moved model's volume covers (each voxel sampled at 2 x 2 x 2 points:
servo.human.volume_tracker.moved_volume_points); MPJPE against the studio's 15 joint positions; the
filter's seconds. Writes frames.csv (one row per frame, appended as it
goes), summary.md, segment_mismatch.png (mean Diff per segment and method,
[003 Fig. 5] analogue) and limb_mismatch.png (Diff against frame for head, left
hand, right foot and right calf, [003 Figs. 8–11] analogue).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from experiments.common import (
    RowLog,
    clip_paths,
    experiment_parser,
    markdown_grid,
    markdown_table,
    pyplot,
    report,
    required_data,
    save_figure,
    write_rows,
)
from experiments.common import read_rows as read_log
from experiments.common.cli import add_clip_options

ORACLE = "true segment motions"
METHODS = (
    ORACLE,
    "no motion",
    "apf",
    "apf + local memorisation",
    "apf + local memorisation + fill term",
    "apf + local memorisation, template samples",
)
FIGURE_SEGMENTS = ("head", "lhand", "rfoot", "rcalf")  # [003 Figs. 8–11]


def clip_hulls(path: Path, n_frames: int, fps: float, voxel_m: float, source: str):
    """The clip's hulls, the studio's joint positions and the start pose, frame by frame."""
    from envs.capture import CaptureStudio
    from envs.motion import load_clip
    from servo.human.common import BackgroundModel, VoxelGrid, carve

    studio = CaptureStudio()
    clip = load_clip(path, studio.physics, fps=fps).centred()
    q_all = clip.qpos if n_frames <= 0 else clip.qpos[: n_frames + 1]
    names = sorted(studio.camera_names)
    cams = [studio.camera(n) for n in names]
    poses = [studio.T_world_cam(n) for n in names]
    empty = studio.empty_views()
    backgrounds = {n: BackgroundModel(empty[n]) for n in names}
    n = int(round(2.2 / voxel_m))
    grid = VoxelGrid.cube((-1.1, -1.1, 0.0), (1.1, 1.1, 2.2), n - n % 4)
    hulls, views, truth, seconds, motions = [], [], [], [], []
    model = studio.body_model()
    for k in range(len(q_all)):
        studio.set_pose(q_all[k])
        if source == "exact":
            sils = [studio.silhouette(c) for c in names]
        else:
            frames = studio.frames(t=k / fps)
            sils = [backgrounds[c].segment(frames[c].image) for c in names]
        hull = carve(grid, sils, cams, poses)
        hulls.append(hull)
        views.append((sils, cams, poses))
        seconds.append(hull.seconds)
        truth.append(studio.joint_positions())
        motions.append(segment_motions(model, q_all[0], q_all[k]))
    studio.close()
    carve_s = float(np.median(seconds))
    return clip.name, model, q_all[0], grid, hulls, views, truth, motions, carve_s


def segment_motions(model, q0, q) -> tuple[np.ndarray, np.ndarray]:
    """Each segment's rigid motion from pose q0 to q: R (S, 3, 3), p (S, 3) [m], the
    least-squares fit to the frames (origin and 10 cm along each axis) of its bodies."""
    from servo.geometry.se3 import fit_rigid
    from servo.human.apf.twist_skeleton import SEGMENT_BODIES

    (pos0, rot0), (pos, rot) = model.forward(q0), model.forward(q)

    def frames(P, Rb, bodies):
        ids = [model.body(b) for b in bodies]
        axes = 0.1 * Rb[ids].transpose(0, 2, 1)  # (B, 3 axes, 3)
        return np.concatenate([P[ids][:, None], P[ids][:, None] + axes], axis=1).reshape(-1, 3)

    fits = [fit_rigid(frames(pos0, rot0, b), frames(pos, rot, b)) for b in SEGMENT_BODIES]
    return np.array([f[0] for f in fits]), np.array([f[1] for f in fits])


def track(
    method: str, model, q0, grid, hulls, views, truth, motions, seed: int, write_row,
    velocity_spread: float = 0.5, rebase_root: bool = True, fill_weight: float = 2.0,
    sigma_root_rad: float = 0.06,
) -> None:  # fmt: skip
    from envs.capture import JOINT_BODIES
    from servo.human.apf import ApfConfig
    from servo.human.apf.surface_refine import RefineConfig
    from servo.human.apf.volume_tracker import VolumeApfTracker

    config = ApfConfig(
        local_memorisation="local memorisation" in method, seed=seed,
        velocity_spread=velocity_spread, sigma_root_rad=sigma_root_rad,
        fill_weight=fill_weight if method.endswith("fill term") else 0.0,
    )  # fmt: skip
    samples_from = "template" if method.endswith("template samples") else "previous"
    tracker = VolumeApfTracker(
        model, q0, grid, config=config, landmark_bodies=JOINT_BODIES,
        samples_from=samples_from, refine=RefineConfig(), rebase_root=rebase_root,
    )  # fmt: skip
    if samples_from == "template" or method == "no motion":  # nothing to refine for
        views = [None] * len(views)
    tracker.update_hull(hulls[0])
    names = tracker.skeleton.segment_names
    for k in range(1, len(hulls)):
        t = time.perf_counter()
        if method == ORACLE:  # no state, no joints of its own: no MPJPE
            tracker.follow_motion(hulls[k], *motions[k], views[k])
            err = np.full(len(truth[k]), np.nan)
        else:
            if method == "no motion":
                pose = tracker.follow(hulls[k], tracker.chi, views[k])
            else:
                pose = tracker.update_hull(hulls[k], views[k])
            err = np.linalg.norm(pose.joint_positions - truth[k], axis=1)
        seconds = time.perf_counter() - t
        stats = tracker.last_stats
        write_row({
            "method": method,
            "frame": k,
            "mpjpe_mm": 1000 * float(err.mean()),
            "sdiff": stats["sdiff"],
            "model_inside_hull": stats["model_inside_hull"],
            "hull_covered": stats["hull_covered"],
            "seconds": seconds,
            "filter_s": stats.get("filter_s", 0.0),
            "refine_s": stats.get("refine_s", 0.0),
            **{f"diff_{n}": float(d) for n, d in zip(names, stats["segment_diff"], strict=True)},
            **{f"err_{j}_mm": 1000 * float(e) for j, e in zip(JOINT_BODIES, err, strict=True)},
        })  # fmt: skip


def summarise(rows: list[dict]) -> list[dict]:
    out = []
    for key in sorted(
        {(r["clip"], r["method"]) for r in rows}, key=lambda k: (k[0], METHODS.index(k[1]))
    ):
        sel = [r for r in rows if (r["clip"], r["method"]) == key]
        keys = [k for k in sel[0] if k.startswith("diff_")]
        per_segment = np.nanmean(np.array([[r[k] for k in keys] for r in sel]), axis=0)
        worst = int(np.nanargmax(per_segment))
        out.append({
            "clip": key[0],
            "method": key[1],
            "frames": len(sel),
            "SDiff_mean_%": round(100 * float(np.nanmean(per_segment)), 1),
            "worst_segment": f"{keys[worst][5:]} {100 * per_segment[worst]:.0f} %",
            "model_inside_hull_%": round(100 * np.mean([r["model_inside_hull"] for r in sel]), 1),
            "hull_covered_%": round(100 * float(np.mean([r["hull_covered"] for r in sel])), 1),
            "MPJPE_mm": round(float(np.mean([r["mpjpe_mm"] for r in sel])), 1),
            "filter_s_per_frame": round(float(np.median([r["filter_s"] for r in sel])), 2),
            "refine_s_per_frame": round(float(np.median([r["refine_s"] for r in sel])), 2),
        })  # fmt: skip
    return out


def per_segment_table(rows: list[dict]) -> tuple[list[str], list[list[str]]]:
    segs = [k[5:] for k in rows[0] if k.startswith("diff_")]
    header = ["clip", "method", *segs]
    body = []
    for key in sorted(
        {(r["clip"], r["method"]) for r in rows}, key=lambda k: (k[0], METHODS.index(k[1]))
    ):
        sel = [r for r in rows if (r["clip"], r["method"]) == key]
        body.append(
            [*key, *[f"{100 * np.nanmean([r[f'diff_{s}'] for r in sel]):.0f}" for s in segs]]
        )
    return header, body


def plot(rows: list[dict], out: Path) -> None:
    plt = pyplot()

    segs = [k[5:] for k in rows[0] if k.startswith("diff_")]
    clips = sorted({r["clip"] for r in rows})
    fig, axes = plt.subplots(len(clips), 1, figsize=(9, 2.8 * len(clips)), squeeze=False)
    width = 0.8 / len(METHODS)
    for ax, clip in zip(axes[:, 0], clips, strict=True):
        for m, method in enumerate(METHODS):
            sel = [r for r in rows if r["clip"] == clip and r["method"] == method]
            if sel:
                mean = [100 * np.nanmean([r[f"diff_{s}"] for r in sel]) for s in segs]
                offset = (m - (len(METHODS) - 1) / 2) * width
                ax.bar(np.arange(len(segs)) + offset, mean, width, label=method)
        ax.set_xticks(range(len(segs)), segs, fontsize=7, rotation=30)
        ax.set_ylabel("mismatch Diff [%]")
        ax.set_title(clip, fontsize=9)
        ax.legend(fontsize=7)
    save_figure(fig, out / "segment_mismatch.png", dpi=110)
    fig, axes = plt.subplots(len(FIGURE_SEGMENTS), len(clips), figsize=(3.6 * len(clips), 8),
                             squeeze=False, sharey=True)  # fmt: skip
    for c, clip in enumerate(clips):
        for i, seg in enumerate(FIGURE_SEGMENTS):
            ax = axes[i, c]
            for method in METHODS:
                sel = [r for r in rows if r["clip"] == clip and r["method"] == method]
                ax.plot([r["frame"] for r in sel], [100 * r[f"diff_{seg}"] for r in sel],
                        label=method, lw=1)  # fmt: skip
            ax.set_title(f"{clip}: {seg}", fontsize=8)
            if c == 0:
                ax.set_ylabel("Diff [%]")
    axes[0, 0].legend(fontsize=6)
    for ax in axes[-1]:
        ax.set_xlabel("frame")
    save_figure(fig, out / "limb_mismatch.png", dpi=110)


def main() -> None:
    ap = experiment_parser(
        "apf_tracking", __doc__, "charleston1, 2 frames, 2 cm voxels, the oracle and apf",
        seed_help="the filter's particles",
    )  # fmt: skip
    add_clip_options(ap, "charleston1,pirouette,backflip", 0, "frames after the first; 0: all")
    ap.add_argument("--voxel", type=float, default=0.01, help="voxel size [m]")
    ap.add_argument("--silhouettes", choices=("subtracted", "exact"), default="subtracted")
    ap.add_argument(
        "--velocity-spread", type=float, default=0.5,
        help="ApfConfig.velocity_spread: the search widened by this share of the last change",
    )  # fmt: skip
    ap.add_argument(
        "--fixed-root", action="store_true",
        help="the global rotation as angles about fixed world axes (no rebasing of the root)",
    )  # fmt: skip
    ap.add_argument(
        "--fill-weight", type=float, default=2.0,
        help="ApfConfig.fill_weight of the fill-term method (the paper's likelihood: 0)",
    )  # fmt: skip
    ap.add_argument(
        "--sigma-root", type=float, default=0.06,
        help="ApfConfig.sigma_root_rad: the first layer's std of the body's turn [rad]",
    )  # fmt: skip
    ap.add_argument(
        "--methods",
        default=";".join(METHODS),
        help="semicolon-separated (a name holds a comma), of: " + "; ".join(METHODS),
    )
    ap.add_argument(
        "--merge", default="",
        help="comma-separated run folders: summarise their frames.csv together into --out "
        "(no tracking)",
    )  # fmt: skip
    args = ap.parse_args()
    if args.merge:
        merge([Path(d) for d in args.merge.split(",")], args.out)
        return
    if args.quick:
        args.clips, args.frames, args.voxel, args.methods = "charleston1", 2, 0.02, "apf"
    mocap = required_data(args.mocap, "cmu_mocap")
    methods = [m.strip() for m in args.methods.split(";")]
    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        raise SystemExit(f"unknown methods {unknown}; known: {'; '.join(METHODS)}")
    args.out.mkdir(parents=True, exist_ok=True)
    csv_path = args.out / "frames.csv"
    carve_s = {}
    with csv_path.open("w", newline="") as fh:
        log = RowLog(fh)
        rows = log.rows
        for path in clip_paths(mocap, args.clips.split(",")):  # names, or .amc paths
            clip, model, q0, grid, hulls, views, truth, motions, carve_s[path.stem] = clip_hulls(
                path, args.frames, args.fps, args.voxel, args.silhouettes
            )
            for method in methods:

                def write(row, clip=clip):
                    log.write({"clip": clip, **row})

                track(
                    method, model, q0, grid, hulls, views, truth, motions, args.seed, write,
                    args.velocity_spread, not args.fixed_root, args.fill_weight,
                    args.sigma_root,
                )  # fmt: skip
                done = [r for r in rows if r["clip"] == clip and r["method"] == method]
                sd = 100 * np.mean([r["sdiff"] for r in done])
                mp = np.mean([r["mpjpe_mm"] for r in done])
                print(f"{clip} {method}: SDiff {sd:.1f} %, MPJPE {mp:.1f} mm", flush=True)
    setting = (
        f"{args.silhouettes} silhouettes, 8 views 320x240, {args.fps:g} fps, "
        f"{1000 * args.voxel:g} mm voxels, M = 10 layers, N = 300 particles, seed {args.seed}, "
        f"velocity spread {args.velocity_spread:g}, root std {args.sigma_root:g} rad, "
        f"fill weight {args.fill_weight:g} (the fill-term method's), "
        f"{'fixed world-axis root angles' if args.fixed_root else 'root rebased each frame'}; "
        f"carving {1000 * float(np.median(list(carve_s.values()))):.0f} ms per frame."
    )
    write_outputs(rows, args.out, setting)


def read_rows(path: Path) -> list[dict]:
    """The rows of a run's frames.csv, numbers as floats (clip and method as text)."""
    return read_log(path, ("clip", "method"))


def merge(run_dirs: list[Path], out: Path) -> None:
    """One summary of runs made apart (e.g. one process a core, each with its --clips):
    their frames.csv rows together in out/frames.csv, summary.md and the figures."""
    rows = [r for d in run_dirs for r in read_rows(d / "frames.csv")]
    if not rows:
        raise SystemExit(f"no rows in {', '.join(map(str, run_dirs))}")
    out.mkdir(parents=True, exist_ok=True)
    write_rows(out / "frames.csv", rows)
    heads = [(d / "summary.md").read_text().splitlines()[2:3] for d in run_dirs]
    setting = "merged from " + "; ".join(
        f"{d} ({h[0] if h else 'no summary'})" for d, h in zip(run_dirs, heads, strict=True)
    )
    write_outputs(rows, out, setting)


def write_outputs(rows: list[dict], out: Path, setting: str) -> None:
    summary = summarise(rows)
    header, table = per_segment_table(rows)
    lines = [
        "# APF and APF with local memorisation on visual hulls [003]",
        "",
        setting,
        "",
        *markdown_table(summary),
        "",
        "Mean mismatch Diff(X_χ(i), Z) per segment [%]:",
        "",
        *markdown_grid([header, *table]),
        "",
    ]
    report(out, "summary.md", "\n".join(lines))
    plot(rows, out)


if __name__ == "__main__":
    main()
