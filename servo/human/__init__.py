"""Multi-view human capture ([000]–[003]): four trackers behind the HumanTracker protocol.

Perception only: calibrated images in, poses out; no simulator imports. Each tracker returns
a :class:`~servo.interfaces.HumanPose` that names its joints, so trackers are swappable:

* :class:`HierarchicalSfsTracker` ([000], ``servo.human.sfs``): colour views, the acquired
  9-part model;
* :class:`SilhouetteXorTracker` ([001], ``servo.human.xor``): colour views, silhouette XOR
  fitting and the corrective motion field;
* :class:`ConstrainedBodyTracker` ([002], ``servo.human.constrained``): 3-D points of a
  depth view, the upper body;
* :class:`VolumeApfTracker` ([003], ``servo.human.apf``): visual hulls, annealed particle
  filtering.

What they share (silhouettes, hulls, the capsule body model, registration, rendering) is in
``servo.human.common``.
"""

from servo.human.apf import VolumeApfTracker
from servo.human.common import JOINT_BODIES, BodyModel
from servo.human.constrained import ConstrainedBodyTracker
from servo.human.sfs import HierarchicalSfsTracker
from servo.human.xor import SilhouetteXorTracker
from servo.interfaces import HumanPose, HumanTracker, TrackStatus

__all__ = [
    "JOINT_BODIES",
    "BodyModel",
    "ConstrainedBodyTracker",
    "HierarchicalSfsTracker",
    "HumanPose",
    "HumanTracker",
    "SilhouetteXorTracker",
    "TrackStatus",
    "VolumeApfTracker",
]
