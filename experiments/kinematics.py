"""Human body kinematics acquisition by articulated SFS ([000 §3.4]), in the capture studio.

    python -m experiments.kinematics --out runs/kinematics [--frames 8] [--joints lshoulder,...]
        [--seed 0] [--amplitude 0.3] [--hull-resolution 128] [--visibility-tolerance 0.015]

As in the paper, the joints are acquired one at a time: the person stands
in the rest pose and moves one limb about one joint while the rest of the
body stays still — the whole arm about the shoulder (the three shoulder
hinges on sinusoids of 0.3 rad with phases 0, 120 and 240 degrees), the
forearm about the elbow (0 to 1.2 rad), the whole leg about the hip, the
shin about the knee. Per frame: background subtraction, a 128^3 visual hull
for visibility, coloured surface points; then servo.human.articulated_sfs
segments the CSPs into the moving part and the rest, aligns both over the
frames and solves for the joint (elbows and knees are hinges: the joint is
placed along the recovered axis). Judged against the studio's joint
centres (the body origins of humerus, radius, femur and tibia at frame 0):
error [mm], the share of the moving part's true turn its alignments recover,
and the segmentation against the body model's geometry (share of the CSPs
labelled "moving part" that lie on it, share of its CSPs found).

Writes joints.csv (one row per joint as it finishes), acquisitions.npz (the
rest pose's CSPs and every finished acquisition's frame-0 labels, joint and
axis, rewritten as each joint finishes), summary.md, kinematics.png, and —
when all eight joints were acquired — model.npz, the 9-part articulated
model assembled from them (servo.human.assemble_model; [000 §4.1]) for
experiments.articulated_tracking.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from experiments.common import (
    RowLog,
    experiment_parser,
    pyplot,
    report,
    save_figure,
    summary_text,
)
from servo.human.sfs.articulated_model import PARTS

# joint -> (hinges that move, the body whose origin is the joint, hinge joint)
JOINTS = {
    "lshoulder": (("lhumerusrz", "lhumerusry", "lhumerusrx"), "lhumerus", False),
    "lelbow": (("lradiusrx",), "lradius", True),
    "rshoulder": (("rhumerusrz", "rhumerusry", "rhumerusrx"), "rhumerus", False),
    "relbow": (("rradiusrx",), "rradius", True),
    "lhip": (("lfemurrz", "lfemurry", "lfemurrx"), "lfemur", False),
    "lknee": (("ltibiarx",), "ltibia", True),
    "rhip": (("rfemurrz", "rfemurry", "rfemurrx"), "rfemur", False),
    "rknee": (("rtibiarx",), "rtibia", True),
}
AMPLITUDE_RAD, HINGE_RAD = 0.3, 1.2


def exercise(
    q_rest: np.ndarray, adr: list[int], hinge: bool, k: int, n: int,
    amplitude: float = AMPLITUDE_RAD, hinge_rad: float = HINGE_RAD,
) -> np.ndarray:  # fmt: skip
    """The pose of frame k of n: one limb moved, the rest at q_rest."""
    q = q_rest.copy()
    if hinge:
        q[adr[0]] += hinge_rad * k / (n - 1)
    else:
        for i, a in enumerate(adr):
            phase = 2 * np.pi * i / 3
            q[a] += amplitude * (np.sin(2 * np.pi * k / n + phase) - np.sin(phase))
    return q


def _angle(R: np.ndarray) -> float:
    """Rotation angle [rad] of R (3, 3)."""
    return float(np.arccos(np.clip((np.trace(R) - 1) / 2, -1.0, 1.0)))


def on_subtree(model, q: np.ndarray, body: int, points: np.ndarray) -> np.ndarray:
    """(N,) whether each point's nearest capsule belongs to ``body``'s subtree (evaluation)."""
    inside = np.zeros(len(model.body_names), bool)
    inside[body] = True
    for b in range(body + 1, len(model.body_names)):
        inside[b] = inside[model.parent[b]]
    ends, radius = model.capsules_world(q)
    pa, ba = ends[:, 0], ends[:, 1] - ends[:, 0]
    u = np.einsum("pci,ci->pc", points[:, None, :] - pa[None], ba)
    u = np.clip(u / np.maximum((ba**2).sum(1), 1e-12), 0, 1)
    d = np.linalg.norm(points[:, None, :] - (pa[None] + u[..., None] * ba[None]), axis=2)
    return inside[model.capsule_body[np.argmin(d - radius[None], axis=1)]]


def acquire(
    studio, backgrounds, joint: str, n_frames: int, amplitude: float,
    hull_resolution: int = 128, visibility_tolerance_m: float = 0.015,
) -> dict:  # fmt: skip
    from servo.geometry.se3 import so3_log
    from servo.human.common import VoxelGrid, carve
    from servo.human.sfs import colored_surface_points
    from servo.human.sfs.articulated_sfs import PART_A, articulated_sfs

    hinges, body_name, hinge = JOINTS[joint]
    names = studio.camera_names
    cams = [studio.camera(n) for n in names]
    poses = [studio.T_world_cam(n) for n in names]
    model = studio.body_model()
    q_rest = studio.model.qpos0.copy()
    adr = [model.joint_qadr[model.joint(h)] for h in hinges]
    grid = VoxelGrid.cube((-1.1, -1.1, 0.0), (1.1, 1.1, 2.2), hull_resolution)
    config = _config(visibility_tolerance_m)
    b = model.body(body_name)
    csps, frames, true_turn = [], [], []
    t = time.perf_counter()
    for k in range(n_frames):
        q = exercise(q_rest, adr, hinge, k, n_frames, amplitude)
        # the moving part's true turn from frame 0 (evaluation only)
        R0, Rk = model.forward(q_rest)[1][b], model.forward(q)[1][b]
        true_turn.append(_angle(Rk @ R0.T))
        studio.set_pose(q)
        images = [studio.render(n) for n in names]
        sils = [backgrounds[n].segment(im) for n, im in zip(names, images, strict=True)]
        hull = carve(grid, sils, cams, poses)
        csps.append(colored_surface_points(images, sils, cams, poses, hull.points(), config))
        frames.append((images, sils))
    t_csp = (time.perf_counter() - t) / n_frames
    truth = model.forward(q_rest)[0][b]
    result = articulated_sfs(csps, frames, cams, poses, hinge=hinge)
    on_part = on_subtree(model, q_rest, b, csps[0].points)
    labelled = result.labels[0] == PART_A
    row = {
        "joint": joint,
        "hinge": hinge,
        "error_mm": round(1000 * float(np.linalg.norm(result.joint - truth)), 1),
        "error_xyz_mm": " ".join(f"{1000 * v:.0f}" for v in result.joint - truth),
        "residual_mm": round(1000 * result.residual_m, 1),
        # the share of the moving part's true turn its alignments recover, mean over frames
        "rotation_recovered": round(
            float(
                np.mean(
                    [
                        _angle(T[:3, :3]) / a
                        for T, a in zip(result.motions_a[1:], true_turn[1:], strict=True)
                    ]
                )
            ),
            2,
        ),  # fmt: skip
        "csps_per_frame": int(np.mean([len(c.points) for c in csps])),
        "moving_part_precision": round(float(on_part[labelled].mean()), 3) if labelled.any() else 0,
        "moving_part_recall": round(float((labelled & on_part).sum() / max(1, on_part.sum())), 3),
        "csp_s_per_frame": round(t_csp, 2),
        "articulated_sfs_s": round(result.seconds, 1),
    }
    print(row, flush=True)
    R_rel = result.motions_b[-1][:3, :3].T @ result.motions_a[-1][:3, :3]
    return {"row": row, "points": csps[0].points, "labels": result.labels[0],
            "joint": result.joint, "truth": truth, "axis": result.axis, "csp0": csps[0],
            "bend_rotvec": so3_log(R_rel)}  # fmt: skip


def _config(visibility_tolerance_m: float):
    from servo.human.sfs.csp import CspConfig

    return CspConfig(boundary_step_px=2, near_m=1.5, far_m=4.6,
                     visibility_tolerance_m=visibility_tolerance_m)  # fmt: skip


def save_acquisitions(path: Path, reference, results: list[dict]) -> None:
    """The reference CSPs and every finished acquisition, rewritten atomically."""
    arrays = {
        "reference_points": reference.points, "reference_colours": reference.colours,
        "reference_variance": reference.variance, "reference_source_view": reference.source_view,
        "reference_seen": reference.seen, "reference_boundary_index": reference.boundary_index,
    }  # fmt: skip
    for r in results:
        j = r["row"]["joint"]
        arrays[f"{j}_points"], arrays[f"{j}_labels"] = r["points"], r["labels"]
        arrays[f"{j}_joint"] = r["joint"]
        arrays[f"{j}_axis"] = np.full(3, np.nan) if r["axis"] is None else r["axis"]
        arrays[f"{j}_bend_rotvec"] = r["bend_rotvec"]
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, **arrays)
    tmp.replace(path)


def model_from_acquisitions(path: Path):
    """servo.human.articulated_model.assemble_model on a saved acquisitions file."""
    from servo.human.sfs.articulated_model import Acquisition, assemble_model
    from servo.human.sfs.csp import SurfacePoints

    d = np.load(path)
    reference = SurfacePoints(*(d[f"reference_{k}"] for k in (
        "points", "colours", "variance", "source_view", "seen", "boundary_index")))  # fmt: skip
    acquisitions = {}
    for j in JOINTS:
        axis = d[f"{j}_axis"]
        acquisitions[j] = Acquisition(d[f"{j}_points"], d[f"{j}_labels"], d[f"{j}_joint"],
                                      None if np.isnan(axis).any() else axis,
                                      d[f"{j}_bend_rotvec"])  # fmt: skip
    return assemble_model(reference, acquisitions)


def plot(results: list[dict], out: Path) -> None:
    plt = pyplot()

    cols = 4
    rows = (len(results) + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 3.6 * rows), squeeze=False)
    for ax, r in zip(axes.ravel(), results, strict=False):
        P, lab = r["points"], r["labels"]
        for value, colour, name in ((0, "0.75", "rest"), (1, "tab:red", "moving part"),
                                    (-1, "tab:blue", "neither")):  # fmt: skip
            sel = lab == value
            ax.scatter(P[sel, 0], P[sel, 2], s=1, c=colour, label=name)
        ax.plot(*r["truth"][[0, 2]], "kx", ms=9, label="true joint")
        ax.plot(*r["joint"][[0, 2]], "o", mfc="none", mec="k", ms=9, label="estimated")
        ax.set_title(f"{r['row']['joint']}: {r['row']['error_mm']} mm", fontsize=9)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
    for ax in axes.ravel()[len(results) :]:
        ax.axis("off")
    legend = axes[0, 0].legend(fontsize=6, loc="lower left")
    for handle in legend.legend_handles[:3]:  # the scatter dots, readable
        handle.set_sizes([12])
    save_figure(fig, out / "kinematics.png", dpi=110)


def main() -> None:
    ap = experiment_parser(
        "kinematics", __doc__, "the left elbow, 3 frames, a 64^3 hull",
        seed_help="the studio's pixel-noise seed",
    )  # fmt: skip
    ap.add_argument("--frames", type=int, default=8)
    ap.add_argument("--joints", default=",".join(JOINTS))
    ap.add_argument("--amplitude", type=float, default=AMPLITUDE_RAD,
                    help="shoulder and hip hinges' amplitude [rad]")  # fmt: skip
    ap.add_argument("--hull-resolution", type=int, default=128,
                    help="voxels per side of the visibility hull")  # fmt: skip
    ap.add_argument("--visibility-tolerance", type=float, default=0.015,
                    help="CSP visibility tolerance behind the hull's front [m]")  # fmt: skip
    args = ap.parse_args()
    if args.quick:
        args.joints, args.frames, args.hull_resolution = "lelbow", 3, 64
    joints = [j for j in args.joints.split(",") if j]
    unknown = [j for j in joints if j not in JOINTS]
    if unknown:
        raise SystemExit(f"unknown joints {unknown}; known: {', '.join(JOINTS)}")
    from envs.capture import CaptureStudio, StudioConfig
    from servo.human.common import BackgroundModel

    args.out.mkdir(parents=True, exist_ok=True)
    studio = CaptureStudio(StudioConfig(seed=args.seed))
    empty = studio.empty_views()
    backgrounds = {n: BackgroundModel(empty[n]) for n in studio.camera_names}
    results = []
    with (args.out / "joints.csv").open("w", newline="") as fh:
        log = RowLog(fh)  # a killed run keeps every finished joint
        for joint in joints:
            results.append(acquire(studio, backgrounds, joint, args.frames, args.amplitude,
                                   args.hull_resolution, args.visibility_tolerance))  # fmt: skip
            # the model data set: the first acquisition's frame 0 (the rest pose, [000 §4.2])
            save_acquisitions(args.out / "acquisitions.npz", results[0]["csp0"], results)
            log.write(results[-1]["row"])
    studio.close()
    rows = [r["row"] for r in results]
    errors = np.array([r["error_mm"] for r in rows])
    setting = (
        f"{args.frames} frames per joint, 3-DOF amplitude {args.amplitude:g} rad, pixel-noise "
        f"seed {args.seed}; joint error against the studio's joint centres"
    )
    within = (
        f"joints within 3 cm: {int((errors <= 30).sum())} of {len(errors)}; "
        f"median error {np.median(errors):.1f} mm"
    )
    title = "Kinematics acquisition by articulated SFS (8 views, 320x240)"
    report(args.out, "summary.md", summary_text(title, rows, setting, after=(within,)))
    plot(results, args.out)
    if set(joints) == set(JOINTS):
        model = model_from_acquisitions(args.out / "acquisitions.npz")
        model.save(args.out / "model.npz")
        counts = np.bincount(model.part + 1, minlength=10)
        print(
            f"articulated model: {len(model.part)} CSPs, unassigned {counts[0]}, per part "
            + ", ".join(f"{n} {c}" for n, c in zip(PARTS, counts[1:], strict=True))
        )


if __name__ == "__main__":
    main()
