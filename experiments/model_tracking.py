"""Edge-based model tracking ([004 §5]) against rendered ground truth, and on ViSP's tea box.

    python -m experiments.model_tracking --out runs/model_tracking [--seeds 3] [--quick]

Writes to --out:

- sequences.csv: one row per frame (prop, seed, whether the sequence has the
  occluder, distance, occluder in transit, share of the outline hidden,
  status, translation error [mm], rotation error [deg], nodes, match share,
  projection error [deg]);
- summary.md / summary.csv: per prop, over the frames at 0.3-0.8 m with
  nothing hiding the outline: median and p95 translation error as % of the
  distance and rotation error (cylinders: angle between the axes, their spin
  is free); share of frames tracked (all; at 0.3-0.8 m unoccluded; with up
  to 30 % and with more of the outline hidden), losses and restarts; and the
  losses at 0.3-0.8 m in the same sequences rendered without the occluder;
- edge_bias.md / edge_bias.csv: per prop and group of edges (a box's outline,
  creases and printed lines; a cylinder's lid outline, lid crease, bottom rim, limbs) the
  median signed distance [px] from the model's nodes at the true pose to the
  edge the search finds (outwards positive), with a straight search and with
  the rims' curvature correction (unoccluded frames at 0.3-0.8 m, full light);
- basin.md / basin.png: share of converged starts against the initial offset;
- timings.md: ms per frame (median, p95) with node counts, robust and plain
  least squares;
- teabox.md / teabox.png: the real tea-box video, tracked from the PnP pose
  of its 4 init points (image positions in tests/data/visp_teabox_init_px.txt);
  skipped with a reason when visp_teabox is not in the data folder.

Sequences: envs.tasks.model_tracking (approach 1.2 -> 0.3 m, 100° turn,
occluder for a third, lights dimmed for the last third; each also without
the occluder). The share of the outline hidden is measured from the
simulator's segmentation (ground truth). The tracker gets no
camera motion (T_base_cam = identity): its filter predicts the relative
motion, as in the paper. A lost track is restarted from the ground truth
(standing in for the pose initialiser) and counted.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from experiments.common import experiment_parser, optional_data, pyplot, write_table
from experiments.common.visp_tracking import teabox
from servo.geometry.se3 import se3_exp, so3_log
from servo.interfaces import CameraFrame, TrackStatus
from servo.objects import object_model, object_models
from servo.pose import EdgeModelTracker, EdgeTrackerConfig
from servo.pose.nodes import project_nodes


def pose_errors(T_est: np.ndarray, T_true: np.ndarray, symmetric: bool) -> tuple[float, float]:
    """Translation error [m] and rotation error [deg] (cylinders: between the z axes)."""
    et = float(np.linalg.norm(T_est[:3, 3] - T_true[:3, 3]))
    if symmetric:
        c = float(np.clip(T_est[:3, 2] @ T_true[:3, 2], -1.0, 1.0))
        return et, math.degrees(math.acos(c))
    return et, math.degrees(float(np.linalg.norm(so3_log(T_true[:3, :3].T @ T_est[:3, :3]))))


def frame(image, camera, t) -> CameraFrame:
    return CameraFrame("standalone", image, camera, np.eye(4), t)


def track_sequence(seq, config: EdgeTrackerConfig | None = None):
    """Rows per frame and update times [s]."""
    symmetric = object_model(seq.prop).shape == "cylinder"
    tracker = EdgeModelTracker(config)
    rows, times, lost = [], [], False
    for k, (img, T_true) in enumerate(zip(seq.frames, seq.T_cam_obj, strict=True)):
        f = frame(img, seq.camera, 0.04 * k)
        t0 = time.perf_counter()
        if k == 0 or lost:
            track = tracker.start(f, seq.prop, T_true)
            restarted = k > 0
        else:
            track = tracker.update(f)
            restarted = False
        times.append(time.perf_counter() - t0)
        lost = track.status is TrackStatus.LOST
        et, er = pose_errors(track.T_cam_obj, T_true, symmetric)
        m = tracker.last
        rows.append(
            {
                "prop": seq.prop,
                "seed": seq.seed,
                "frame": k,
                "distance_m": round(float(np.linalg.norm(T_true[:3, 3])), 4),
                "occluder": bool(seq.occluded.any()),
                "occluded": bool(seq.occluded[k]),
                "outline_hidden": round(float(seq.outline_hidden[k]), 3),
                "status": track.status.name,
                "restarted": restarted,
                "t_err_mm": round(et * 1000, 3),
                "r_err_deg": round(er, 4),
                "nodes": len(m.nodes.pixels),
                "match_share": round(m.match_share, 3),
                "projection_error_deg": round(m.projection_error_deg, 2),
            }
        )
    return rows, np.array(times[1:])


def summarise(rows) -> list[dict]:
    """Per prop: errors over the frames at 0.3-0.8 m with nothing hiding the outline,
    tracked shares by the share of the outline hidden, losses; from the sequences with
    the occluder, and the losses at 0.3-0.8 m in those without it."""
    out = []
    share = lambda xs: np.mean([r["status"] == "OK" for r in xs]) if xs else float("nan")  # noqa: E731
    for prop in dict.fromkeys(r["prop"] for r in rows):
        rs = [r for r in rows if r["prop"] == prop and r["occluder"]]
        free = [r for r in rows if r["prop"] == prop and not r["occluder"]]
        near = [r for r in rs if 0.3 <= r["distance_m"] <= 0.8]
        unocc = [r for r in near if r["outline_hidden"] == 0]
        clean = [r for r in unocc if r["status"] == "OK"]
        rel = np.array([r["t_err_mm"] / 10 / r["distance_m"] for r in clean])  # % of distance
        rot = np.array([r["r_err_deg"] for r in clean])
        part = [r for r in rs if 0 < r["outline_hidden"] <= 0.3]
        most = [r for r in rs if r["outline_hidden"] > 0.3]
        pct = lambda x, q: round(float(np.percentile(x, q)), 3) if len(x) else None  # noqa: E731
        out.append(
            {
                "prop": prop,
                "frames": len(rs),
                "median_t_pct": pct(rel, 50),
                "p95_t_pct": pct(rel, 95),
                "median_r_deg": pct(rot, 50),
                "p95_r_deg": pct(rot, 95),
                "tracked_all": round(float(share(rs)), 3),
                "tracked_near_unoccluded": round(float(share(unocc)), 3),
                "frames_hidden_upto_30pct": len(part),
                "tracked_hidden_upto_30pct": round(float(share(part)), 3),
                "frames_hidden_over_30pct": len(most),
                "tracked_hidden_over_30pct": round(float(share(most)), 3),
                "losses": sum(r["status"] == "LOST" for r in rs),
                "restarts": sum(r["restarted"] for r in rs),
                "no_occluder_losses_near": sum(
                    r["status"] == "LOST" and 0.3 <= r["distance_m"] <= 0.8 for r in free
                ),
            }
        )
    return out


def edge_groups(wireframe, nodes) -> np.ndarray:
    """(N,) group name of each node: a cylinder's lid outline, lid crease, bottom rim,
    limbs; a box's outline, creases and printed lines."""
    base = len(wireframe.edges)
    rim = nodes.edge_id - base  # 0 bottom rim, 1 top rim, 2 and 3 the limbs (cylinders)
    printed = nodes.edge_id >= wireframe.first_print_id  # ids past every edge and rim
    return np.select(
        [
            printed,
            rim < 0,
            rim == 0,
            (rim == 1) & nodes.outline,
            rim == 1,
        ],
        [
            "printed lines",
            np.where(nodes.outline, "box outline", "box crease"),
            "bottom rim",
            "lid outline",
            "lid crease",
        ],
        "limbs",
    )


