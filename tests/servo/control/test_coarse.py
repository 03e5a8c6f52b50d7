import numpy as np
import pytest

from servo.control.coarse import TransportGains, range_from_size, transport_command
from servo.geometry.camera import CameraModel
from servo.geometry.se3 import transform

CAM = CameraModel.from_fovy(np.deg2rad(60), 320, 240)
# Camera 1 m above the base origin, looking along base +x (OpenCV: z forward, y down).
T_BASE_CAM = transform(
    np.column_stack([[0, -1, 0], [0, 0, -1], [1, 0, 0]]).astype(float), [0.0, 0.0, 1.0]
)


def pixel_of(p_base):
    p_cam = np.linalg.inv(T_BASE_CAM) @ np.append(p_base, 1.0)
    return CAM.project(p_cam[None, :3])[0], p_cam[2]


def test_range_from_apparent_size():
    assert range_from_size(CAM, CAM.fy * 0.18 / 1.5, 0.18) == pytest.approx(1.5)


@pytest.mark.parametrize("y, turn_sign", [(0.3, 1.0), (-0.3, -1.0)])
def test_turns_towards_the_object_and_drives_to_the_standoff(y, turn_sign):
    p = np.array([2.0, y, 1.0])
    uv, depth = pixel_of(p)
    height_px = CAM.fy * 0.18 / depth
    base, cam, done, dist = transport_command(CAM, T_BASE_CAM, uv, height_px, 0.18)
    assert np.sign(base[2]) == turn_sign and not done
    assert dist == pytest.approx(np.hypot(2.0, y), rel=1e-6)
    assert base[0] > 0


def test_tilts_down_for_an_object_below_centre_and_stops_at_standoff():
    g = TransportGains()
    p = np.array([g.standoff, 0.0, 0.8])  # 20 cm below the optical axis
    uv, depth = pixel_of(p)
    base, cam, done, dist = transport_command(CAM, T_BASE_CAM, uv, CAM.fy * 0.18 / depth, 0.18, g)
    assert uv[1] > CAM.cy and cam[3] < 0  # pitch the optical axis down
    assert done and abs(base[0]) < 1e-9 and abs(base[2]) < 1e-9
