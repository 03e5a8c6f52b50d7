"""2-D tracking by cue integration [004 §4]: cues, voting, weighting, fusion,
alpha-beta filter, the tracker loop with loss and recovery."""

from servo.tracking.filter import AlphaBetaFilter, steady_state_gains
from servo.tracking.tracker import METHODS, CueTracker
from servo.tracking.weighting import WEIGHTINGS

__all__ = ["METHODS", "WEIGHTINGS", "AlphaBetaFilter", "CueTracker", "steady_state_gains"]
