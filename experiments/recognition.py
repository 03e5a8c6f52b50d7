"""View-based SVM recognition [004 §3.1] on held-out rendered scenes.

    python -m experiments.recognition --out runs/recognition [--scenes 150] [--quick]

The configuration (features, verifier, threshold) was chosen on held-out
seed 1001; the figures are reported on seed 2002 by default.

Trains (or loads from the cache) every prop's classifier on the rendered
training scenes (envs.training.RecognitionTraining: 600 scenes at 0.4-3 m),
then renders held-out scenes (another seed): a random subset of the props on
the table (each present with probability 0.6), the camera 0.5-1.5 m from the
prop it aims at, lights scaled 0.45-1.3. In every scene every prop is
searched for, its classifier competing with all the others'. A prop counts as
present when it is at 0.5-1.5 m and at least 60 % visible; less visible or
farther views are ignored (a detection there is neither right nor wrong); a
prop not in the scene is absent. A detection is right when its box overlaps
the true box by IoU >= 0.5. Writes to --out:

- detections.csv: per scene and prop the state (present / ignored / absent),
  confidence, the rival that beat it, IoU, what lies under the window, found
  and right (written scene by scene; --resume skips the finished scenes);
- summary.md: precision, recall and F1 per prop and overall at the
  detector's threshold, false "found" on absent props, the confusion table,
  precision and recall against the threshold, timings (training with and
  without rendering, recognition per image for one prop and for all);
- calibration.png: empirical share of right windows against confidence,
  and the confidence histograms of right and wrong windows;
- example.png: detections with their confidences on a few scenes [004 Fig. 2];
- and, in summary.md, whether the fetch target is found in the first
  hand-camera frame of --fetch-starts fetch seeds (1.6-3.3 m away).
"""

from __future__ import annotations

import csv
import json
import time
from pathlib import Path

import numpy as np

from experiments.common import experiment_parser, markdown_grid, pyplot, report, save_figure
from servo.recognition import RecognitionConfig, SvmDetector, iou

PRESENT_VISIBLE = 0.6
PRESENT_DISTANCE_M = (0.5, 1.5)
FIELDS = [
    "scene", "label", "state", "distance_m", "visible", "confidence", "rival",
    "iou", "under_window", "found", "right",
]  # fmt: skip


def _state(scenes, i: int, label: str) -> str:
    if label not in scenes.boxes[i]:
        return "absent"
    d, v = scenes.distance_m[i][label], scenes.visible[i][label]
    lo, hi = PRESENT_DISTANCE_M
    return "present" if v >= PRESENT_VISIBLE and lo <= d <= hi else "ignored"


def evaluate_scene(detector: SvmDetector, scenes, i: int, labels: list[str]) -> list[dict]:
    """One row per label: the detector's best window in scene i, judged."""
    cands = detector.candidates(scenes.images[i], labels, labels)
    rows = []
    for label in labels:
        c = cands[label]
        truth = scenes.boxes[i].get(label)
        overlap = iou(c.box, truth) if truth is not None else 0.0
        under, best = "background", 0.0
        for other, box in scenes.boxes[i].items():
            o = iou(c.box, box)
            if o >= 0.5 and o > best:
                under, best = other, o
        found = c.rival is None and c.confidence >= detector.config.threshold
        rows.append(
            {
                "scene": i,
                "label": label,
                "state": _state(scenes, i, label),
                "distance_m": round(scenes.distance_m[i].get(label, float("nan")), 3),
                "visible": round(scenes.visible[i].get(label, 0.0), 3),
                "confidence": round(c.confidence, 4),
                "rival": c.rival or "",
                "iou": round(overlap, 3),
                "under_window": under,
                "found": int(found),
                "right": int(overlap >= 0.5),
            }
        )
    return rows


def scores(rows: list[dict], threshold: float) -> dict:
    """Precision, recall, F1 and false-found share at a confidence threshold."""

    def found(r: dict) -> bool:
        return r["rival"] == "" and float(r["confidence"]) >= threshold

    # Found on a present prop: right (IoU >= 0.5) or a false positive; found
    # on an absent prop: a false positive; ignored views count neither way.
    tp = sum(1 for r in rows if r["state"] == "present" and found(r) and int(r["right"]))
    fp = sum(1 for r in rows if r["state"] != "ignored" and found(r) and not int(r["right"]))
    present = sum(1 for r in rows if r["state"] == "present")
    absent = [r for r in rows if r["state"] == "absent"]
    p = tp / max(tp + fp, 1)
    rc = tp / max(present, 1)
    return {
        "precision": round(p, 3),
        "recall": round(rc, 3),
        "f1": round(2 * p * rc / max(p + rc, 1e-9), 3),
        "false_found_absent": round(sum(map(found, absent)) / max(len(absent), 1), 3),
        "present": present,
        "absent": len(absent),
    }


