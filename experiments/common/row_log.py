"""Per-frame rows of an experiment appended to a CSV file as they come, and read back."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import TextIO


class RowLog:
    """Appends dict rows to an open CSV file: the header from the first row's keys,
    every row flushed as it is written (a killed run keeps its finished rows);
    ``rows`` holds them too, for the summary."""

    def __init__(self, fh: TextIO) -> None:
        self._fh = fh
        self._writer: csv.DictWriter | None = None
        self.rows: list[dict] = []

    def write(self, row: dict) -> None:
        if self._writer is None:
            self._writer = csv.DictWriter(self._fh, fieldnames=list(row))
            self._writer.writeheader()
        self._writer.writerow(row)
        self._fh.flush()
        self.rows.append(row)


def read_rows(path: Path, text: tuple[str, ...]) -> list[dict]:
    """The rows of a CSV file a RowLog wrote, numbers as floats but the columns ``text``.

    Raises SystemExit naming the file when it is not there."""
    path = Path(path)
    if not path.is_file():
        raise SystemExit(f"no {path.name} at {path.parent}")
    with path.open(newline="") as fh:
        return [{k: v if k in text else float(v) for k, v in r.items()} for r in csv.DictReader(fh)]


def write_rows(path: Path, rows: list[dict]) -> None:
    """Rows (from runs made apart, read back with read_rows) into one CSV file at ``path``."""
    with Path(path).open("w", newline="") as fh:
        log = RowLog(fh)
        for r in rows:
            log.write(r)
