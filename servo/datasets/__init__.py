"""Real recorded data: where it lives, and loaders for its formats (OTB, ViSP, video)."""

from servo.datasets.otb import OtbSequence, load_otb, otb_scores
from servo.datasets.paths import DATA_ENV, DataNotFoundError, data_path, data_root
from servo.datasets.visp import (
    VispSequence,
    load_visp_sequence,
    pose_from_points,
    read_init_points,
    read_pose_file,
    read_video,
    read_visp_camera,
)

__all__ = [
    "DATA_ENV",
    "DataNotFoundError",
    "OtbSequence",
    "VispSequence",
    "data_path",
    "data_root",
    "load_otb",
    "load_visp_sequence",
    "otb_scores",
    "pose_from_points",
    "read_init_points",
    "read_pose_file",
    "read_video",
    "read_visp_camera",
]