def confusion(rows: list[dict], labels: list[str], threshold: float) -> list[list]:
    """Rows: the prop asked for (present, or absent); columns: what was found."""
    cols = [*labels, "background", "not found"]
    table = []
    for label in labels:
        for state in ("present", "absent"):
            counts = dict.fromkeys(cols, 0)
            for r in rows:
                if r["label"] != label or r["state"] != state:
                    continue
                ok = r["rival"] == "" and float(r["confidence"]) >= threshold
                counts["not found" if not ok else r["under_window"]] += 1
            table.append([f"{label} ({state})", *[counts[c] for c in cols]])
    return [["asked for", *cols], *table]


def plot(rows: list[dict], out: Path, threshold: float) -> None:
    plt = pyplot()

    judged = [r for r in rows if r["state"] != "ignored" and r["rival"] == ""]
    conf = np.array([float(r["confidence"]) for r in judged])
    right = np.array([r["state"] == "present" and bool(int(r["right"])) for r in judged], bool)
    edges = np.arange(-1.5, 3.01, 0.25)
    centres, share, counts = [], [], []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        m = (conf >= lo) & (conf < hi)
        if m.sum() >= 3:
            centres.append((lo + hi) / 2)
            share.append(right[m].mean())
            counts.append(int(m.sum()))
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    axes[0].plot(centres, share, "o-")
    axes[0].axvline(threshold, color="grey", ls=":", label=f"threshold {threshold}")
    axes[0].axvline(1.0, color="k", ls="--", lw=0.8, label="margin ([004 Fig. 2]: > 1 positive)")
    axes[0].set_xlabel("confidence (SVM decision / margin)")
    axes[0].set_ylabel("share of windows that are the prop")
    axes[0].set_ylim(-0.02, 1.02)
    axes[0].legend(loc="lower right", fontsize=8)
    axes[1].hist(conf[right], bins=edges, alpha=0.6, label="the prop")
    axes[1].hist(conf[~right], bins=edges, alpha=0.6, label="not the prop")
    axes[1].set_xlabel("confidence")
    axes[1].set_ylabel("windows")
    axes[1].legend(fontsize=8)
    save_figure(fig, out / "calibration.png", dpi=120)


def example(detector: SvmDetector, scenes, labels: list[str], out: Path, n: int = 4) -> None:
    import cv2

    tiles = []
    for i in range(min(n, len(scenes.images))):
        img = scenes.images[i].copy()
        for label, c in detector.candidates(img, labels, labels).items():
            if c.rival is not None or c.confidence < detector.config.threshold:
                continue
            u0, v0, w, h = (int(round(x)) for x in c.box)
            colour = (0, 255, 0) if c.confidence >= 1.0 else (255, 200, 0)
            cv2.rectangle(img, (u0, v0), (u0 + w, v0 + h), colour, 1)
            cv2.putText(
                img, f"{label} {c.confidence:.2f}", (u0, max(8, v0 - 2)),
                cv2.FONT_HERSHEY_SIMPLEX, 0.3, colour, 1, cv2.LINE_AA,
            )  # fmt: skip
        tiles.append(img)
    grid = (
        np.hstack(tiles)
        if len(tiles) <= 2
        else np.vstack(
            [np.hstack(tiles[k : k + 2]) for k in range(0, len(tiles) - len(tiles) % 2, 2)]
        )
    )
    cv2.imwrite(str(out / "example.png"), cv2.cvtColor(grid, cv2.COLOR_RGB2BGR))


def timings(detector: SvmDetector, scenes, labels: list[str], n: int = 20) -> dict:
    from servo.interfaces import CameraFrame

    one, every = [], []
    for i in range(min(n, len(scenes.images))):
        img = scenes.images[i]
        frame = CameraFrame("hand", img, scenes.camera, np.eye(4), 0.0)
        t0 = time.perf_counter()
        detector.detect(frame, labels[i % len(labels)])
        one.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        detector.candidates(img, labels, labels)
        every.append(time.perf_counter() - t0)
    return {
        "detect_one_prop_ms_median": round(1000 * float(np.median(one)), 1),
        "detect_one_prop_ms_p95": round(1000 * float(np.percentile(one, 95)), 1),
        "all_props_ms_median": round(1000 * float(np.median(every)), 1),
    }


def fetch_starts(detector: SvmDetector, n: int, target: str = "rice_package") -> dict:
    """The first hand-camera frame of fetch seeds 0..n-1 (target 1.6-3.3 m away): is the
    target found, with a box overlapping its true box by IoU >= 0.5?"""
    from envs import oracles
    from envs.sim import Simulation
    from envs.tasks.fetch import FetchTaskConfig, fetch_scene

    found = right = 0
    heights = []
    for seed in range(n):
        sim = Simulation(fetch_scene(FetchTaskConfig(target=target), seed), ("hand",))
        frame = sim.reset(seed).frames["hand"]
        truth = oracles.OracleDetector(sim).detect(frame, target)
        d = detector.detect(frame, target)
        found += d is not None
        right += d is not None and truth is not None and iou(d.window, truth.window) >= 0.5
        if truth is not None:
            heights.append(truth.window[3])
        sim.close()
    return {
        "seeds": n,
        "found": int(found),
        "right_box": int(right),
        "target_height_px": [round(float(min(heights)), 1), round(float(max(heights)), 1)]
        if heights
        else [],
    }


