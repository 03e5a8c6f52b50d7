"""Model-based 6-DOF pose tracking (paper 004 §5): wire-frames, edge search, robust fit, filter."""

from servo.pose.filter import PoseFilter, PoseFilterConfig
from servo.pose.tracker import EdgeModelTracker, EdgeTrackerConfig
from servo.pose.wireframe import Wireframe, box_wireframe, load_cao, wireframe_for

__all__ = [
    "EdgeModelTracker",
    "EdgeTrackerConfig",
    "PoseFilter",
    "PoseFilterConfig",
    "Wireframe",
    "box_wireframe",
    "load_cao",
    "wireframe_for",
]
