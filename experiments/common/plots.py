"""Figures for files: matplotlib on its Agg backend (no display needed)."""

from __future__ import annotations


def pyplot():
    """``matplotlib.pyplot``, the backend set to Agg first (imported on demand: a script
    that makes no figure does not load matplotlib)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt
