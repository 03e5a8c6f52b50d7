"""[000] Shape from silhouette across time: coloured surface points, temporal and articulated
SFS, the acquired 9-part model and its hierarchical tracker."""

from servo.human.sfs.articulated_model import ArticulatedModel, assemble_model, model_from_body
from servo.human.sfs.articulated_sfs import ArticulatedConfig, ArticulatedResult, articulated_sfs
from servo.human.sfs.csp import CspConfig, SurfacePoints, colored_surface_points
from servo.human.sfs.hierarchical_tracker import HierarchicalConfig, HierarchicalSfsTracker
from servo.human.sfs.temporal_sfs import AlignConfig, align_rigid, refined_hull

__all__ = [
    "AlignConfig",
    "ArticulatedConfig",
    "ArticulatedModel",
    "ArticulatedResult",
    "CspConfig",
    "HierarchicalConfig",
    "HierarchicalSfsTracker",
    "SurfacePoints",
    "align_rigid",
    "articulated_sfs",
    "assemble_model",
    "colored_surface_points",
    "model_from_body",
    "refined_hull",
]
