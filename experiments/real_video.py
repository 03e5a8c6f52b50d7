"""The trackers on real video: the 2-D trackers on OTB sequences (success, precision,
whether OK is true) and the edge model tracker on ViSP's model-tracking videos.

    python -m experiments.real_video --out runs/real_video [--sequences otb/deer,otb/tiger1]
        [--width 320] [--methods RF,AF,CSRT,KCF,MIL] [--starts 3] [--visp visp_cube,...] [--quick]

Runs the project's cue trackers (response fusion RF and action fusion AF [004 §4],
texture-based weights, with the correlation-filter cue; RF-paper: response fusion of the
paper's four cues alone; correlation: the correlation filter alone) and OpenCV's CSRT,
KCF and MIL on every OTB-format folder named
(default: the shared Deer, Tiger1 and MountainBike, resized to ``--width`` px), each
started on the first frame's true box. Per sequence and method: OTB success (share of
frames with overlap > 0.5), the success curve's area (AUC), precision at 20 px, the
median update time [ms/frame] measured in the same run, and the honesty of the status:
of the frames a tracker reports OK (not LOST), the share whose true centre lies inside
the window it reports. OpenCV's KCF runs with ``detect_thresh`` 0.5 (OpenCV's default):
below it KCF reports a failure. Writes ``summary.md`` (the table and its means),
``rows.csv`` (with ``--starts`` 2 or 3, also each method's success from the first box
moved by 1.5 px, one or two ways, and the mean: how much a figure owes to the exact
start), the curves ``success.png`` and ``precision.png`` (over all frames of all
sequences) and ``overlay_<sequence>.png`` (every method's box on four frames).

``--visp`` (default: the shared tea box, cube and Lego square; ``none`` to skip) names
ViSP-format folders (``NAME.cao``, ``.init``, ``.xml``, ``.mp4``, the init points' image
positions in ``tests/data/<folder>_init_px.txt``): the edge tracker [004 §5] runs from
the PnP pose of frame 0 to the end, and ``model_tracking.md`` gives per video the frames
reported OK, the first LOST, the share of model nodes matched, the matched nodes' mean
distance to their image edge, the projection error and ms per frame (the videos have no
true poses: ``visp_<name>.png`` overlays the model on four frames, green OK, red LOST).
"""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import numpy as np

from experiments.common import (
    experiment_parser,
    markdown_table,
    pyplot,
    report,
    save_figure,
    write_csv,
)
from experiments.common.visp_tracking import (
    VISP_SEQUENCES,
    load_visp,
    overlay_visp,
    track_visp,
    visp_summary,
)
from experiments.tracking_cues import cue_tracker
from servo.datasets import data_path, load_otb, otb_scores
from servo.datasets.otb import ERROR_THRESHOLDS_PX, OVERLAP_THRESHOLDS
from servo.datasets.paths import DataNotFoundError
from servo.geometry.camera import CameraModel
from servo.interfaces import CameraFrame, Detection, TrackStatus

SEQUENCES = ("otb/deer", "otb/tiger1", "otb/mountainbike")
METHODS = ("RF", "RF-paper", "AF", "correlation", "CSRT", "KCF", "MIL")
KCF_DETECT_THRESH = 0.5  # OpenCV's default: a peak below it is a failure
COLOURS = {"RF": (220, 40, 40), "RF-paper": (250, 120, 160), "AF": (240, 150, 0),
           "correlation": (0, 190, 190), "CSRT": (40, 170, 40),
           "KCF": (40, 90, 230), "MIL": (160, 60, 200), "truth": (255, 255, 255)}  # fmt: skip


def _opencv(name: str):
    legacy = getattr(cv2, "legacy", None)
    if name == "KCF":
        make = getattr(cv2, "TrackerKCF_create", None) or legacy.TrackerKCF_create
        params = cv2.TrackerKCF_Params()
        params.detect_thresh = KCF_DETECT_THRESH
        return make(params)
    if name == "MIL":
        return cv2.TrackerMIL_create()
    return (getattr(cv2, "TrackerCSRT_create", None) or legacy.TrackerCSRT_create)()


