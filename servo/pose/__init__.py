"""Model-based 6-DOF pose (paper 004 §5): eigenspace initial pose, wire-frame edge tracking."""

from servo.pose.eigenspace import EigenspaceInitializer, EigenspacePoseModel, edge_verifier
from servo.pose.filter import PoseFilter, PoseFilterConfig
from servo.pose.tracker import EdgeModelTracker, EdgeTrackerConfig
from servo.pose.wireframe import Wireframe, box_wireframe, load_cao, wireframe_for

__all__ = [
    "EigenspaceInitializer",
    "EigenspacePoseModel",
    "EdgeModelTracker",
    "EdgeTrackerConfig",
    "PoseFilter",
    "PoseFilterConfig",
    "Wireframe",
    "box_wireframe",
    "edge_verifier",
    "load_cao",
    "wireframe_for",
]