def main() -> None:
    ap = experiment_parser(
        "recognition", __doc__, "40 training scenes, 6 held-out, 2 fetch starts", seed=2002,
        seed_help="held-out scenes' seed (1001 served for tuning)",
    )  # fmt: skip
    ap.add_argument("--scenes", type=int, default=150, help="held-out scenes")
    ap.add_argument("--retrain", action="store_true", help="ignore the cache (times training)")
    ap.add_argument(
        "--workers", type=int, default=None, help="training processes (default: one per core)"
    )
    ap.add_argument("--resume", action="store_true", help="keep the scenes already judged")
    ap.add_argument(
        "--fetch-starts", type=int, default=25, help="fetch seeds whose first frame is searched"
    )
    args = ap.parse_args()
    from envs.tasks.recognition import render_recognition_scenes
    from envs.training import RecognitionTraining, default_workers, load_or_train_recognition

    if args.workers is None:
        args.workers = default_workers()

    args.out.mkdir(parents=True, exist_ok=True)
    data = RecognitionTraining(scenes=40) if args.quick else RecognitionTraining()
    n_scenes = 6 if args.quick else args.scenes
    log: list[str] = []

    def note(message: str) -> None:
        log.append(message)
        print(message, flush=True)

    t0 = time.perf_counter()
    templates = load_or_train_recognition(
        data=data, rebuild=args.retrain, log=note, workers=args.workers
    )
    t_ready = time.perf_counter() - t0
    labels = list(templates)
    detector = SvmDetector(templates, config=RecognitionConfig())
    t0 = time.perf_counter()
    scenes = render_recognition_scenes(n_scenes, args.seed, PRESENT_DISTANCE_M, present=0.6)
    t_render_test = time.perf_counter() - t0

    path = args.out / "detections.csv"
    rows: list[dict] = []
    if args.resume and path.exists():
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    done = {int(r["scene"]) for r in rows}
    with open(path, "a" if done else "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=FIELDS)
        if not done:
            writer.writeheader()
        for i in range(n_scenes):
            if i in done:
                continue
            new = evaluate_scene(detector, scenes, i, labels)
            writer.writerows(new)
            f.flush()  # a killed run keeps every finished scene
            rows += new
    threshold = detector.config.threshold
    overall = scores(rows, threshold)
    per_prop = [["prop", "precision", "recall", "f1", "false found (absent)", "present", "absent"]]
    for label in labels:
        s = scores([r for r in rows if r["label"] == label], threshold)
        per_prop.append([label, s["precision"], s["recall"], s["f1"], s["false_found_absent"],
                         s["present"], s["absent"]])  # fmt: skip
    per_prop.append(["all", *[overall[k] for k in ("precision", "recall", "f1",
                     "false_found_absent", "present", "absent")]])  # fmt: skip
    sweep = [["threshold", "precision", "recall", "f1", "false found (absent)"]]
    for thr in (0.0, 0.25, 0.5, 0.75, 1.0, 1.5):
        s = scores(rows, thr)
        sweep.append([thr, s["precision"], s["recall"], s["f1"], s["false_found_absent"]])
    times = timings(detector, scenes, labels)
    starts = fetch_starts(detector, 2 if args.quick else args.fetch_starts)
    train_s = {t.label: round(t.train_seconds, 2) for t in templates.values()}
    render_s = [m for m in log if "rendered in" in m]
    md = [
        "# View-based SVM recognition on held-out rendered scenes",
        "",
        f"{n_scenes} held-out scenes (seed {args.seed}), camera 0.5-1.5 m from the prop it "
        f"aims at; training: {data.scenes} scenes (seed {data.seed}) at "
        f"{data.distance_m[0]}-{data.distance_m[1]} m. Present: at 0.5-1.5 m and >= 60 % "
        f"visible. Threshold {threshold}.",
        "",
        "## Precision, recall, F1",
        "",
        *markdown_grid(per_prop),
        "",
        "## Against the threshold",
        "",
        *markdown_grid(sweep),
        "",
        "## Confusion (what lies under the window found; 'not found': below the threshold "
        "or another prop's classifier more confident)",
        "",
        *markdown_grid(confusion(rows, labels, threshold)),
        "",
        "## Timings",
        "",
        f"- training per prop (features, SVMs, mining, box regression; rendering excluded): "
        f"{json.dumps(train_s)} s"
        + (f" with {args.workers} worker process(es)" if render_s else " (read from the cache)"),
        f"- rendering the training scenes: {render_s[0] if render_s else 'cached'}",
        f"- models ready (cache or training) in {t_ready:.1f} s; held-out scenes rendered in "
        f"{t_render_test:.1f} s",
        f"- recognition per 320 x 240 image: {json.dumps(times)}",
        "",
        "## The fetch mission's first frame (the target 1.6-3.3 m away)",
        "",
        f"{json.dumps(starts)}",
        "",
    ]
    report(args.out, "summary.md", "\n".join(md))
    plot(rows, args.out, threshold)
    example(detector, scenes, labels, args.out)


if __name__ == "__main__":
    main()