def run_method(method: str, frames: np.ndarray, box0: np.ndarray) -> dict:
    """Boxes (N, 4) [px] (NaN where the tracker reports LOST), ok (N,) and the update
    times [s] of one method on a sequence, started on ``box0``."""
    n = len(frames)
    boxes, ok, times = np.full((n, 4), np.nan), np.zeros(n, bool), []
    boxes[0], ok[0] = box0, True
    if method in ("RF", "RF-paper", "AF", "correlation"):
        h, w = frames.shape[1:3]
        camera = CameraModel.from_fovy(1.0, w, h)
        tracker = cue_tracker(method)
        tracker.start(CameraFrame("video", frames[0], camera, np.eye(4), 0.0),
                      Detection("target", tuple(box0), 2.0))  # fmt: skip
        for k in range(1, n):
            frame = CameraFrame("video", frames[k], camera, np.eye(4), 0.04 * k)
            t0 = time.perf_counter()
            track = tracker.update(frame)
            times.append(time.perf_counter() - t0)
            ok[k] = track.status is not TrackStatus.LOST
            if ok[k]:
                boxes[k] = track.window
    else:
        tracker = _opencv(method)
        bgr = np.ascontiguousarray(frames[..., ::-1])
        tracker.init(bgr[0], tuple(int(round(v)) for v in box0))
        for k in range(1, n):
            t0 = time.perf_counter()
            found, box = tracker.update(bgr[k])
            times.append(time.perf_counter() - t0)
            ok[k] = bool(found)
            if found:
                boxes[k] = box
    return {"boxes": boxes, "ok": ok, "times": np.array(times)}


def ok_truthful(boxes: np.ndarray, ok: np.ndarray, centres: np.ndarray) -> float:
    """Of the frames reported OK, the share whose true centre is inside the window."""
    inside = (
        (centres[:, 0] >= boxes[:, 0])
        & (centres[:, 0] <= boxes[:, 0] + boxes[:, 2])
        & (centres[:, 1] >= boxes[:, 1])
        & (centres[:, 1] <= boxes[:, 1] + boxes[:, 3])
    )
    return float(inside[ok].mean()) if ok.any() else float("nan")


START_OFFSETS_PX = ((0.0, 0.0), (1.5, -1.0), (-1.0, 1.5))  # --starts: the first box moved


def evaluate_sequence(seq, methods, starts: int = 1) -> tuple[list[dict], dict]:
    """Rows (one per method) and the runs of one sequence (from the true first box). With
    ``starts`` > 1 every method also runs from the first box moved by the next
    START_OFFSETS_PX, and the rows gain the success from each start and their mean: how
    much a figure owes to the exact start."""
    rows, runs = [], {}
    for method in methods:
        run = runs[method] = run_method(method, seq.frames, seq.boxes[0])
        s = run["scores"] = otb_scores(run["boxes"], seq.boxes)
        moved = [
            otb_scores(run_method(method, seq.frames, seq.boxes[0] + (*d, 0, 0))["boxes"],
                       seq.boxes)["success"]
            for d in START_OFFSETS_PX[1:starts]
        ]  # fmt: skip
        rows.append({
            "sequence": seq.name, "method": method, "frames": len(seq.frames),
            "success": round(s["success"], 3), "auc": round(s["auc"], 3),
            "precision_20px": round(s["precision"], 3),
            "ok_share": round(float(run["ok"].mean()), 3),
            "ok_centre_inside": round(ok_truthful(run["boxes"], run["ok"], seq.centres), 3),
            "ms_per_frame": round(1000 * float(np.median(run["times"])), 2),
        } | ({"success_per_start": " / ".join(f"{v:.3f}" for v in [s["success"], *moved]),
              "success_mean_over_starts": round(float(np.mean([s["success"], *moved])), 3)}
             if moved else {}))  # fmt: skip
    return rows, runs


def overlay(seq, runs, path: Path) -> None:
    """Four frames with the truth (white) and every method's box."""
    picks = np.linspace(0, len(seq.frames) - 1, 4).astype(int)
    tiles = []
    for k in picks:
        img = np.ascontiguousarray(seq.frames[k])
        for name, box in [("truth", seq.boxes[k])] + [(m, r["boxes"][k]) for m, r in runs.items()]:
            if np.all(np.isfinite(box)):
                u0, v0, w, h = (int(round(v)) for v in box)
                cv2.rectangle(img, (u0, v0), (u0 + w, v0 + h), COLOURS.get(name, (0, 0, 0)), 1)
        cv2.putText(img, f"frame {k}", (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 0), 1)
        tiles.append(img)
    cv2.imwrite(str(path), cv2.cvtColor(np.hstack(tiles), cv2.COLOR_RGB2BGR))


def plot_curves(all_runs: dict, out: Path) -> None:
    """Success and precision curves over every frame of every sequence, per method."""
    plt = pyplot()
    for kind, x, key, xlabel in (
        ("success", OVERLAP_THRESHOLDS, "overlap", "overlap threshold"),
        ("precision", ERROR_THRESHOLDS_PX, "centre_error_px", "centre error threshold [px]"),
    ):
        fig, ax = plt.subplots(figsize=(5, 4))
        for method, runs in all_runs.items():
            values = np.concatenate([r["scores"][key] for r in runs])
            y = (values[None] > x[:, None]) if kind == "success" else (values[None] <= x[:, None])
            curve = y.mean(axis=1)
            label = f"{method} [{curve.mean():.3f}]" if kind == "success" else method
            ax.plot(x, curve, label=label, color=np.array(COLOURS[method]) / 255)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("share of frames")
        ax.set_ylim(0, 1)
        ax.legend(fontsize=7)
        save_figure(fig, out / f"{kind}.png", dpi=110)


