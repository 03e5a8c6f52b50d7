"""[003] Annealed particle filtering on labelled visual hulls: the twist skeleton, the
segmented template, the filter, the surface refinement and the hull tracker."""

from servo.human.apf.particle_filter import AnnealedParticleFilter, ApfConfig, OccupancyGrid
from servo.human.apf.segmented_template import hull_mesh, segment_mesh
from servo.human.apf.surface_refine import RefineConfig, refine_surface
from servo.human.apf.twist_skeleton import TwistSkeleton, skeleton_from_body
from servo.human.apf.volume_tracker import VolumeApfTracker

__all__ = [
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
]
