"""Summary figures of per-frame results."""

from __future__ import annotations

from collections.abc import Callable, Iterable


def longest_run(flags: Iterable[bool]) -> int:
    """The most consecutive true flags (e.g. frames with a joint beyond 10 cm)."""
    best = run = 0
    for f in flags:
        run = run + 1 if f else 0
        best = max(best, run)
    return best


def rounded(values: Iterable, fn: Callable, digits: int = 3) -> float | None:
    """``fn`` of the values that are not None, rounded; None when none is."""
    values = [v for v in values if v is not None]
    return round(float(fn(values)), digits) if values else None
