"""The tracking experiment runs at its CI size and writes its tables and figure."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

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
        _, name, ok, fail, pct, _ = line.split("|")
        assert int(ok) + int(fail) == 3 and 0 <= float(pct) <= 100
    assert (tmp_path / "fig8.png").stat().st_size > 5000
    assert "RF" in (tmp_path / "timings.json").read_text()
    coalitions = (tmp_path / "coalitions.md").read_text().splitlines()[2:]
    shares = {}
    for line in coalitions:
        _, config, _, share, _, _ = line.split("|")
        shares[config.strip()] = shares.get(config.strip(), 0) + float(share.strip(" %"))
    assert shares and all(abs(total - 100) <= 2 for total in shares.values())


def test_coalition_table_shares_and_errors():
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "tracking_cues", ROOT / "experiments" / "tracking_cues.py"
    )
    tc = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tc)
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
