"""What the experiment scripts share: the command line, tables, row logs, data, runs.

* :mod:`~experiments.common.cli`: the parser every script starts from (``--out``,
  ``--seed``, ``--quick``);
* :mod:`~experiments.common.data`: real data on the command line or from
  :func:`servo.datasets.data_path`;
* :mod:`~experiments.common.tables`: Markdown and CSV tables;
* :mod:`~experiments.common.stats`: summary figures of per-frame rows;
* :mod:`~experiments.common.row_log`: per-frame rows on disk as they come;
* :mod:`~experiments.common.runs`: seeded episodes in a process pool, one JSON line each;
* :mod:`~experiments.common.plots`: matplotlib for files (no display);
* :mod:`~experiments.common.sequences`, :mod:`~experiments.common.valid_pose`: stretches
  of motion clips and the valid-pose SVMs trained on the others ([002 §6.2], [002 §8]);
* :mod:`~experiments.common.visp_tracking`: ViSP's real videos (tea box, cube, Lego
  square) tracked by the edge tracker.
"""

from experiments.common.cli import experiment_parser, seed_list
from experiments.common.data import clip_paths, optional_data, required_data
from experiments.common.plots import pyplot, save_figure
from experiments.common.row_log import RowLog, read_rows, write_rows
from experiments.common.stats import longest_run, rounded
from experiments.common.tables import (
    markdown_grid,
    markdown_table,
    report,
    summary_text,
    write_csv,
    write_table,
)

__all__ = [
    "RowLog",
    "clip_paths",
    "experiment_parser",
    "longest_run",
    "markdown_grid",
    "markdown_table",
    "optional_data",
    "pyplot",
    "read_rows",
    "report",
    "required_data",
    "rounded",
    "save_figure",
    "summary_text",
    "seed_list",
    "write_csv",
    "write_rows",
    "write_table",
]
