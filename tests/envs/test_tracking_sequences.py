"""Rendered tracking sequences: ground truth and the events they promise."""

import numpy as np
import pytest

from envs.tasks.model_tracking import hidden_outline_share
from envs.tasks.tracking import CONFIGURATIONS, render_sequence
from servo.interfaces import Detection
from servo.tracking import CueTracker

pytestmark = [pytest.mark.render, pytest.mark.slow]


@pytest.mark.parametrize("configuration", CONFIGURATIONS)
def test_sequence_has_the_target_leave_and_return(configuration):
    seq = render_sequence(configuration, seed=1, n_frames=90)
    assert seq.frames.shape == (90, 240, 320, 3)
    assert seq.visible[:10].all()  # starts in view
    gone = np.nonzero(~seq.visible)[0]
    assert len(gone) >= 4  # leaves the view for several frames
    assert seq.visible[gone.max() + 1 :].any()  # and comes back
    # The ground-truth centre lies inside the projected box of the target.
    ok = seq.visible
    lo, size = seq.target_box[ok, :2], seq.target_box[ok, 2:]
    assert np.all((seq.centre[ok] >= lo) & (seq.centre[ok] <= lo + size))


def test_response_fusion_follows_the_rendered_target():
    seq = render_sequence("moving_sensor", seed=2, n_frames=60)
    tracker = CueTracker("RF")
    tracker.start(_frame(seq.frames[0]), Detection("rice_package", tuple(seq.target_box[0]), 2))
    errors = []
    for k in range(1, 40):  # before the base turns away
        track = tracker.update(_frame(seq.frames[k]))
        if seq.visible[k]:
            errors.append(np.linalg.norm(track.position - seq.centre[k]))
    assert np.median(errors) < 8.0


def _frame(image):
    from servo.geometry.camera import CameraModel
    from servo.interfaces import CameraFrame

    return CameraFrame("hand", image, CameraModel.from_fovy(1.0, 320, 240), np.eye(4), 0.0)


def test_hidden_outline_share_counts_the_covered_boundary_pixels():
    alone = np.zeros((30, 30), bool)
    alone[5:25, 5:25] = True  # a 20 x 20 px square: 76 boundary pixels
    assert hidden_outline_share(alone, alone) == 0.0
    seen = alone.copy()
    seen[:, 15:] = False  # its right half covered: 10 + 10 + 18 of them
    assert hidden_outline_share(seen, alone) == pytest.approx(38 / 76)
    seen[:, 14] = False  # a covered interior column adds nothing but its two ends
    assert hidden_outline_share(seen, alone) == pytest.approx(40 / 76)
    assert hidden_outline_share(alone, np.zeros_like(alone)) == 0.0
