import numpy as np
import pytest

from servo.errors import ConfigError
from servo.geometry.camera import CameraModel


def test_from_fovy_centre_and_focal():
    cam = CameraModel.from_fovy(np.deg2rad(60.0), 320, 240)
    assert cam.cx == pytest.approx(159.5) and cam.cy == pytest.approx(119.5)
    # A point on the top edge of the vertical field of view projects to v = -0.5,
    # the outer edge of the first pixel row.
    p = np.array([[0.0, -np.tan(np.deg2rad(30.0)), 1.0]])
    assert cam.project(p)[0, 1] == pytest.approx(-0.5)


def test_project_back_project_round_trip(rng):
    cam = CameraModel.from_fovy(np.deg2rad(45.0), 640, 480)
    pts = np.column_stack(
        [rng.uniform(-0.3, 0.3, 50), rng.uniform(-0.2, 0.2, 50), rng.uniform(0.3, 3.0, 50)]
    )
    uv = cam.project(pts)
    np.testing.assert_allclose(cam.back_project(uv, pts[:, 2]), pts, atol=1e-12)


def test_in_image_borders():
    cam = CameraModel.from_fovy(1.0, 320, 240)
    uv = np.array([[-0.5, -0.5], [319.5, 239.5], [-0.6, 10], [10, 239.6]])
    np.testing.assert_array_equal(cam.in_image(uv), [True, True, False, False])


def test_invalid_intrinsics_raise():
    with pytest.raises(ConfigError, match="K"):
        CameraModel(np.full((3, 3), np.nan), 320, 240)
    with pytest.raises(ConfigError, match="width/height"):
        CameraModel(np.eye(3), 0, 240)
    with pytest.raises(ConfigError, match="fovy"):
        CameraModel.from_fovy(4.0, 320, 240)
    with pytest.raises(ValueError, match="z > 0"):
        CameraModel.from_fovy(1.0, 320, 240).project(np.array([[0, 0, -1.0]]))


def test_project_masked_contract(rng):
    """In front of ``near`` the pixels equal project's; behind it, finite placeholders
    and a False mask."""
    cam = CameraModel.from_fovy(np.deg2rad(45.0), 640, 480)
    pts = np.column_stack(
        [rng.uniform(-0.3, 0.3, 40), rng.uniform(-0.2, 0.2, 40), rng.uniform(-1.0, 2.0, 40)]
    )
    pts[0, 2], pts[1, 2] = 0.0, 0.05  # on the camera plane; exactly at near
    uv, in_front = cam.project_masked(pts, near=0.05)
    np.testing.assert_array_equal(in_front, pts[:, 2] >= 0.05)
    assert not in_front[0] and in_front[1]
    assert np.all(np.isfinite(uv))
    np.testing.assert_array_equal(uv[in_front], cam.project(pts[in_front]))
    behind = pts[~in_front].copy()
    behind[:, 2] = 0.05
    np.testing.assert_array_equal(uv[~in_front], cam.project(behind))
    with pytest.raises(ValueError, match="near"):
        cam.project_masked(pts, near=0.0)


def test_normalised_coordinates_are_the_projection_with_identity_intrinsics(rng):
    cam = CameraModel.from_fovy(np.deg2rad(50.0), 320, 240)
    pts = np.column_stack([rng.uniform(-1, 1, 20), rng.uniform(-1, 1, 20), rng.uniform(0.2, 3, 20)])
    xy, z = CameraModel.normalised(pts)
    np.testing.assert_array_equal(z, pts[:, 2])
    np.testing.assert_allclose(
        xy * [cam.fx, cam.fy] + [cam.cx, cam.cy], cam.project(pts), atol=1e-9
    )
    with pytest.raises(ValueError, match="z > 0"):
        CameraModel.normalised(np.array([[0.0, 0.0, 0.0]]))
