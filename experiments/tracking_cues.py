"""[004 §4.5] in simulation: [004 Tables 1–2] and [004 Fig. 8] for the voting tracker.

    python -m experiments.tracking_cues --out runs/tracking [--runs 30] [--quick]
        [--colour-fill F] [--seed S]

Renders seeded sequences of the three sensor/object configurations
(envs.tasks.tracking: occlusion, a same-coloured distractor, the target
leaving the view) and runs on the same frames: response fusion (RF), action
fusion (AF), the single cues colour, differencing and SSD (texture-based
weighting for the fusions, as in the paper), and OpenCV's TrackerMIL (plus
CSRT and KCF when opencv-contrib is importable). Writes to --out:

- table1.md / table1.csv: RMS error ("mse") and its standard deviation [px]
  per method and configuration, over frames where the target is in view and
  the method gives an estimate (the mean over the configuration's runs), over
  all runs ("all"), and the share of the frames in view with an estimate
  ("estimated %": a tracker that reports its loss and stops is scored only on
  the frames before);
- table2.md / table2.csv: success count and % over all runs: the target's
  centre stays inside the window of attention in every frame it is in view
  (frames within 10 of its re-entry into view excepted: time to reacquire);
  and the runs where it stays inside until the target first leaves the view
  (what a tracker without re-detection can do);
- fig8.png: error against frame for each method on one occlusion sequence;
- timings.json: per-frame update time (median, p95) per method;
- coalitions.md: which cues response fusion's winning pixels had the approval of
  (per configuration: share of frames, RMS error in them);
- otb_deer.md: centre error and success on OTB's Deer (otb/deer in the data folder; skipped
  with a reason when absent).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import cv2
import numpy as np

from experiments.common import experiment_parser, optional_data, pyplot, save_figure, write_table
from servo.geometry.camera import CameraModel
from servo.interfaces import CameraFrame, Detection, TrackStatus
from servo.tracking import CueTracker
from servo.tracking.tracker import COLOUR_FILL

METHODS = ("RF", "RF-paper", "AF", "colour", "motion", "ssd", "correlation")
LABELS = {"RF": "RF", "RF-paper": "RF (paper's cues)", "AF": "AF", "colour": "Color",
          "motion": "Diff", "ssd": "SSD", "correlation": "Correlation"}  # fmt: skip
PAPER_RF = "RF-paper"  # response fusion of [004 §4]'s four cues alone, no correlation filter


def cue_tracker(method: str, weighting: str = "texture", **kwargs) -> CueTracker:
    """The project's cue tracker for a method name of the experiments: a CueTracker
    method, or PAPER_RF (RF with ``correlation=False``)."""
    if method == PAPER_RF:
        return CueTracker("RF", weighting, correlation=False, **kwargs)
    return CueTracker(method, weighting, **kwargs)


ATTENTION = 1.5  # window of attention = reported box x this (the CueTracker's margin)
GRACE_FRAMES = 10


def opencv_peers() -> dict:
    peers = {"MIL": cv2.TrackerMIL_create}
    legacy = getattr(cv2, "legacy", None)
    for name in ("CSRT", "KCF"):
        make = getattr(cv2, f"Tracker{name}_create", None) or getattr(
            legacy, f"Tracker{name}_create", None
        )
        if make is not None:
            peers[name] = make
    return peers


def frame_of(image: np.ndarray, t: float) -> CameraFrame:
    h, w = image.shape[:2]
    return CameraFrame("hand", image, CameraModel.from_fovy(1.0, w, h), np.eye(4), t)


def run_cue_tracker(
    method: str,
    frames,
    box0,
    weighting: str = "texture",
    coalitions=None,
    colour_fill: float = COLOUR_FILL,
):
    """Positions (N, 2), boxes (N, 4) and per-frame update times [s].

    colour_fill: CueTracker's (response fusion's colour approval with its gaps closed).

    coalitions: a list to append, per frame, response fusion's winning coalition (the
    names of the cues approving of most winning pixels, "+"-joined; "" when no
    measurement was fused), frame 0 included as ""."""
    tracker = cue_tracker(method, weighting, colour_fill=colour_fill)
    track = tracker.start(frame_of(frames[0], 0.0), Detection("target", tuple(box0), 2.0))
    pos, boxes, times = [track.position], [track.window], []
    if coalitions is not None:
        coalitions.append("")
    for k in range(1, len(frames)):
        f = frame_of(frames[k], 0.04 * k)
        t0 = time.perf_counter()
        track = tracker.update(f)
        times.append(time.perf_counter() - t0)
        pos.append(track.position if track.status is not TrackStatus.LOST else np.full(2, np.nan))
        boxes.append(track.window)
        if coalitions is not None:
            coalitions.append(coalition(tracker))
    return np.array(pos), np.array(boxes, float), np.array(times)


def coalition(tracker: CueTracker) -> str:
    """The cues that approve of most of response fusion's last winning pixels."""
    if tracker.winners is None:
        return ""
    return "+".join(
        name
        for name, approved in zip(tracker.names, tracker.approvals, strict=True)
        if approved[tracker.winners].mean() > 0.5
    )


