import numpy as np
import pytest

from servo.errors import ConfigError
from servo.geometry.camera import CameraModel
from servo.interfaces import CameraFrame, Command, TwistFrame


def test_command_rejects_nan_and_wrong_shapes():
    with pytest.raises(ConfigError, match="arm_twist.*finite"):
        Command(arm_twist=[0, 0, np.nan, 0, 0, 0])
    with pytest.raises(ConfigError, match=r"base_twist must have shape \(3,\)"):
        Command(base_twist=np.zeros(6))
    with pytest.raises(ConfigError, match="gripper_closure"):
        Command(gripper_closure=1.5)
    with pytest.raises(ConfigError, match="grip_force"):
        Command(grip_force=-1.0)


def test_command_coerces_frame_names():
    assert Command(arm_frame="ee").arm_frame is TwistFrame.EE


def test_camera_frame_checks_image_shape():
    cam = CameraModel.from_fovy(1.0, 320, 240)
    with pytest.raises(ConfigError, match=r"\(240, 320, 3\) uint8"):
        CameraFrame("hand", np.zeros((320, 240, 3), np.uint8), cam, np.eye(4), 0.0)
