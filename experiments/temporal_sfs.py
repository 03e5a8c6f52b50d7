"""Temporal SFS on a person standing on a turntable [000 §2.3], [000 Figs. 2–3].

    python -m experiments.temporal_sfs --out runs/temporal_sfs [--frames 12] [--step-deg 10]

The capture studio's person stands still (the rest pose, arms out) while
the floor turns --step-deg degrees about the vertical per frame — a rigid
body. Per frame: silhouettes (the renderer's), the visual hull (64^3) for
visibility, coloured surface points; per consecutive pair the rigid motion
by servo.human.align_rigid, chained from frame 0. Judged against the true
turn: the error of each pair's rotation [deg] and of the body's centre
[mm], and the drift of the chained motion. Then the refined hull from all
frames' silhouettes moved into frame 0 (servo.human.refined_hull) against
the single-frame hull: recall of the body's voxels and excess volume.

Writes summary.md and csps.png (unaligned and aligned CSPs, [000 Fig. 2 b-c]).
"""

from __future__ import annotations

import math
import time

import numpy as np

from experiments.common import experiment_parser, pyplot, save_figure


def _turned(q0: np.ndarray, yaw: float) -> np.ndarray:
    q = q0.copy()
    w = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])  # about world z
    a0, a1, a2, a3 = w
    b0, b1, b2, b3 = q0[3:7]
    q[3:7] = (
        a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
        a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
        a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
        a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
    )
    c, s = math.cos(yaw), math.sin(yaw)
    q[:2] = (c * q0[0] - s * q0[1], s * q0[0] + c * q0[1])  # the root turns with the floor
    return q


def main() -> None:
    from envs.capture import CaptureStudio, StudioConfig
    from servo.geometry.se3 import so3_log
    from servo.human.common import VoxelGrid, carve
    from servo.human.sfs import align_rigid, colored_surface_points, refined_hull
    from servo.human.sfs.csp import CspConfig

    ap = experiment_parser(
        "temporal_sfs", __doc__, "3 frames", seed_help="the studio's pixel noise"
    )
    ap.add_argument("--frames", type=int, default=12)
    ap.add_argument("--step-deg", type=float, default=10.0)
    args = ap.parse_args()
    if args.quick:
        args.frames = 3
    args.out.mkdir(parents=True, exist_ok=True)
    studio = CaptureStudio(StudioConfig(seed=args.seed))
    names = studio.camera_names
    cams = [studio.camera(n) for n in names]
    poses = [studio.T_world_cam(n) for n in names]
    q0 = studio.model.qpos0.copy()
    q0[:2] = (0.0, 0.0)
    grid = VoxelGrid.cube((-1.1, -1.1, 0.0), (1.1, 1.1, 2.2), 64)
    config = CspConfig(boundary_step_px=3, near_m=1.5, far_m=4.6, step_m=0.005)
    frames, t_csp = [], []
    for k in range(args.frames):
        studio.set_pose(_turned(q0, math.radians(args.step_deg * k)))
        images = [studio.render(n) for n in names]
        sils = [studio.silhouette(n) for n in names]
        hull = carve(grid, sils, cams, poses)
        t = time.perf_counter()
        csp = colored_surface_points(images, sils, cams, poses, hull.points(), config)
        t_csp.append(time.perf_counter() - t)
        truth = studio.inside_body(grid.centres())
        frames.append((images, sils, csp, hull, truth))
    studio.set_pose(q0)
    rows, chained, t_align = [], [np.eye(4)], []
    step = math.radians(args.step_deg)
    centre = frames[0][2].points.mean(axis=0)
    for k in range(1, args.frames):
        (im0, s0, c0, _, _), (im1, s1, c1, _, _) = frames[k - 1], frames[k]
        t = time.perf_counter()
        T, info = align_rigid(c0, (im0, s0), c1, (im1, s1), cams, poses)
        t_align.append(time.perf_counter() - t)
        chained.append(T @ chained[-1])
        cs, sn = math.cos(step), math.sin(step)
        R_true = np.array([[cs, -sn, 0.0], [sn, cs, 0.0], [0.0, 0.0, 1.0]])
        rot_err = math.degrees(np.linalg.norm(so3_log(T[:3, :3].T @ R_true)))
        c_true = R_true @ centre  # the turntable turns about the vertical through the origin
        c_est = T[:3, :3] @ centre + T[:3, 3]
        total = math.degrees(np.linalg.norm(so3_log(chained[-1][:3, :3])))
        rows.append((k, rot_err, 1000 * np.linalg.norm(c_est - c_true), total, step * k))
        centre = c_true
    one = frames[0][3]
    refined = refined_hull(grid, [f[1] for f in frames], cams, poses, chained)
    truth0 = frames[0][4]
    stats = {}
    for name, hull in (("one frame (8 views)", one), (f"{args.frames} frames", refined)):
        m = hull.mask().ravel()
        stats[name] = ((m & truth0).sum() / truth0.sum(), m.sum() / truth0.sum())
    md = [
        "# Temporal SFS: a person on a turntable",
        "",
        f"{args.frames} frames, {args.step_deg:g} deg per frame, 8 views 320x240, "
        "exact silhouettes",
        "",
        "| pair | rotation error [deg] | centre error [mm] | chained turn [deg] | true [deg] |",
        "|---|---|---|---|---|",
        *[
            f"| {k - 1}-{k} | {r:.2f} | {c:.1f} | {tot:.1f} | {math.degrees(tr):.1f} |"
            for k, r, c, tot, tr in rows
        ],  # fmt: skip
        "",
        f"CSPs per frame: {np.mean([len(f[2].points) for f in frames]):.0f}, "
        f"{np.mean(t_csp):.2f} s; alignment {np.mean(t_align):.2f} s per pair",
        "",
        "| hull | recall | excess (hull / body) |",
        "|---|---|---|",
        *[f"| {n} | {r:.4f} | {e:.2f} |" for n, (r, e) in stats.items()],
        "",
    ]
    (args.out / "summary.md").write_text("\n".join(md))
    plt = pyplot()

    fig = plt.figure(figsize=(9, 4.5))
    for i, (title, aligned) in enumerate((("unaligned CSPs", False), ("aligned CSPs", True))):
        ax = fig.add_subplot(1, 2, i + 1, projection="3d")
        for k, f in enumerate(frames):
            P = f[2].points
            if aligned:
                Ti = np.linalg.inv(chained[k])
                P = P @ Ti[:3, :3].T + Ti[:3, 3]
            ax.scatter(P[:, 0], P[:, 1], P[:, 2], s=0.5, c=f[2].colours / 255.0)
        ax.set_title(title, fontsize=9)
    save_figure(fig, args.out / "csps.png", dpi=110)
    studio.close()
    print("\n".join(md))


if __name__ == "__main__":
    main()