def coalition_table(records: list[dict]) -> str:
    """Markdown: per configuration and coalition, its share of RF's fused in-view frames
    and the RMS error [px] of the track in them. records: {"config", "coalition",
    "error"} per frame."""
    lines = [
        "| configuration | winning coalition | share of frames | RMS error [px] |",
        "|---|---|---|---|",
    ]
    for config in dict.fromkeys(r["config"] for r in records):
        rows = [r for r in records if r["config"] == config and np.isfinite(r["error"])]
        by = {}
        for r in rows:
            by.setdefault(r["coalition"], []).append(r["error"])
        for name, errors in sorted(by.items(), key=lambda kv: -len(kv[1])):
            e = np.asarray(errors)
            lines.append(
                f"| {config} | {name} | {100.0 * len(e) / len(rows):.0f} % | "
                f"{float(np.sqrt(np.mean(e**2))):.1f} |"
            )
    return "\n".join(lines) + "\n"


def run_opencv(make, frames, box0):
    tracker = make()
    bgr = [np.ascontiguousarray(f[..., ::-1]) for f in frames]
    tracker.init(bgr[0], tuple(int(round(v)) for v in box0))
    pos, boxes, times = [], [], []
    x, y, w, h = box0
    pos.append([x + w / 2, y + h / 2])
    boxes.append(list(box0))
    for k in range(1, len(frames)):
        t0 = time.perf_counter()
        ok, b = tracker.update(bgr[k])
        times.append(time.perf_counter() - t0)
        if ok:
            x, y, w, h = b
            pos.append([x + w / 2, y + h / 2])
            boxes.append([x, y, w, h])
        else:
            pos.append([np.nan, np.nan])
            boxes.append(boxes[-1])
    return np.array(pos, float), np.array(boxes, float), np.array(times)


def inside_window(boxes, centre):
    """(N,) bool: the target's centre (N, 2) [px] inside the window of attention, the
    reported box (N, 4) (u0, v0, w, h) grown by ATTENTION about its centre."""
    c = boxes[:, :2] + boxes[:, 2:] / 2
    half = ATTENTION * boxes[:, 2:] / 2
    return np.all(np.abs(centre - c) <= half, axis=1)


def kept_until_first_exit(boxes, centre, visible) -> bool:
    """[004 Table 2]'s test on the frames before the target first leaves the view only: every
    sequence has it leave, so a tracker without re-detection (OpenCV's) can pass this
    and not the whole sequence; what it shows is whether it kept the target through
    what comes before the exit (the occlusion and the distractor's pass begin
    there)."""
    gone = np.flatnonzero(~np.asarray(visible, bool))
    end = int(gone[0]) if len(gone) else len(visible)
    return bool(np.all(inside_window(boxes, centre)[:end]))


def score(pos, boxes, centre, visible):
    """(rms error, error std, success, per-frame error, share of the frames in view
    without an estimate) over the frames in view."""
    err = np.linalg.norm(pos - centre, axis=1)
    err_in_view = np.where(visible, err, np.nan)
    # Window of attention test, except just after the target re-enters the view.
    reentry = np.zeros(len(visible), bool)
    for k in range(1, len(visible)):
        if visible[k] and not visible[k - 1]:
            reentry[k : k + GRACE_FRAMES] = True
    inside = inside_window(boxes, centre)
    judged = visible & ~reentry
    success = bool(np.all(inside[judged]))
    e = err_in_view[np.isfinite(err_in_view)]
    lost_share = float(np.mean(~np.isfinite(err_in_view[visible])))
    rms = float(np.sqrt(np.mean(e**2))) if len(e) else np.nan
    return rms, float(np.std(e)) if len(e) else np.nan, success, err_in_view, lost_share


