import numpy as np
import pytest
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import KalmanFilter

from servo.tracking.filter import AlphaBetaFilter, steady_state_gains


@pytest.mark.parametrize("sigma_a, sigma_z", [(0.5, 2.0), (1.0, 1.0), (3.0, 0.5)])
def test_gains_are_the_steady_state_kalman_gains(sigma_a, sigma_z):
    kf = KalmanFilter(dim_x=2, dim_z=1)
    kf.F = np.array([[1.0, 1.0], [0.0, 1.0]])
    kf.H = np.array([[1.0, 0.0]])
    kf.Q = Q_discrete_white_noise(2, dt=1.0, var=sigma_a**2)  # piecewise-constant accel.
    kf.R = np.array([[sigma_z**2]])
    kf.P *= 1000.0
    for _ in range(500):
        kf.predict()
        kf.update(np.array([0.0]))
    alpha, beta = steady_state_gains(sigma_a, sigma_z)
    assert alpha == pytest.approx(kf.K[0, 0], rel=1e-6)
    assert beta == pytest.approx(kf.K[1, 0], rel=1e-6)


def test_constant_velocity_target_is_tracked_without_lag():
    f = AlphaBetaFilter.from_noise([0.0, 0.0], sigma_a=1.0, sigma_z=2.0)
    v = np.array([3.0, -1.5])
    for k in range(1, 80):
        f.predict()
        f.update(k * v)
    np.testing.assert_allclose(f.position, 79 * v, atol=1e-6)
    np.testing.assert_allclose(f.velocity, v, atol=1e-6)
    np.testing.assert_allclose(f.predict(), 80 * v, atol=1e-6)
