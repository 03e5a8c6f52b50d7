import numpy as np
import pytest

from servo.errors import ConfigError
from servo.tracking.voting import (
    ActionBins,
    action_fusion,
    direction_bin,
    direction_vector,
    plurality_winners,
    quantised_action,
    response_fusion,
    weighted_plurality,
)
from servo.tracking.window import Window


def test_weighted_plurality_by_hand():
    a = np.array([[1.0, 0.0], [0.0, 1.0]])
    b = np.array([[0.0, 1.0], [0.0, 1.0]])
    d = weighted_plurality([a, b], [0.3, 0.7])
    np.testing.assert_allclose(d, [[0.3, 0.7], [0.0, 1.0]])
    np.testing.assert_array_equal(plurality_winners(d), [[False, False], [False, True]])


def test_ties_all_win_and_fusion_takes_their_first_moment():
    a = np.zeros((3, 4))
    a[0, 0] = a[2, 3] = 1.0  # two pixels tie for the maximum
    z, winners = response_fusion([a], [1.0], Window(10, 20, 14, 23))
    np.testing.assert_allclose(z, [(10 + 13) / 2, (20 + 22) / 2])
    assert winners.sum() == 2 and winners[0, 0] and winners[2, 3]
    assert response_fusion([np.zeros((3, 4))], [1.0], Window(10, 20, 14, 23)) == (None, None)


def test_direction_bins_follow_eq_20():
    assert direction_bin(np.array([3.0, 0.0])) == 0  # right
    assert direction_bin(np.array([0.0, -3.0])) == 2  # up (image v down)
    assert direction_bin(np.array([-3.0, 0.0])) == 4  # left
    assert direction_bin(np.array([2.0, 2.0])) == 7  # right-down
    for k in range(8):
        assert direction_bin(3 * direction_vector(k)) == k


def test_action_fusion_neighbourhood_voting():
    pred = np.array([100.0, 100.0])
    # Two weak cues say "right, 2 px", one strong cue says "right-up, 2 px":
    # neighbourhood votes make right win (1 + 1 + 0.5 * 1.5 > 1.5 + 0.5 + 0.5).
    actions = [np.array([2.0, 0.0]), np.array([2.1, 0.0]), np.array([1.5, -1.5])]
    z, dirs, speeds = action_fusion(actions, [1.0, 1.0, 1.5], pred)
    assert np.argmax(dirs) == 0 and dirs[0] == pytest.approx(2.75)
    np.testing.assert_allclose(z, pred + [4.5 * 0.5, 0.0])  # speed bin 4 -> 2.25 px
    z, _, _ = action_fusion([np.array([0.1, 0.0])], [1.0], pred)
    np.testing.assert_allclose(z, pred)  # speed bin 0: wait
    assert action_fusion([None], [1.0], pred)[0] is None


def test_action_bins_set_the_quantisation_of_the_vote():
    """The paper's bins: 45° sectors, 0.5 px speeds up to 9.75 px; 16 sectors halve the
    direction error; a 12 px motion saturates 20 bins but not 40."""
    pred = np.array([50.0, 50.0])
    action = 6.0 * np.array([np.cos(np.radians(20.0)), -np.sin(np.radians(20.0))])
    coarse = quantised_action(action)
    fine = quantised_action(action, ActionBins(directions=16))
    angle = lambda v: np.degrees(np.arctan2(-v[1], v[0]))  # noqa: E731
    assert angle(coarse) == pytest.approx(0.0)  # the nearest of 0°, 45°, ...
    assert angle(fine) == pytest.approx(22.5)
    assert np.linalg.norm(coarse) == pytest.approx(6.25)  # bin 12: [6, 6.5) px
    far = np.array([12.0, 0.0])
    assert np.linalg.norm(quantised_action(far)) == pytest.approx(9.75)
    assert np.linalg.norm(quantised_action(far, ActionBins(speeds=40))) == pytest.approx(12.25)
    z, dirs, speeds = action_fusion([action], [1.0], pred, ActionBins(directions=16))
    assert len(dirs) == 16 and len(speeds) == 20
    np.testing.assert_allclose(z, pred + fine)
    with pytest.raises(ConfigError, match="ActionBins"):
        ActionBins(directions=2)