def evaluate_sequences(
    runs: int, n_frames: int, out: Path, colour_fill: float = COLOUR_FILL, first_seed: int = 0
) -> dict:
    """Seeds first_seed .. first_seed + runs - 1, seed i of configuration i mod 3."""
    from envs.tasks.tracking import CONFIGURATIONS, render_sequence

    peers = opencv_peers()
    methods = list(METHODS) + list(peers)
    results = {c: {m: [] for m in methods} for c in CONFIGURATIONS}
    times = {m: [] for m in methods}
    coalitions: list[dict] = []
    example = None
    for n, i in enumerate(range(first_seed, first_seed + runs)):
        config = CONFIGURATIONS[i % len(CONFIGURATIONS)]
        seq = render_sequence(config, seed=i, n_frames=n_frames)
        box0 = seq.target_box[0]
        curves = {}
        for m in methods:
            names: list[str] = []
            if m in peers:
                pos, boxes, t = run_opencv(peers[m], seq.frames, box0)
            else:
                pos, boxes, t = run_cue_tracker(
                    m, seq.frames, box0, coalitions=names, colour_fill=colour_fill
                )
            rms, std, ok, err, lost = score(pos, boxes, seq.centre, seq.visible)
            if m == "RF":
                coalitions += [
                    {"config": config, "coalition": n, "error": e}
                    for n, e, v in zip(names, err, seq.visible, strict=True)
                    if n and v
                ]
            results[config][m].append(
                {
                    "seed": i,
                    "rms": rms,
                    "std": std,
                    "success": ok,
                    "lost_share": lost,
                    "in_view": int(np.sum(seq.visible)),
                    "kept_until_exit": kept_until_first_exit(boxes, seq.centre, seq.visible),
                }
            )
            times[m].extend(t.tolist())
            curves[m] = err
        if example is None and config == "static_sensor":
            example = (seq, curves)
        print(
            f"run {n + 1}/{runs} (seed {i}) {config}: "
            + " ".join(
                f"{m}={'ok' if results[config][m][-1]['success'] else 'fail'}" for m in methods
            ),
            flush=True,
        )
    return {
        "results": results,
        "times": times,
        "example": example,
        "methods": methods,
        "coalitions": coalitions,
    }


def _mean_over_runs(runs: list[dict], key: str):
    """The mean of the runs' finite ``key`` (rounded to 0.1), or "failed" when none is."""
    values = [r[key] for r in runs if np.isfinite(r[key])]
    return round(float(np.mean(values)), 1) if values else "failed"


def write_tables(data: dict, out: Path) -> dict:
    results, methods = data["results"], data["methods"]
    configs = list(results)
    rows1 = []
    for m in methods:
        row = {"method": LABELS.get(m, m)}
        every = [r for c in configs for r in results[c][m]]
        for name, runs in [*((c, results[c][m]) for c in configs), ("all", every)]:
            row[f"{name} mse"] = _mean_over_runs(runs, "rms")
            row[f"{name} std"] = _mean_over_runs(runs, "std")
        # the errors are over the frames with an estimate: how many those are
        n_view = sum(r["in_view"] for r in every)
        n_est = sum((1.0 - r["lost_share"]) * r["in_view"] for r in every)
        row["estimated %"] = round(100.0 * n_est / max(n_view, 1), 1)
        rows1.append(row)
    rows2 = []
    for m in methods:
        runs = [r for c in configs for r in results[c][m]]
        n_ok = sum(r["success"] for r in runs)
        rows2.append(
            {
                "method": LABELS.get(m, m),
                "success": n_ok,
                "failure": len(runs) - n_ok,
                "%": round(100.0 * n_ok / len(runs), 1),
                "kept until the first exit": sum(r["kept_until_exit"] for r in runs),
            }
        )
    rows2.sort(key=lambda r: -r["success"])
    for name, rows in (("table1", rows1), ("table2", rows2)):
        write_table(rows, out, name)
    timing = {
        LABELS.get(m, m): {
            "median_ms": round(1000 * float(np.median(t)), 3),
            "p95_ms": round(1000 * float(np.percentile(t, 95)), 3),
        }
        for m, t in data["times"].items()
        if t
    }
    (out / "timings.json").write_text(json.dumps(timing, indent=2) + "\n")
    (out / "coalitions.md").write_text(coalition_table(data["coalitions"]))
    return {"table1": rows1, "table2": rows2, "timings": timing}