def edge_bias(seq, tallies: dict) -> None:
    """Add to ``tallies[(prop, group, corrected)]`` the signed distance [px] from each
    node, projected at the true pose, to the edge its search finds, outwards positive
    (away from the projected centre), over the unoccluded frames at 0.3-0.8 m before
    the lights dim, with and without the curvature correction: how far the rendered
    outline sits from the model's."""
    from servo.pose.moving_edges import search_along_normals, search_image

    tracker = EdgeModelTracker()
    wireframe, config = tracker._wireframe(seq.prop), tracker.config
    n = len(seq.frames)
    for k, (img, T) in enumerate(zip(seq.frames, seq.T_cam_obj, strict=True)):
        if seq.occluded[k] or k / max(n - 1, 1) > 2 / 3:
            continue
        if not 0.3 <= np.linalg.norm(T[:3, 3]) <= 0.8:
            continue
        nodes = project_nodes(
            wireframe,
            T,
            seq.camera,
            config.node_spacing_px,
            math.radians(config.max_face_angle_deg),
        )
        centre = seq.camera.project(T[:3, 3][None])[0]
        outward = np.sign(np.einsum("ij,ij->i", nodes.normals, nodes.pixels - centre))
        groups = edge_groups(wireframe, nodes)
        intensities = search_image(img)
        for corrected in (False, True):
            m = search_along_normals(
                intensities,
                nodes.pixels,
                nodes.normals,
                tracker.search_range(T[2, 3]),
                config.gradient_threshold,
                curvature=nodes.curvature if corrected else None,
            )
            for g in np.unique(groups):
                sel = (groups == g) & m.found
                key = (seq.prop, str(g), corrected)
                tallies.setdefault(key, []).extend((m.distance * outward)[sel].tolist())


