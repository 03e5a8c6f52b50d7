"""What the four human trackers share: silhouettes, visual hulls, the capsule body model,
closed-form registration, the model's rendering and depth points."""

from servo.human.common.body import JOINT_BODIES, BodyModel, rasterise_capsules, rasterise_views
from servo.human.common.depth import DepthBackground, depth_points, person_points
from servo.human.common.hull import PIXEL_TESTS, VisualHull, VoxelGrid, carve
from servo.human.common.registration import (
    absolute_orientation,
    articulation_point,
    hinge_angle,
    scene_flow,
)
from servo.human.common.silhouette import BackgroundConfig, BackgroundModel

__all__ = [
    "JOINT_BODIES",
    "PIXEL_TESTS",
    "BackgroundConfig",
    "BackgroundModel",
    "BodyModel",
    "DepthBackground",
    "VisualHull",
    "VoxelGrid",
    "absolute_orientation",
    "articulation_point",
    "carve",
    "depth_points",
    "hinge_angle",
    "person_points",
    "rasterise_capsules",
    "rasterise_views",
    "scene_flow",
]
