"""The scorecard: fetch success per perception configuration, and each module's figures.

``servo scorecard --episodes 100 --out DIR`` runs ``servo eval fetch`` on the same
seeds for all-oracle, all-vision and each module alone on vision (the others
oracles) — the ablation that says which module costs the mission what — each in
its own resumable run folder ``DIR/<row>/``, then writes ``DIR/scorecard.md`` and
``DIR/scorecard.png``: success with its 95 % Wilson interval, the failure reasons,
the median episode wall time and, in the loop, the median error of the object
pose the alignment started from. The second table puts each perception module's
figure from its own evaluation (the command that measures it, the docs page that
holds its table) beside its paper's.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from envs.evaluate import RECORDS, evaluate, read_records

ROWS = {
    "all oracle": "oracle",
    "all vision": "vision",
    "detector alone in vision": "detector=vision",
    "2-D tracker alone in vision": "tracker=vision",
    "pose initialiser alone in vision": "pose_init=vision",
    "model tracker alone in vision": "model_tracker=vision",
}
SCORECARD_SEED_START = 10_000  # settings were chosen on seeds 0-199; these were never used
# Each module's figure from its own evaluation, with the command that measures it and
# the page that holds its table, beside the paper's figure.
MODULE_FIGURES = (
    ("detector (view-based SVM)", "F1 0.962, false 'found' 0.8 % (200 held-out scenes)",
     "[004 §3.1], [004 Fig. 2]: shown on examples, no rate given",
     "python -m experiments.recognition --scenes 200 --out runs/recognition", "recognition.md"),
    ("2-D tracker (response fusion)", "27 of 30 sequences kept, 5.0 px RMS",
     "[004 Table 2]: response fusion 27 of 30",
     "python -m experiments.tracking_cues --runs 30 --out runs/tracking", "tracking_2d.md"),
    ("pose initialiser (eigenspace + edges)", "90.5 % within 2 cm / 15° (mission grid)",
     "[004 §5.2]: a coarse pose for the tracker to refine; no figure",
     "python -m experiments.pose_init --grids dense,mission --held-out mission --views 30 "
     "--out runs/pose_init_mission", "pose_init.md"),
    ("model tracker (edges, 6-DOF)", "p95 <= 1.03 % of the distance, <= 1.25°; ~12 ms / frame",
     "[004 §5.3]: shown on sequences; no error figure",
     "python -m experiments.model_tracking --seeds 6 --frames 100 --out runs/model_tracking",
     "model_tracking.md"),
)  # fmt: skip


def _pose_error(records: list[dict]) -> str:
    """Median object pose error at the alignment, mm / deg, over the episodes that had one."""
    m = [r["object_pose_error_m"] for r in records if r.get("object_pose_error_m") is not None]
    d = [r["object_pose_error_deg"] for r in records if r.get("object_pose_error_deg") is not None]
    if not m:
        return "-"
    return f"{1000 * np.median(m):.1f} mm / {np.median(d):.2f}°"


def _failures(summary: dict) -> str:
    """The summary's failure counts by reason, as one cell."""
    return ", ".join(f"{k} {v}" for k, v in summary["failures"].items()) or "none"


def scorecard(
    out_dir: str | Path,
    episodes: int = 100,
    seed_start: int = SCORECARD_SEED_START,
    workers: int = 1,
    backend: str = "local",
    ray_address: str | None = None,
    progress: bool = True,
    report=None,
) -> dict:
    """Run (or resume) every row's evaluation; write scorecard.md and scorecard.png;
    return row -> summary."""
    out = Path(out_dir)
    summaries = {}
    for row, perception in ROWS.items():
        if report is not None:
            report(f"scorecard: {row} ({perception}), {episodes} episodes")
        folder = out / perception.replace("=", "_")
        summaries[row] = evaluate(
            folder, episodes, seed_start, workers, backend, perception,
            ray_address=ray_address, progress=progress, report=report,
        )  # fmt: skip
        summaries[row]["folder"] = str(folder)
    (out / "scorecard.md").write_text(scorecard_markdown(summaries, episodes, seed_start))
    plot_scorecard(summaries, out / "scorecard.png")
    return summaries


def scorecard_markdown(summaries: dict, episodes: int, seed_start: int) -> str:
    """The two tables as Markdown."""
    last = seed_start + episodes - 1
    lines = [
        f"# Scorecard: fetch, seeds {seed_start}–{last}",
        "",
        f"`servo scorecard --episodes {episodes} --seed-start {seed_start} --out DIR` "
        "(settings chosen on seeds 0–199).",
        "",
        "| perception | successes | 95 % CI | failures | median wall / episode | "
        "object pose error at the alignment (median) |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for row, s in summaries.items():
        records = [r for r in read_records(Path(s["folder"]) / RECORDS) if r["seed"] in s["seeds"]]
        lo, hi = s["ci95"]
        lines.append(
            f"| {row} (`{s['perception']}`) | {s['successes']} of {s['episodes']} | "
            f"{100 * lo:.1f}–{100 * hi:.1f} % | {_failures(s)} | "
            f"{s['wall_time_s']['median']:.1f} s | {_pose_error(records)} |"
        )
    lines += [
        "",
        "Each perception module in its own evaluation, beside its paper:",
        "",
        "| module | its evaluation | the paper | command | page |",
        "| --- | --- | --- | --- | --- |",
    ]
    for module, figure, paper, command, page in MODULE_FIGURES:
        lines.append(f"| {module} | {figure} | {paper} | `{command}` | [{page}]({page}) |")
    return "\n".join(lines) + "\n"


def plot_scorecard(summaries: dict, path: Path) -> None:
    """Success rate with its 95 % interval per row (a horizontal bar chart)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = list(summaries)
    rate = np.array([100 * summaries[r]["success_rate"] for r in rows])
    ci = np.array([[100 * c for c in summaries[r]["ci95"]] for r in rows])
    fig, ax = plt.subplots(figsize=(7, 0.5 * len(rows) + 1.2))
    y = np.arange(len(rows))[::-1]
    ax.barh(y, rate, color="tab:blue", alpha=0.7)
    error = np.clip([rate - ci[:, 0], ci[:, 1] - rate], 0.0, None)  # rounding at 0 % and 100 %
    ax.errorbar(rate, y, xerr=error, fmt="none", ecolor="k")
    ax.set_yticks(y, rows)
    ax.set_xlim(0, 100)
    ax.set_xlabel("fetch success [%] (95 % interval)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