def write_edge_bias(tallies: dict, out: Path) -> None:
    rows = []
    for prop, group in dict.fromkeys((p, g) for p, g, _ in tallies):
        plain, corrected = (np.array(tallies[(prop, group, c)]) for c in (False, True))
        rows.append(
            {
                "prop": prop,
                "edges": group,
                "nodes": len(plain),
                "median_px_straight_search": round(float(np.median(plain)), 3),
                "median_px_curvature_corrected": round(float(np.median(corrected)), 3),
            }
        )
    write_table(
        rows, out, "edge_bias", "Found edge from the model's outline at the true pose (outwards +)"
    )


def basin(props, seeds, out: Path, rng: np.random.Generator) -> None:
    """Share of single-frame starts converging (< 1 cm, 3°) against the offset.

    Offsets are object-frame twists (a translation of the given length and a
    rotation by the given angle about the object's centre, random directions).
    """
    from envs.tasks.model_tracking import render_model_sequence

    offsets = [(0.005, 2.0), (0.01, 5.0), (0.02, 10.0), (0.03, 15.0)]
    counts = {o: [0, 0] for o in offsets}
    for prop in props:
        symmetric = object_model(prop).shape == "cylinder"
        for seed in seeds:
            seq = render_model_sequence(
                prop, seed, 8, 0.6, 0.4, occlusion=False, lighting_change=False
            )
            for k in (0, 4, 7):
                T_true = seq.T_cam_obj[k]
                for o in offsets:
                    for _ in range(3):
                        v = rng.normal(size=3)
                        w = rng.normal(size=3)
                        xi = np.concatenate(
                            [
                                o[0] * v / np.linalg.norm(v),
                                math.radians(o[1]) * w / np.linalg.norm(w),
                            ]
                        )
                        tr = EdgeModelTracker()
                        tr.start(frame(seq.frames[k], seq.camera, 0.0), prop, T_true @ se3_exp(xi))
                        et, er = pose_errors(tr.last.T_cam_obj, T_true, symmetric)
                        counts[o][0] += et < 0.01 and er < 3.0
                        counts[o][1] += 1
    rows = [
        {
            "offset_mm": o[0] * 1000,
            "offset_deg": o[1],
            "converged": c,
            "starts": n,
            "share": round(c / n, 3),
        }
        for o, (c, n) in counts.items()
    ]
    write_table(rows, out, "basin", "Convergence basin of the initial refinement (< 1 cm and 3°)")
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(5, 3.2))
    ax.plot(
        [f"{r['offset_mm']:.0f} mm / {r['offset_deg']:.0f}°" for r in rows],
        [r["share"] for r in rows],
        "o-",
    )
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("share converged")
    ax.set_xlabel("initial offset (random direction)")
    fig.tight_layout()
    fig.savefig(out / "basin.png", dpi=120)


