"""Model-based 6-DOF pose [004 §5]: eigenspace initial pose, wire-frame edge tracking."""

from servo.pose.cao import load_cao
from servo.pose.eigenspace import EigenspacePoseModel
from servo.pose.filter import PoseFilter, PoseFilterConfig
from servo.pose.initializer import EigenspaceInitializer, edge_verifier
from servo.pose.tracker import EdgeModelTracker
from servo.pose.tracker_config import EdgeTrackerConfig
from servo.pose.wireframe import Wireframe, box_wireframe, wireframe_for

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
