"""Eigenspace initial pose ([004 §5.2]) against rendered ground truth.

    python -m experiments.pose_init --out runs/pose_init [--views 30] [--quick]
        [--grids baseline,dense] [--props rice_package] [--held-out training|mission]

For each target prop and each training grid (``baseline``: the paper's 96
views; ``dense``: 576; ``mission``: 1008, the dense grid with the close,
steep views the fetch mission initialises from), trains the eigenspace
model (rendering timed apart from training), then initialises the pose of
held-out views at 0.4-1.2 m, the object up to 5 cm off the optical axis and
the camera rolled up to 30° about it, from the detector's box (the
projected bounding box, as the oracle detector gives it), and refines it
with the edge model tracker's first-frame step (``--held-out mission``: held-out
views where the fetch mission initialises the pose instead, 0.33-0.38 m and
65-83° above the table). Writes to --out:

- views.csv: per view translation [mm] and rotation [deg] errors (cylinders:
  between the axes), initial and refined, and the query time;
- summary.md / summary.csv: per prop and grid the median errors, the share
  within 2 cm / 15° (the basin the refinement is meant for) and, refined,
  within 1 cm / 3°; render, training and query times; and the same shares
  for the mission's initialiser, which refines the eigenspace pose and the 5
  nearest training poses on the edges and keeps the best supported
  (``edge_verifier``), with its time;
- box_fit.md / box_fit.csv: the depth error of the box fit (distance from the
  detected box's size) at the true rotation and with it turned by 2° and 5°;
- errors.png: cumulative distributions of the initial errors.

views.csv also splits the initial translation error along the viewing ray
and across it, and gives the edge refinement's error along the ray when it
starts from the true pose.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from experiments.common import experiment_parser, pyplot, write_table
from servo.geometry.se3 import so3_exp, so3_log
from servo.interfaces import CameraFrame, Detection, TrackStatus
from servo.objects import object_model
from servo.pose import EdgeModelTracker
from servo.pose.eigenspace import EigenspacePoseModel
from servo.pose.initializer import EigenspaceInitializer, edge_verifier, fit_box

TARGETS = (
    "rice_package",
    "raisin_box",
    "cleaner_bottle",
    "soda_can",
    "cup",
    "soup_can",
    "fruit_can",
)


def pose_errors(T: np.ndarray, T_true: np.ndarray, symmetric: bool) -> tuple[float, float]:
    et = float(np.linalg.norm(T[:3, 3] - T_true[:3, 3]))
    if symmetric:
        return et, math.degrees(math.acos(float(np.clip(T[:3, 2] @ T_true[:3, 2], -1, 1))))
    return et, math.degrees(float(np.linalg.norm(so3_log(T_true[:3, :3].T @ T[:3, :3]))))


def along_ray(T: np.ndarray, T_true: np.ndarray) -> tuple[float, float]:
    """Translation error [m] along the camera's ray to the true object and across it."""
    d = T[:3, 3] - T_true[:3, 3]
    ray = T_true[:3, 3] / np.linalg.norm(T_true[:3, 3])
    along = float(d @ ray)
    return along, float(np.linalg.norm(d - along * ray))


def evaluate(
    prop: str, grid: str, n_views: int, held_out: str = "training", seed: int = 1
) -> tuple[list[dict], dict]:
    from envs.tasks.views import (
        MISSION_INIT_DISTANCE_M,
        MISSION_INIT_ELEVATION_DEG,
        grid_views,
        random_views,
    )

    t0 = time.perf_counter()
    views = grid_views(prop, grid)
    t_render = time.perf_counter() - t0
    model = EigenspacePoseModel().fit(views.images, views.T_cam_obj, views.windows, views.camera)
    init = EigenspaceInitializer({prop: model})
    verified = EigenspaceInitializer({prop: model}, verifier=edge_verifier())
    span = {}
    if held_out == "mission":
        span = {"elevation_deg": MISSION_INIT_ELEVATION_DEG, "distance_m": MISSION_INIT_DISTANCE_M}
    held = random_views(
        prop, n_views, seed=seed, off_centre_m=0.05, roll_rad=math.radians(30), **span
    )
    symmetric = object_model(prop).shape == "cylinder"
    rows = []
    for k in range(len(held.images)):
        img, T_true, win = held.images[k], held.T_cam_obj[k], held.windows[k]
        # the camera's pose is known (kinematics), so is which way is up
        frame = CameraFrame("standalone", img, held.camera, held.T_world_cam[k], 0.0)
        t = time.perf_counter()
        T0 = init.initialize(frame, Detection(prop, tuple(win), 2.0))
        t_query = time.perf_counter() - t
        track = EdgeModelTracker().start(frame, prop, T0)
        t = time.perf_counter()
        T2 = verified.initialize(frame, Detection(prop, tuple(win), 2.0))
        t_verified = time.perf_counter() - t
        from_truth = EdgeModelTracker().start(frame, prop, T_true).T_cam_obj
        e0 = pose_errors(T0, T_true, symmetric)
        e1 = pose_errors(track.T_cam_obj, T_true, symmetric)
        e2 = pose_errors(T2, T_true, symmetric)
        along, across = along_ray(T0, T_true)
        rows.append(
            {
                "prop": prop,
                "grid": grid,
                "view": k,
                "distance_m": round(float(np.linalg.norm(T_true[:3, 3])), 3),
                "init_t_mm": round(e0[0] * 1000, 2),
                "init_r_deg": round(e0[1], 2),
                "init_along_ray_mm": round(along * 1000, 2),
                "init_across_ray_mm": round(across * 1000, 2),
                "refined_ok": track.status is TrackStatus.OK,
                "refined_t_mm": round(e1[0] * 1000, 2),
                "refined_r_deg": round(e1[1], 2),
                "query_ms": round(t_query * 1000, 2),
                "verified_t_mm": round(e2[0] * 1000, 2),
                "verified_r_deg": round(e2[1], 2),
                "verified_ms": round(t_verified * 1000, 1),
                "from_truth_along_ray_mm": round(along_ray(from_truth, T_true)[0] * 1000, 2),
            }
        )
    t_mm = np.array([r["init_t_mm"] for r in rows])
    r_deg = np.array([r["init_r_deg"] for r in rows])
    rt = np.array([r["refined_t_mm"] for r in rows])
    rr = np.array([r["refined_r_deg"] for r in rows])
    vt = np.array([r["verified_t_mm"] for r in rows])
    vr = np.array([r["verified_r_deg"] for r in rows])
    summary = {
        "prop": prop,
        "grid": grid,
        "training_views": len(views.images),
        "render_s": round(t_render, 2),
        "train_s": round(model.train_seconds, 2),
        "median_t_mm": round(float(np.median(t_mm)), 1),
        "median_r_deg": round(float(np.median(r_deg)), 1),
        "within_2cm_15deg": round(float(np.mean((t_mm < 20) & (r_deg < 15))), 3),
        "refined_median_t_mm": round(float(np.median(rt)), 1),
        "refined_median_r_deg": round(float(np.median(rr)), 2),
        "refined_within_1cm_3deg": round(float(np.mean((rt < 10) & (rr < 3))), 3),
        "query_ms_median": round(float(np.median([r["query_ms"] for r in rows])), 2),
        "verified_within_2cm_15deg": round(float(np.mean((vt < 20) & (vr < 15))), 3),
        "verified_within_1cm_3deg": round(float(np.mean((vt < 10) & (vr < 3))), 3),
        "verified_ms_median": round(float(np.median([r["verified_ms"] for r in rows])), 1),
        "from_truth_along_ray_mm_median": round(
            float(np.median([r["from_truth_along_ray_mm"] for r in rows])), 1
        ),
    }
    return rows, summary


