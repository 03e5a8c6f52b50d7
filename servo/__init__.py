"""Perception and control of the visual-servoing testbed (robot-agnostic).

Never imports the simulator: it sees images, calibration, joint states and
object models, as it would on a real robot (docs/design.md).
"""

from servo.errors import ConfigError, ModelError, RenderError, ServoError
from servo.geometry import CameraModel
from servo.interfaces import CameraFrame, Command, Observation, TwistFrame

__all__ = [
    "CameraFrame",
    "CameraModel",
    "Command",
    "ConfigError",
    "ModelError",
    "Observation",
    "RenderError",
    "ServoError",
    "TwistFrame",
]
