"""Silhouettes and the visual hull in the capture studio and on real multi-view video.

    python -m experiments.visual_hull --out runs/visual_hull [--frames 8]
        [--clip AMC] [--real DIR]

Studio (envs/capture.py): the person walks (or plays --clip); for camera
counts 2-12 at 320x240 and for image sizes 160x120-640x480 at 8 views, on
--frames frames spread over the part of the clip where the person is within
0.5 m of the centre of the capture volume: silhouettes by background subtraction
(servo.human.BackgroundModel trained on 5 noisy views of the empty studio)
against the segmentation renders (IoU), and voxel carving (servo.human.carve)
at 64^3 and 128^3 over a 2.2 m cube, from the true and from the subtracted
silhouettes: recall (share of the voxels inside the body that survive) and
excess (hull volume over body volume); the three pixel tests at 8 views.
Timings per frame of every stage, one process.

Real data (when --real exists): 4 calibrated cameras of a person seated on
a chair (multiview_uu); the background model from 40 frames of each
camera's empty scene (the largest blob kept: ceiling lights flicker, someone
passes at a border), frame 0 segmented and compared with the data's own
silhouette masks (IoU), then undistorted and carved (2 cm voxels) into a
picture.

Writes summary.md, studio.csv, hull_vs_views.png, real_hull.png (if real).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from experiments.common import (
    experiment_parser,
    markdown_grid,
    optional_data,
    pyplot,
    report,
    save_figure,
    write_csv,
)

CONFIGS = [(n, 320, 240) for n in (2, 4, 6, 8, 12)] + [(8, 160, 120), (8, 640, 480)]
"""(views, width, height) of the studio set-ups compared."""


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / union) if union else 1.0


def _poses(studio, clip_path: Path | None, n_frames: int) -> list[np.ndarray]:
    from envs.motion import load_clip

    if clip_path is not None:
        if not clip_path.is_file():
            raise SystemExit(f"no clip '{clip_path}' (an .amc file)")
        clip = load_clip(clip_path, studio.physics, fps=20).centred()
        # the frames with the person inside the capture volume (within 0.5 m of its centre)
        near = np.flatnonzero(np.linalg.norm(clip.qpos[:, :2], axis=1) < 0.5)
        if len(near) == 0:
            raise SystemExit(f"{clip_path.name}: the person never comes within 0.5 m of the centre")
        idx = near[np.linspace(0, len(near) - 1, n_frames).round().astype(int)]
        return [clip.qpos[i] for i in idx]
    # no clip: the rest pose turned about the vertical
    poses = []
    for k in range(n_frames):
        q = studio.model.qpos0.copy()
        a = 2 * np.pi * k / n_frames
        q[3:7] = (np.cos(a / 2), 0.0, 0.0, np.sin(a / 2))
        poses.append(q)
    return poses


def studio_rows(clip: Path | None, n_frames: int, configs=CONFIGS, seed: int = 0) -> list[dict]:
    from envs.capture import CaptureStudio, StudioConfig
    from servo.human.common import BackgroundModel, VoxelGrid, carve

    grids = {n: VoxelGrid.cube((-1.1, -1.1, 0.0), (1.1, 1.1, 2.2), n) for n in (64, 128)}
    rows = []
    for n_cams, w, h in configs:
        studio = CaptureStudio(StudioConfig(n_cameras=n_cams, width=w, height=h, seed=seed))
        names = studio.camera_names
        empty = studio.empty_views()
        t = time.perf_counter()
        models = {n: BackgroundModel(empty[n]) for n in names}
        t_train = (time.perf_counter() - t) / len(names)
        acc: dict[str, list] = {}
        for q in _poses(studio, clip, n_frames):
            studio.set_pose(q)
            t = time.perf_counter()
            images = [studio.render(n) for n in names]
            acc.setdefault("render_ms_per_view", []).append(
                1000 * (time.perf_counter() - t) / len(names)
            )
            truth_sil = [studio.silhouette(n) for n in names]
            t = time.perf_counter()
            sub_sil = [models[n].segment(img) for n, img in zip(names, images, strict=True)]
            acc.setdefault("subtract_ms_per_view", []).append(
                1000 * (time.perf_counter() - t) / len(names)
            )
            acc.setdefault("silhouette_iou", []).append(
                np.mean([_iou(a, b) for a, b in zip(sub_sil, truth_sil, strict=True)])
            )
            cams = [studio.camera(n) for n in names]
            poses = [studio.T_world_cam(n) for n in names]
            for n, grid in grids.items():
                truth = studio.inside_body(grid.centres())
                tests = ("centre", "dilate", "corners") if (n_cams, w) == (8, 320) else ("centre",)
                for test in tests:
                    for source, sils in (("true", truth_sil), ("subtracted", sub_sil)):
                        if source == "subtracted" and test != "centre":
                            continue
                        hull = carve(grid, sils, cams, poses, test=test)
                        m = hull.mask().ravel()
                        key = f"{n}^3 {test} {source}"
                        acc.setdefault(f"{key} recall", []).append((m & truth).sum() / truth.sum())
                        acc.setdefault(f"{key} excess", []).append(m.sum() / truth.sum())
                        acc.setdefault(f"{key} ms", []).append(1000 * hull.seconds)
        studio.close()
        row = {"views": n_cams, "image": f"{w}x{h}", "bg_train_ms_per_view": 1000 * t_train}
        for k, v in acc.items():
            row[k] = float(np.min(v)) if k.endswith("recall") else float(np.mean(v))
        rows.append(row)
        print(row["views"], row["image"], round(row["64^3 centre true recall"], 4),
              round(row["64^3 centre true excess"], 2), round(row["silhouette_iou"], 3),
              flush=True)  # fmt: skip
    return rows


def _read_calibration(path: Path):
    import cv2

    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    K = fs.getNode("CameraMatrix").mat().astype(float)
    dist = fs.getNode("DistortionCoeffs").mat().astype(float).ravel()
    R, _ = cv2.Rodrigues(fs.getNode("Rotation").mat())
    t = fs.getNode("Translation").mat().ravel() / 1000.0  # mm -> m
    fs.release()
    T_cam_world = np.eye(4)
    T_cam_world[:3, :3], T_cam_world[:3, 3] = R, t
    return K, dist, np.linalg.inv(T_cam_world)


def _frames(path: Path, n: int) -> np.ndarray:
    import cv2

    cap = cv2.VideoCapture(str(path))
    frames = []
    while len(frames) < n:
        ok, f = cap.read()
        if not ok:
            break
        frames.append(cv2.cvtColor(f, cv2.COLOR_BGR2RGB))
    cap.release()
    if not frames:
        raise RuntimeError(f"could not read frames from {path}")
    return np.stack(frames)


def real_data(root: Path, out: Path) -> dict:
    import cv2

    from servo.geometry.camera import CameraModel
    from servo.human.common import BackgroundConfig, BackgroundModel, VoxelGrid, carve

    ious, sils, cams, poses, times = [], [], [], [], []
    config = BackgroundConfig(
        k_sigma=3.0, min_difference=25.0, morphology_px=5, min_blob_px=400, largest_only=True
    )
    for k in range(1, 5):
        d = root / f"cam{k}"
        K, dist, T_world_cam = _read_calibration(d / "config.xml")
        model = BackgroundModel(_frames(d / "background.avi", 40), config)
        frame = _frames(d / "video.avi", 1)[0]
        t = time.perf_counter()
        sil = model.segment(frame)
        times.append(1000 * (time.perf_counter() - t))
        hand = cv2.imread(str(next(d.glob("bgmask_opening_contouring_*.jpg"))), 0) > 127
        ious.append(_iou(sil, hand))
        h, w = sil.shape
        und = cv2.undistort(sil.astype(np.uint8) * 255, K, dist) > 127
        sils.append(und)
        cams.append(CameraModel(K, w, h))
        poses.append(T_world_cam)
    grid = VoxelGrid.cube((-1.0, -0.5, -2.0), (2.0, 2.5, 0.1), 150)
    hull = carve(grid, sils, cams, poses, test="centre")
    P = hull.points()
    plt = pyplot()

    fig = plt.figure(figsize=(5, 6))
    ax = fig.add_subplot(projection="3d")
    if len(P):
        ax.scatter(P[:, 0], P[:, 1], -P[:, 2], s=1, c=-P[:, 2], cmap="viridis")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("height [m]")
    ax.set_title("visual hull, 4 real views (multiview_uu, frame 0)", fontsize=9)
    save_figure(fig, out / "real_hull.png", dpi=110)
    extent = np.ptp(P, axis=0) if len(P) else np.zeros(3)
    return {
        "silhouette_iou_per_camera": [round(v, 3) for v in ious],
        "subtract_ms_per_view": round(float(np.mean(times)), 2),
        "hull_voxels": len(P),
        "hull_volume_m3": round(hull.volume_m3, 4),
        "hull_extent_m": [round(float(v), 2) for v in extent],
        "carve_ms": round(1000 * hull.seconds, 1),
        "voxel_m": round(float(grid.voxel_size_m[0]), 4),
    }


def plot(rows: list[dict], out: Path) -> None:
    plt = pyplot()

    ring = [r for r in rows if r["image"] == "320x240"]
    views = [r["views"] for r in ring]
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4))
    for n, style in ((64, "o-"), (128, "s--")):
        for source in ("true", "subtracted"):
            key = f"{n}^3 centre {source}"
            axes[0].plot(views, [r[f"{key} recall"] for r in ring], style, label=f"{key}")
            axes[1].plot(views, [r[f"{key} excess"] for r in ring], style, label=f"{key}")
    axes[0].set_ylabel("recall (worst frame)")
    axes[1].set_ylabel("hull volume / body volume")
    for ax in axes:
        ax.set_xlabel("views (320x240)")
    axes[1].legend(fontsize=7)
    save_figure(fig, out / "hull_vs_views.png", dpi=110)


def main() -> None:
    ap = experiment_parser(
        "visual_hull", __doc__, "8 views at 320x240 only, 1 frame, no real data",
        seed_help="the studio's pixel noise",
    )  # fmt: skip
    ap.add_argument("--frames", type=int, default=8)
    ap.add_argument("--clip", type=Path, default=None, help="default: cmu_mocap/35_01.amc")
    ap.add_argument("--real", type=Path, default=None, help="default: multiview_uu")
    args = ap.parse_args()
    if args.clip is not None and not args.clip.is_file():
        ap.error(f"argument --clip: no clip '{args.clip}' (an .amc file)")
    args.out.mkdir(parents=True, exist_ok=True)
    clip = optional_data(args.clip, "cmu_mocap", "35_01.amc")
    real = None if args.quick else optional_data(args.real, "multiview_uu")
    configs = [(8, 320, 240)] if args.quick else CONFIGS
    if args.quick:
        args.frames = 1
    rows = studio_rows(clip, args.frames, configs, args.seed)
    write_csv(args.out / "studio.csv", rows, list(dict.fromkeys(k for r in rows for k in r)))
    plot(rows, args.out)
    cols = ["views", "image", "silhouette_iou", "64^3 centre true recall",
            "64^3 centre true excess", "64^3 centre subtracted recall",
            "64^3 centre subtracted excess", "128^3 centre true recall", "128^3 centre true excess",
            "64^3 centre true ms", "128^3 centre true ms", "render_ms_per_view",
            "subtract_ms_per_view"]  # fmt: skip
    md = [
        "# Silhouettes and visual hull",
        "",
        f"clip: {clip.name if clip else 'rest pose, turning'}; {args.frames} frames; recall: "
        "worst frame; the rest: mean over frames",
        "",
        *markdown_grid(
            [
                cols,
                *[[f"{r[c]:.4g}" if isinstance(r[c], float) else r[c] for c in cols] for r in rows],
            ]
        ),
    ]
    eight = next(r for r in rows if r["views"] == 8 and r["image"] == "320x240")
    md += ["", "Pixel tests at 8 views, 320x240 (true silhouettes):", ""]
    md += ["| test | grid | recall | excess | ms |", "|---|---|---|---|---|"]
    for test in ("centre", "dilate", "corners"):
        for n in (64, 128):
            k = f"{n}^3 {test} true"
            md.append(f"| {test} | {n}^3 | {eight[k + ' recall']:.4f} | "
                      f"{eight[k + ' excess']:.2f} | {eight[k + ' ms']:.1f} |")  # fmt: skip
    if real is not None:
        figures = real_data(real, args.out)
        md += ["", "Real data (multiview_uu, frame 0, 4 views):", "", "```", str(figures), "```"]
    else:
        md += ["", f"Real data skipped: {args.real or 'multiview_uu'} is not present."]
    report(args.out, "summary.md", "\n".join(md) + "\n")


if __name__ == "__main__":
    main()
