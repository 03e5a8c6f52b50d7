"""Figures for files: matplotlib on its Agg backend (no display needed)."""

from __future__ import annotations


def pyplot():
    """``matplotlib.pyplot``, the backend set to Agg first (imported on demand: a script
    that makes no figure does not load matplotlib)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path, dpi: int = 110) -> None:
    """Lay the figure out tight, write it to ``path`` and close it."""
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    pyplot().close(fig)
