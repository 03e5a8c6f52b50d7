"""The tracking experiment runs at its CI size and writes its tables and figure."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import experiments.tracking_cues as tc

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.render
@pytest.mark.slow
def test_quick_run_writes_tables_figure_and_timings(tmp_path):
    subprocess.run(
        [
            sys.executable,
            str(ROOT / "experiments" / "tracking_cues.py"),
            "--quick",
            "--out",
            str(tmp_path),
        ],
        check=True,
        timeout=600,
    )
    table1 = (tmp_path / "table1.md").read_text().splitlines()
    table2 = (tmp_path / "table2.md").read_text().splitlines()
    methods = {"RF", "AF", "Color", "Diff", "SSD", "MIL"}
    assert methods <= {line.split("|")[1].strip() for line in table1[2:]}
    assert methods <= {line.split("|")[1].strip() for line in table2[2:]}
    for line in table2[2:]:
        _, name, ok, fail, pct, kept, _ = line.split("|")
        assert int(ok) + int(fail) == 3 and 0 <= float(pct) <= 100
        # a run that passes the whole sequence passes the part before the first exit
        assert int(ok) <= int(kept) <= 3
    assert (tmp_path / "fig8.png").stat().st_size > 5000
    assert "RF" in (tmp_path / "timings.json").read_text()
    coalitions = (tmp_path / "coalitions.md").read_text().splitlines()[2:]
    shares = {}
    for line in coalitions:
        _, config, _, share, _, _ = line.split("|")
        shares[config.strip()] = shares.get(config.strip(), 0) + float(share.strip(" %"))
    assert shares and all(abs(total - 100) <= 2 for total in shares.values())


def test_coalition_table_shares_and_errors():
    records = [
        {"config": "a", "coalition": "colour+ssd", "error": 3.0},
        {"config": "a", "coalition": "colour+ssd", "error": 4.0},
        {"config": "a", "coalition": "motion", "error": 10.0},
        {"config": "a", "coalition": "motion", "error": float("nan")},  # lost: left out
        {"config": "b", "coalition": "ssd", "error": 1.0},
    ]
    rows = [line.split("|")[1:-1] for line in tc.coalition_table(records).splitlines()[2:]]
    rows = {(c.strip(), n.strip()): (s.strip(), float(e)) for c, n, s, e in rows}
    assert rows[("a", "colour+ssd")] == ("67 %", round(float(np.sqrt(12.5)), 1))
    assert rows[("a", "motion")] == ("33 %", 10.0)
    assert rows[("b", "ssd")] == ("100 %", 1.0)


def test_table1_all_column_averages_every_run_of_every_configuration(tmp_path):

    def run(rms, std, lost=0.0, in_view=100):
        return {
            "seed": 0,
            "rms": rms,
            "std": std,
            "success": True,
            "lost_share": lost,
            "in_view": in_view,
            "kept_until_exit": True,
        }

    # two configurations of unequal size: "all" is the mean over the runs (2, 4, 9 ->
    # 5), not over the configurations' means (3 and 9 -> 6); a run lost in every
    # frame (nan) is left out as in the per-configuration columns, but counts in the
    # share of frames with an estimate
    results = {
        "a": {"RF": [run(2.0, 1.0), run(4.0, 3.0)]},
        "b": {"RF": [run(9.0, 2.0, 0.5, 300), run(float("nan"), float("nan"), 1.0, 100)]},
    }
    data = {"results": results, "methods": ["RF"], "times": {}, "coalitions": []}
    rows = tc.write_tables(data, tmp_path)["table1"]
    assert rows[0]["a mse"] == 3.0 and rows[0]["b mse"] == 9.0
    assert rows[0]["all mse"] == 5.0 and rows[0]["all std"] == 2.0
    # frames in view with an estimate: 100 + 100 + 150 + 0 of 600
    assert rows[0]["estimated %"] == pytest.approx(100 * 350 / 600, abs=0.05)
    assert "| all mse | all std | estimated % |" in (tmp_path / "table1.md").read_text()


def test_kept_until_first_exit_judges_only_the_frames_before_the_target_leaves():
    # a 20 x 20 box at (0, 0): the window of attention reaches 15 px from its centre
    boxes = np.tile([0.0, 0.0, 20.0, 20.0], (6, 1))
    centre = np.array([[10, 10], [24, 10], [10, 10], [10, 10], [90, 90], [10, 10]], float)
    visible = np.array([True, True, True, False, True, True])
    assert tc.inside_window(boxes, centre).tolist() == [True, True, True, True, False, True]
    # lost at frame 4, after the first exit at frame 3: kept until then
    assert tc.kept_until_first_exit(boxes, centre, visible)
    centre[1] = [26, 10]  # 16 px from the box centre: outside before the exit
    assert not tc.kept_until_first_exit(boxes, centre, visible)
    assert not tc.kept_until_first_exit(boxes, centre, np.ones(6, bool))  # never leaves
