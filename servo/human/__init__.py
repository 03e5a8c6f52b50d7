"""Multi-view human capture (papers 000–003): silhouettes, visual hulls, body tracking.

Perception only: calibrated images in, shapes and poses out; no simulator imports.
"""

from servo.human.apf import AnnealedParticleFilter, ApfConfig, OccupancyGrid
from servo.human.articulated_model import ArticulatedModel, assemble_model, model_from_body
from servo.human.articulated_sfs import ArticulatedConfig, ArticulatedResult, articulated_sfs
from servo.human.body import BodyModel, rasterise_capsules, rasterise_views
from servo.human.constrained_tracker import ConstrainedBodyTracker, ConstrainedConfig
from servo.human.csp import CspConfig, SurfacePoints, colored_surface_points
from servo.human.depth import DepthBackground, depth_points, person_points
from servo.human.hierarchical_tracker import HierarchicalConfig, HierarchicalSfsTracker
from servo.human.hull import PIXEL_TESTS, VisualHull, VoxelGrid, carve
from servo.human.line_init import initial_pose
from servo.human.motion_field import CorrectiveMotionField, MotionFieldConfig
from servo.human.pose_prior import ValidPoseSvm, pose_features, random_poses
from servo.human.registration import (
    absolute_orientation,
    articulation_point,
    hinge_angle,
    scene_flow,
)
from servo.human.segmented_template import hull_mesh, segment_mesh
from servo.human.silhouette import BackgroundConfig, BackgroundModel
from servo.human.surface_refine import RefineConfig, refine_surface
from servo.human.temporal_sfs import AlignConfig, align_rigid, refined_hull
from servo.human.tracker import SilhouetteXorTracker
from servo.human.twist_skeleton import TwistSkeleton, skeleton_from_body
from servo.human.volume_tracker import VolumeApfTracker
from servo.human.xor_fit import XorFitConfig, XorFitter, mean_joint_error_m

__all__ = [
    "ArticulatedModel",
    "assemble_model",
    "model_from_body",
    "HierarchicalConfig",
    "HierarchicalSfsTracker",
    "ConstrainedBodyTracker",
    "ConstrainedConfig",
    "DepthBackground",
    "depth_points",
    "person_points",
    "initial_pose",
    "AnnealedParticleFilter",
    "ApfConfig",
    "OccupancyGrid",
    "RefineConfig",
    "TwistSkeleton",
    "VolumeApfTracker",
    "hull_mesh",
    "refine_surface",
    "segment_mesh",
    "skeleton_from_body",
    "ArticulatedConfig",
    "ArticulatedResult",
    "PIXEL_TESTS",
    "AlignConfig",
    "BackgroundConfig",
    "BackgroundModel",
    "BodyModel",
    "CorrectiveMotionField",
    "CspConfig",
    "MotionFieldConfig",
    "SurfacePoints",
    "SilhouetteXorTracker",
    "ValidPoseSvm",
    "XorFitConfig",
    "XorFitter",
    "mean_joint_error_m",
    "rasterise_capsules",
    "refined_hull",
    "rasterise_views",
    "VisualHull",
    "VoxelGrid",
    "absolute_orientation",
    "align_rigid",
    "articulated_sfs",
    "articulation_point",
    "carve",
    "colored_surface_points",
    "hinge_angle",
    "pose_features",
    "random_poses",
    "scene_flow",
]
