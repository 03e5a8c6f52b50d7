"""The tracking experiment runs at its CI size and writes its tables and figure."""

import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.render, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[2]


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
