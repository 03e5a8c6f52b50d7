"""2-D tracking by cue integration [004 §4]: cues, voting, weighting, fusion,
alpha-beta filter, the tracker loop with loss and recovery, and the correlation-filter
cue beside the paper's."""

from servo.tracking.filter import AlphaBetaFilter, steady_state_gains
from servo.tracking.tracker import METHODS, CueTracker
from servo.tracking.weighting import WEIGHTINGS


def correlation_tracker() -> CueTracker:
    """Response fusion with the correlation-filter cue, texture-based weights, the window's
    size from the colour's extent: a plug-in 2-D tracker for the fetch mission, whose own
    ``tracker=vision`` is the paper's cues alone (docs/tracking_2d.md)::

        servo eval fetch --perception vision,tracker=servo.tracking:correlation_tracker
    """
    return CueTracker("RF", "texture", size_from="colour")


__all__ = [
    "METHODS",
    "WEIGHTINGS",
    "AlphaBetaFilter",
    "CueTracker",
    "correlation_tracker",
    "steady_state_gains",
]
