"""View-based object recognition with support vector machines [004 §3.1]."""

from servo.recognition.detector import Candidate, SvmDetector
from servo.recognition.features import cell_features, feature_pyramid
from servo.recognition.scoring import iou
from servo.recognition.templates import KernelSvm, PropTemplate, RecognitionConfig
from servo.recognition.training import TrainingConfig, train_templates

__all__ = [
    "Candidate",
    "KernelSvm",
    "PropTemplate",
    "RecognitionConfig",
    "SvmDetector",
    "TrainingConfig",
    "cell_features",
    "feature_pyramid",
    "iou",
    "train_templates",
]
