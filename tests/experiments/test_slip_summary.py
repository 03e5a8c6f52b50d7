"""The slip experiment's summary counts what the records say."""

from __future__ import annotations

from experiments import slip


def _record(scenario, seed, failure=None, latency=None, true_slip=None, detected=None, **kw):
    return {
        "scenario": scenario, "seed": seed, "success": failure is None, "failure": failure,
        "latency_s": latency, "true_slip_s": true_slip, "detected_s": detected,
        "max_est_mm": kw.get("est", 2.0), "max_monitor_mm": kw.get("mon", 1.5),
        "max_true_mm": kw.get("true", 0.5), "placed": kw.get("placed", False),
        "place_error_mm": kw.get("place", 1.0), "wall_time_s": 10.0,
    }  # fmt: skip


def test_summary_counts_detections_false_alarms_and_latencies():
    records = [
        _record("stable", 0, placed=True, mon=3.0),
        _record("stable", 1, failure="false_alarm", detected=5.0, mon=8.0),
        _record("pull", 0, latency=0.12, true_slip=9.0, detected=9.12),
        _record("pull", 1, latency=0.2, true_slip=9.0, detected=9.2),
        _record("pull", 2, failure="missed", true_slip=9.0),
        {
            "scenario": "heavy",
            "seed": 0,
            "success": False,
            "failure": "exception",
            "wall_time_s": 1.0,
        },  # fmt: skip
    ]
    rows = {r["scenario"]: r for r in slip.summarise(records)}
    stable, pull, heavy = rows["stable"], rows["pull"], rows["heavy"]
    assert stable["runs"] == 2 and stable["false_alarms"] == 1 and stable["placed"] == 1
    assert stable["held_max_monitor_mm_worst"] == 8.0
    assert pull["true_slips"] == 3 and pull["detected"] == 2 and pull["missed"] == 1
    assert pull["latency_s_median"] == 0.16 and pull["latency_s_max"] == 0.2
    assert heavy["other_failures"] == 1 and heavy["latency_s_median"] is None
