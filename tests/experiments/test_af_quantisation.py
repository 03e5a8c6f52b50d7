"""The action-fusion bin study: its error floor obeys the bins' geometry."""

import math

import numpy as np

from experiments import af_quantisation as aq


def _moving_patch(n: int = 25, speed=(3.0, 1.0)):
    """Frames (n, 120, 160, 3) uint8 of a red textured square moving at ``speed`` px/frame
    on a grey checker, and its centre (n, 2) [px]."""
    rng = np.random.default_rng(0)
    v, u = np.mgrid[0:120, 0:160]
    background = np.where(((u // 8) + (v // 8)) % 2, 150, 110).astype(np.uint8)
    patch = np.zeros((20, 20, 3), np.uint8)
    patch[..., 0] = rng.integers(150, 255, (20, 20))
    patch[..., 1] = rng.integers(0, 60, (20, 20))
    patch[..., 2] = rng.integers(0, 60, (20, 20))
    frames, centres = [], []
    for k in range(n):
        img = np.repeat(background[..., None], 3, axis=2).copy()
        c = np.array([40.0, 50.0]) + k * np.asarray(speed)
        u0, v0 = int(round(c[0])) - 10, int(round(c[1])) - 10
        img[v0 : v0 + 20, u0 : u0 + 20] = patch
        frames.append(img)
        centres.append([u0 + 9.5, v0 + 9.5])
    return np.array(frames), np.array(centres)


def test_the_ideal_vote_errs_no_more_than_its_bins_allow():
    frames, centre = _moving_patch()
    box0 = (centre[0, 0] - 10, centre[0, 1] - 10, 20.0, 20.0)
    visible = np.ones(len(frames), bool)
    pos, _, floor = aq.run_af(frames, box0, aq.PAPER_BINS, centre, visible)
    assert len(floor) >= 15  # it tracks the patch
    assert np.nanmax(np.linalg.norm(pos - centre, axis=1)) < 6.0
    for need, ideal, _ in floor:
        if need < 0.5:  # the "wait" bin: no move
            assert ideal == np.float64(need) or abs(ideal - need) < 1e-9
        elif need < 9.5:  # half a 0.5 px speed bin and half a 45° sector
            assert ideal <= 0.25 + 2 * need * math.sin(math.pi / 16) + 1e-9