def timings(seq, out: Path) -> None:
    lines = ["# Model tracker timings (320 x 240, one thread, rendering excluded)", ""]
    lines += ["| estimator | median ms | p95 ms | median nodes |", "|---|---|---|---|"]
    for robust, spacing in ((True, 3.0), (False, 3.0), (True, 1.25), (False, 1.25)):
        rows, t = track_sequence(seq, EdgeTrackerConfig(robust=robust, node_spacing_px=spacing))
        nodes = np.median([r["nodes"] for r in rows])
        label = ("Tukey IRLS" if robust else "plain least squares") + f", nodes every {spacing} px"
        lines.append(
            f"| {label} | {np.median(t) * 1000:.2f} | {np.percentile(t, 95) * 1000:.2f}"
            f" | {nodes:.0f} |"
        )
    (out / "timings.md").write_text("\n".join(lines) + "\n")


def main() -> None:
    ap = experiment_parser(
        "model_tracking", __doc__, "2 props, 1 seed, 40 frames",
        seed_help="the first sequence seed (seeds seed .. seed + seeds - 1)",
        seed_aliases=("--first-seed",),
    )  # fmt: skip
    ap.add_argument("--seeds", type=int, default=3, help="how many seeds")
    ap.add_argument("--frames", type=int, default=120)
    ap.add_argument("--props", default="", help="comma list (default: the seven props)")
    ap.add_argument(
        "--no-curvature",
        action="store_true",
        help="ablation: search without the rims' curvature correction (follow_curvature=False)",
    )
    ap.add_argument(
        "--contrast-cosine",
        type=float,
        default=EdgeTrackerConfig.min_contrast_cosine,
        help="EdgeTrackerConfig.min_contrast_cosine (the contrast test's least cosine)",
    )
    ap.add_argument("--teabox", type=Path, default=None, help="default: visp_teabox")
    args = ap.parse_args()
    from envs.tasks.model_tracking import render_model_sequence

    args.out.mkdir(parents=True, exist_ok=True)
    props = [p for p, m in object_models().items() if p != "pasta_box"]
    if args.props:
        props = args.props.split(",")
    seeds, n = range(args.seed, args.seed + args.seeds), args.frames
    if args.quick:
        props, seeds, n = ["rice_package", "soda_can"], range(args.seed, args.seed + 1), 40
    config = EdgeTrackerConfig(
        follow_curvature=not args.no_curvature, min_contrast_cosine=args.contrast_cosine
    )
    rows, tallies = [], {}
    for prop in props:
        for seed in seeds:
            seq = render_model_sequence(prop, seed, n_frames=n)
            r, _ = track_sequence(seq, config)
            edge_bias(seq, tallies)
            rows += r
            free, _ = track_sequence(render_model_sequence(prop, seed, n, occlusion=False), config)
            rows += free
            print(
                prop,
                seed,
                sum(x["status"] == "OK" for x in r),
                "/",
                len(r),
                "tracked;",
                sum(x["status"] == "OK" for x in free),
                "without the occluder",
                flush=True,
            )
    write_table(rows, args.out, "sequences", "Per-frame errors")
    summary = summarise(rows)
    write_table(summary, args.out, "summary", "Model tracking on rendered sequences")
    print((args.out / "summary.md").read_text())
    write_edge_bias(tallies, args.out)
    print((args.out / "edge_bias.md").read_text())
    timings(render_model_sequence("rice_package", 0, n_frames=n), args.out)
    print((args.out / "timings.md").read_text())
    basin(props[:2] if args.quick else props, range(1), args.out, np.random.default_rng(0))
    print((args.out / "basin.md").read_text())
    print(teabox(args.out, optional_data(args.teabox, "visp_teabox")))


if __name__ == "__main__":
    main()