def main() -> None:
    ap = experiment_parser(
        "real_video", __doc__, "the first 40 frames of Deer only",
        seed_help="unused: the trackers are deterministic",
    )  # fmt: skip
    ap.add_argument("--sequences", default=",".join(SEQUENCES),
                    help="OTB folders, in the data folder or as paths")  # fmt: skip
    ap.add_argument("--width", type=int, default=320, help="frames resized to this width [px]")
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument(
        "--starts", type=int, default=1, choices=range(1, len(START_OFFSETS_PX) + 1),
        help="also start from the first box moved 1.5 px (2: one way, 3: two ways)",
    )  # fmt: skip
    ap.add_argument("--visp", default=",".join(VISP_SEQUENCES),
                    help="ViSP model-tracking folders (data or paths); none: skip")  # fmt: skip
    args = ap.parse_args()
    cv2.setNumThreads(1)  # the per-frame times on one thread, for every method alike
    names = args.sequences.split(",")
    max_frames = None
    if args.quick:
        names, max_frames = names[:1], 40
    methods = [m for m in args.methods.split(",") if m]
    unknown = sorted(set(methods) - set(METHODS))
    if unknown:
        ap.error(f"unknown methods {unknown}; methods: {', '.join(METHODS)}")
    rows, all_runs = [], {m: [] for m in methods}

    def folder_of(name: str) -> Path:
        folder = Path(name)
        if not folder.is_dir():
            try:
                folder = data_path(*name.split("/"))
            except DataNotFoundError as exc:
                ap.error(f"sequence '{name}': {exc}")
        return folder

    visp = [folder_of(n) for n in args.visp.split(",") if n and args.visp != "none"]
    for name in names:
        seq = load_otb(folder_of(name), width=args.width, max_frames=max_frames)
        args.out.mkdir(parents=True, exist_ok=True)
        seq_rows, runs = evaluate_sequence(seq, methods, args.starts)
        rows += seq_rows
        for m in methods:
            all_runs[m].append(runs[m])
        overlay(seq, runs, args.out / f"overlay_{seq.name}.png")
    write_csv(args.out / "rows.csv", rows)
    plot_curves(all_runs, args.out)
    report(args.out, "summary.md", summary(rows, args.width, methods))
    if visp:
        model_tracking(visp, args.out, max_frames)


def model_tracking(folders: list[Path], out: Path, max_frames: int | None) -> None:
    """The edge tracker on each ViSP folder: model_tracking.md, visp_rows.csv, overlays."""
    rows, lines = [], []
    for folder in folders:
        seq = load_visp(folder, max_frames)
        seq_rows, poses, times = track_visp(seq)
        rows += seq_rows
        lines.append(visp_summary(seq, seq_rows, times))
        overlay_visp(seq, seq_rows, poses, out / f"visp_{seq.name}.png")
    write_csv(out / "visp_rows.csv", rows)
    title = "# The edge model tracker on ViSP's real videos (640 x 480, from frame 0's PnP pose)"
    report(out, "model_tracking.md", "\n".join([title, "", *markdown_table(lines)]) + "\n")


def summary(rows: list[dict], width: int, methods) -> str:
    """The per-sequence table and the per-method means as Markdown."""
    keys = ("success", "auc", "precision_20px", "ok_share", "ok_centre_inside", "ms_per_frame")
    if "success_mean_over_starts" in rows[0]:
        keys = (*keys, "success_mean_over_starts")
    lines = [
        f"# 2-D trackers on real video (OTB, frames {width} px wide)",
        "",
        "| sequence | method | frames | " + " | ".join(keys) + " |",
        "|---|---|---|" + "---|" * len(keys),
    ]
    lines += [
        f"| {r['sequence']} | {r['method']} | {r['frames']} | "
        + " | ".join(str(r[k]) for k in keys)
        + " |"
        for r in rows
    ]
    if "success_per_start" in rows[0]:
        lines += ["", "Success from each start (the true first box, then moved by "
                  + ", ".join(f"({du:+g}, {dv:+g}) px" for du, dv in START_OFFSETS_PX[1:])
                  + "):", ""]  # fmt: skip
        lines += [f"- {r['sequence']} {r['method']}: {r['success_per_start']}" for r in rows]
    lines += ["", "Mean over the sequences:", "", "| method | " + " | ".join(keys) + " |",
              "|---|" + "---|" * len(keys)]  # fmt: skip
    for m in methods:
        mine = [r for r in rows if r["method"] == m]
        lines.append(
            f"| {m} | " + " | ".join(f"{np.nanmean([r[k] for r in mine]):.3f}" for k in keys) + " |"
        )
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
