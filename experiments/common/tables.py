"""Result tables: Markdown for reading, CSV for reading back."""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from pathlib import Path


def markdown_table(rows: Sequence[Mapping], keys: Sequence[str] | None = None) -> list[str]:
    """The lines of a Markdown table of dict rows: the columns ``keys`` (default: the first
    row's keys), each cell ``str(value)``."""
    keys = list(rows[0]) if keys is None else list(keys)
    return [
        "| " + " | ".join(keys) + " |",
        "|" + "---|" * len(keys),
        *["| " + " | ".join(str(r[k]) for k in keys) + " |" for r in rows],
    ]


def markdown_grid(rows: Sequence[Sequence]) -> list[str]:
    """The lines of a Markdown table of list rows, the first of them the header."""
    lines = ["| " + " | ".join(str(x) for x in rows[0]) + " |", "|" + "---|" * len(rows[0])]
    return lines + ["| " + " | ".join(str(x) for x in r) + " |" for r in rows[1:]]


def write_csv(path: Path, rows: Sequence[Mapping], keys: Sequence[str] | None = None) -> None:
    """dict rows to a CSV file, the header ``keys`` (default: the first row's keys)."""
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]) if keys is None else list(keys))
        w.writeheader()
        w.writerows(rows)


def write_table(rows: Sequence[Mapping], out: Path, name: str, title: str | None = None) -> str:
    """``out/name.csv`` and ``out/name.md`` (a ``# title`` line first when given) of dict
    rows; returns the Markdown."""
    write_csv(out / f"{name}.csv", rows)
    md = ([f"# {title}", ""] if title is not None else []) + markdown_table(rows)
    text = "\n".join(md) + "\n"
    (out / f"{name}.md").write_text(text)
    return text


def report(out: Path, name: str, text: str) -> None:
    """``text`` written to ``out/name`` (the folder made if needed) and printed."""
    out.mkdir(parents=True, exist_ok=True)
    (out / name).write_text(text)
    print(text)


def summary_text(
    title: str,
    rows: Sequence[Mapping],
    *paragraphs: str,
    keys: Sequence[str] | None = None,
    after: Sequence[str] = (),
) -> str:
    """A summary page in Markdown: ``# title``, the paragraphs, the table of ``rows`` (the
    columns ``keys``), then the paragraphs ``after``, each followed by a blank line."""
    lines = [f"# {title}", ""]
    for p in (*paragraphs, "\n".join(markdown_table(rows, keys)), *after):
        lines += [p, ""]
    return "\n".join(lines)
