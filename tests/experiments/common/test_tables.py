"""Result tables and summary figures shared by the experiment scripts."""

from __future__ import annotations

import csv

import numpy as np

from experiments.common.stats import longest_run, rounded
from experiments.common.tables import markdown_grid, markdown_table, write_table


def test_markdown_tables_of_dicts_and_of_lists_agree():
    rows = [{"method": "RF", "success": 3}, {"method": "AF", "success": 1}]
    lines = markdown_table(rows)
    assert lines == ["| method | success |", "|---|---|", "| RF | 3 |", "| AF | 1 |"]
    assert markdown_grid([["method", "success"], ["RF", 3], ["AF", 1]]) == lines
    assert markdown_table(rows, ["success"])[2] == "| 3 |"


def test_a_table_is_written_as_csv_and_markdown(tmp_path):
    rows = [{"prop": "cup", "error_mm": 1.25}]
    text = write_table(rows, tmp_path, "summary", "Errors")
    assert text == "# Errors\n\n| prop | error_mm |\n|---|---|\n| cup | 1.25 |\n"
    assert (tmp_path / "summary.md").read_text() == text
    with open(tmp_path / "summary.csv", newline="") as f:
        assert list(csv.DictReader(f)) == [{"prop": "cup", "error_mm": "1.25"}]
    assert write_table(rows, tmp_path, "untitled").startswith("| prop |")


def test_longest_run_of_frames_beyond_the_limit():
    assert longest_run([False, True, True, False, True, True, True, False]) == 3
    assert longest_run([]) == 0
    assert longest_run(np.array([1.0, 2.0, 0.5]) > 0.8) == 2


def test_rounded_leaves_out_what_is_missing():
    assert rounded([1.0, None, 2.0], np.median, 2) == 1.5
    assert rounded([None], np.max) is None
