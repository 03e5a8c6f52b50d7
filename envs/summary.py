"""An evaluation's summary: success rate and its interval, failures, timings, audits.

:func:`summarise` turns the episode records of a run (envs.evaluate) into its
summary, :func:`format_summary` prints it, :func:`plot_outcomes` draws it.
"""

from __future__ import annotations

import math
from collections import Counter
from pathlib import Path

import numpy as np


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """95 % Wilson score interval of a binomial proportion."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1 + z**2 / n
    centre = (p + z**2 / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z**2 / (4 * n**2)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def summarise(records: list[dict]) -> dict:
    n = len(records)
    successes = sum(1 for r in records if r["success"])
    failures = Counter(r["failure"] for r in records if not r["success"])
    phases = Counter(r.get("failure_phase") for r in records if not r["success"])
    wall = np.array([r["wall_time_s"] for r in records], float)
    sim = np.array([r.get("sim_time_s", np.nan) for r in records], float)
    low, high = wilson_interval(successes, n)
    extra = {}
    parts = [r["wall_time_by_part_s"] for r in records if r.get("wall_time_by_part_s")]
    if parts:  # fetch: the median wall time [s] per part of an episode
        extra["wall_time_by_part_s"] = {
            k: round(float(np.median([p.get(k, 0.0) for p in parts])), 4) for k in parts[0]
        }
    oks = [r for r in records if r.get("model_track_ok") is not None]
    if oks:  # fetch: of the model tracker's OK reports, the share wrong (envs.status_audit)
        ok = sum(r["model_track_ok"] for r in oks)
        wrong = sum(r["model_track_ok_wrong"] for r in oks)
        extra["model_track_ok"] = {"reports": ok, "wrong": wrong, "share_wrong": wrong / max(ok, 1)}
    latencies = [r["latency_s"] for r in records if r.get("latency_s") is not None]
    if latencies:  # slip runs: detection latency after the true 1 cm [s]
        extra["latency_s"] = {
            "median": float(np.median(latencies)),
            "p95": float(np.percentile(latencies, 95)),
            "max": float(np.max(latencies)),
        }
    handovers = [r for r in records if "closest_base_to_person_m" in r]
    if handovers:  # hand-over: safety, the release and the human tracker
        extra["handover"] = _handover_summary(handovers)
    return {
        **extra,
        "episodes": n,
        "successes": successes,
        "success_rate": successes / n if n else 0.0,
        "ci95": [low, high],
        "failures": dict(sorted(failures.items())),
        "failure_phases": {str(k): v for k, v in sorted(phases.items(), key=str)},
        "wall_time_s": {
            "median": float(np.median(wall)) if n else None,
            "p95": float(np.percentile(wall, 95)) if n else None,
        },
        "sim_time_s": {
            "median": float(np.nanmedian(sim)) if n and np.isfinite(sim).any() else None
        },
        "seeds": sorted(r["seed"] for r in records),
    }


def _handover_summary(records: list[dict]) -> dict:
    """The closest approach of the base to the person over all episodes [m], the episodes
    with a robot-person contact, the release's gap to the palm [m] and time from the
    reach [s], and the human tracker's palm error [m] and delivered rate [Hz] (medians
    over the episodes that have them)."""

    def values(key: str) -> list[float]:
        return [r[key] for r in records if r.get(key) is not None]

    def median(key: str) -> float | None:
        v = values(key)
        return float(np.median(v)) if v else None

    closest = values("closest_base_to_person_m")
    gaps = values("release_gap_m")
    return {
        "closest_base_to_person_m": float(np.min(closest)) if closest else None,
        "episodes_with_contact": sum(1 for r in records if r.get("robot_person_contacts")),
        "release_gap_m_median": median("release_gap_m"),
        "release_gap_m_max": float(np.max(gaps)) if gaps else None,
        "reach_to_release_s_median": median("reach_to_release_s"),
        "palm_error_m_median": median("palm_error_median_m"),
        "human_tracker_rate_hz_median": median("human_tracker_rate_hz"),
    }


def format_summary(summary: dict) -> str:
    lo, hi = summary["ci95"]
    rows = [
        ("episodes", str(summary["episodes"])),
        ("successes", str(summary["successes"])),
        (
            "success rate",
            f"{100 * summary['success_rate']:.1f} %  (95 % CI {100 * lo:.1f}-{100 * hi:.1f} %)",
        ),
        (
            "wall time / episode",
            f"median {summary['wall_time_s']['median']:.1f} s, "
            f"p95 {summary['wall_time_s']['p95']:.1f} s"
            if summary["episodes"]
            else "-",
        ),
    ]
    if "wall_time_by_part_s" in summary:
        by_part = summary["wall_time_by_part_s"]
        rows.append(
            ("  of which (median)", ", ".join(f"{k} {v:.2f} s" for k, v in by_part.items()))
        )
    if "model_track_ok" in summary:
        audit = summary["model_track_ok"]
        rows.append(
            (
                "model tracker OK",
                f"{audit['reports']} reports, {audit['wrong']} beyond 1 cm or 5° of the truth "
                f"({100 * audit['share_wrong']:.2f} %)",
            )
        )
    if "latency_s" in summary:
        lat = summary["latency_s"]
        rows.append(
            (
                "slip detection latency",
                f"median {lat['median']:.2f} s, p95 {lat['p95']:.2f} s, max {lat['max']:.2f} s",
            )
        )
    if "handover" in summary:
        h = summary["handover"]

        def cm(x):
            return "-" if x is None else f"{100 * x:.1f} cm"

        rows += [
            (
                "closest base-person",
                f"{cm(h['closest_base_to_person_m'])} (bumper to trunk or legs, all episodes); "
                f"{h['episodes_with_contact']} episodes with a robot-person contact",
            ),
            (
                "release",
                f"gap to the palm median {cm(h['release_gap_m_median'])}, max "
                f"{cm(h['release_gap_m_max'])}; reach to release median "
                + (
                    "-"
                    if h["reach_to_release_s_median"] is None
                    else f"{h['reach_to_release_s_median']:.1f} s"
                ),
            ),
            (
                "human tracker",
                f"palm error median {cm(h['palm_error_m_median'])}, delivered "
                + (
                    "-"
                    if h["human_tracker_rate_hz_median"] is None
                    else f"{h['human_tracker_rate_hz_median']:.1f} Hz"
                ),
            ),
        ]
    rows += [(f"failure: {k}", str(v)) for k, v in summary["failures"].items()]
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)


def plot_outcomes(records: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    counts = Counter("success" if r["success"] else r["failure"] for r in records)
    labels = sorted(counts, key=lambda k: (k != "success", k))
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.5))
    ax1.bar(
        labels,
        [counts[k] for k in labels],
        color=["tab:green" if k == "success" else "tab:red" for k in labels],
    )
    ax1.set_ylabel("episodes")
    ax1.set_title(f"outcomes ({len(records)} episodes)")
    ax1.tick_params(axis="x", rotation=30)
    ax2.hist([r["wall_time_s"] for r in records], bins=20, color="tab:blue")
    ax2.set_xlabel("wall time per episode [s]")
    ax2.set_ylabel("episodes")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


# ------------------------------------------------------------------ running