def box_fit_sensitivity(prop: str, n_views: int, rng: np.random.Generator, seed: int = 1) -> dict:
    """Depth error [mm] of the box fit (the initialiser's distance from the detected box's
    size) when the true rotation is turned by 2° and 5° about random axes."""
    from envs.tasks.views import random_views

    held = random_views(prop, n_views, seed=seed, off_centre_m=0.05, roll_rad=math.radians(30))
    outline = object_model(prop).outline_points(16)
    row = {"prop": prop}
    for deg in (0.0, 2.0, 5.0):
        errors = []
        for T_true, window in zip(held.T_cam_obj, held.windows, strict=True):
            w = rng.normal(size=3)
            T = T_true.copy()
            T[:3, :3] = T_true[:3, :3] @ so3_exp(w / np.linalg.norm(w) * math.radians(deg))
            T[:3, 3] *= 1.1  # start 10 % too far
            errors.append(abs(along_ray(fit_box(T, outline, held.camera, window), T_true)[0]))
        row[f"depth_error_mm_median_at_{deg:g}deg"] = round(1000 * float(np.median(errors)), 1)
    return row


def plot(rows: list[dict], out: Path) -> None:
    plt = pyplot()

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4))
    for grid in dict.fromkeys(r["grid"] for r in rows):
        for ax, key, unit in ((axes[0], "init_t_mm", "mm"), (axes[1], "init_r_deg", "deg")):
            v = np.sort([r[key] for r in rows if r["grid"] == grid])
            ax.plot(v, np.arange(1, len(v) + 1) / len(v), label=grid)
            ax.set_xlabel(f"initial error [{unit}]")
    axes[0].axvline(20, color="grey", ls=":")
    axes[1].axvline(15, color="grey", ls=":")
    axes[0].set_ylabel("share of held-out views")
    axes[0].legend()
    fig.tight_layout()
    fig.savefig(out / "errors.png", dpi=120)


def main() -> None:
    ap = experiment_parser(
        "pose_init", __doc__, "one prop, baseline grid, 6 views", seed=1,
        seed_help="the held-out views' seed",
    )  # fmt: skip
    ap.add_argument("--views", type=int, default=30, help="held-out views per prop")
    ap.add_argument("--grids", default="baseline,dense", help="comma list of training grids")
    ap.add_argument("--props", default="", help="comma list (default: the target props)")
    ap.add_argument(
        "--held-out",
        choices=("training", "mission"),
        default="training",
        help="held-out views in the training ranges or where the fetch mission initialises",
    )
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    props = tuple(p for p in args.props.split(",") if p) or TARGETS
    grids, n = tuple(g for g in args.grids.split(",") if g), args.views
    if args.quick:
        props, grids, n = ("rice_package",), ("baseline",), 6
    rows, summaries = [], []
    for grid in grids:
        for prop in props:
            r, s = evaluate(prop, grid, n, args.held_out, args.seed)
            rows += r
            summaries.append(s)
            print(s, flush=True)
    write_table(rows, args.out, "views", "Initial pose per held-out view")
    write_table(summaries, args.out, "summary", "Eigenspace initial pose")
    rng = np.random.default_rng(0)  # the box fit's rotation errors
    sensitivity = [box_fit_sensitivity(p, n, rng, args.seed) for p in props]
    write_table(sensitivity, args.out, "box_fit", "Depth from the box size against rotation error")
    print((args.out / "box_fit.md").read_text())
    plot(rows, args.out)
    print((args.out / "summary.md").read_text())


if __name__ == "__main__":
    main()
