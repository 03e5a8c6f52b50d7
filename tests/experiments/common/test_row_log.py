"""The experiments' per-frame CSV log: header once, every row on disk as it is written."""

from __future__ import annotations

import csv

import pytest

from experiments.common.row_log import RowLog, read_rows, write_rows


def test_rows_are_on_disk_as_they_are_written_with_one_header(tmp_path):
    path = tmp_path / "frames.csv"
    with path.open("w", newline="") as fh:
        log = RowLog(fh)
        log.write({"clip": "a", "error_mm": 1.5})
        # before the file is closed (a run killed here keeps this row)
        assert list(csv.DictReader(path.open())) == [{"clip": "a", "error_mm": "1.5"}]
        log.write({"clip": "b", "error_mm": 2.0})
    assert [r["clip"] for r in csv.DictReader(path.open())] == ["a", "b"]
    assert path.read_text().count("clip,error_mm") == 1
    assert log.rows == [{"clip": "a", "error_mm": 1.5}, {"clip": "b", "error_mm": 2.0}]


def test_rows_read_back_as_numbers_but_the_text_columns(tmp_path):
    path = tmp_path / "frames.csv"
    with path.open("w", newline="") as fh:
        log = RowLog(fh)
        log.write({"clip": "14_24@100", "seed": 2, "error_mm": 1.5})
    assert read_rows(path, ("clip",)) == [{"clip": "14_24@100", "seed": 2.0, "error_mm": 1.5}]
    with pytest.raises(SystemExit, match="no frames.csv at"):
        read_rows(tmp_path / "nowhere" / "frames.csv", ("clip",))


def test_rows_written_together_read_back_the_same(tmp_path):
    rows = [{"clip": "a", "frame": 1.0}, {"clip": "b", "frame": 2.0}]
    write_rows(tmp_path / "merged.csv", rows)
    assert read_rows(tmp_path / "merged.csv", ("clip",)) == rows