def plot_example(example, out: Path) -> None:
    plt = pyplot()

    seq, curves = example
    fig, ax = plt.subplots(figsize=(9, 4))
    for m, err in curves.items():
        ax.plot(err, label=LABELS.get(m, m), lw=1.5 if m in ("RF", "AF") else 1.0)
    ax.set_xlabel("frame")
    ax.set_ylabel("error [px]")
    ax.set_ylim(0, 100)
    ax.set_title(f"{seq.configuration}, seed {seq.seed}: occlusion, distractor, out of view")
    ax.legend(ncol=4)
    save_figure(fig, out / "fig8.png", dpi=100)


def otb_deer(out: Path, folder: Path | None) -> str:
    """Centre error and success of every method on OTB's Deer (``folder``: its frames and
    groundtruth_rect.txt), written to otb_deer.md; skipped when ``folder`` is None."""
    if folder is None or not folder.is_dir():
        text = f"skipped: {folder or 'otb/deer'} is absent\n"
        (out / "otb_deer.md").write_text(text)
        return text
    files = sorted(p for p in folder.rglob("*.jpg"))
    gt = np.loadtxt(folder / "groundtruth_rect.txt", delimiter=",")
    scale = 320.0 / 704.0
    frames = [cv2.resize(cv2.imread(str(p))[..., ::-1], (320, round(400 * scale))) for p in files]
    gt = gt * scale
    centre = gt[:, :2] + gt[:, 2:] / 2
    visible = np.ones(len(frames), bool)
    lines = [
        "| method | mean centre error [px] | success (centre in window, all frames) | "
        "median ms/frame |",
        "|---|---|---|---|",
    ]
    peers = opencv_peers()
    for m in list(METHODS) + list(peers):
        if m in peers:
            pos, boxes, t = run_opencv(peers[m], frames, gt[0])
        else:
            pos, boxes, t = run_cue_tracker(m, frames, gt[0])
        rms, _, ok, err, _ = score(pos, boxes, centre, visible)
        mean_err = float(np.nanmean(err))
        lines.append(
            f"| {LABELS.get(m, m)} | {mean_err:.1f} | {'yes' if ok else 'no'} | "
            f"{1000 * np.median(t):.2f} |"
        )
    text = f"OTB Deer, {len(frames)} frames resized to 320 wide\n\n" + "\n".join(lines) + "\n"
    (out / "otb_deer.md").write_text(text)
    return text


def main() -> None:
    ap = experiment_parser(
        "tracking_cues", __doc__, "3 runs of 90 frames", out="runs/tracking",
        seed_help="seeds seed .. seed + runs - 1 (the thresholds were chosen on 100)",
        seed_aliases=("--first-seed",),
    )  # fmt: skip
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--frames", type=int, default=150)
    ap.add_argument(
        "--colour-fill",
        type=float,
        default=COLOUR_FILL,
        help="response fusion's colour approval with gaps shorter than this share of the "
        f"target's size closed (CueTracker(colour_fill=...); default {COLOUR_FILL}, 0: off)",
    )
    ap.add_argument("--otb", type=Path, default=None, help="OTB's Deer (default: otb/deer)")
    args = ap.parse_args()
    if args.quick:
        args.runs, args.frames = 3, 90
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    data = evaluate_sequences(args.runs, args.frames, out, args.colour_fill, args.seed)
    tables = write_tables(data, out)
    if data["example"] is not None:
        plot_example(data["example"], out)
    print((out / "table1.md").read_text())
    print((out / "table2.md").read_text())
    print(json.dumps(tables["timings"], indent=2))
    print(otb_deer(out, optional_data(args.otb, "otb", "deer")))


if __name__ == "__main__":
    main()
