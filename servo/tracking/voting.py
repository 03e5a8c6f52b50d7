"""Weighted plurality approval voting and the two fusions, [004 §4.1], [004 §4.4].

Response fusion [004 eqs. 18–19]: the votes d(x) = sum_i w_i O_i(x) over the
window of attention; the pixels with the maximal vote are kept and the
measurement is their first moment.

Action fusion [004 eqs. 20–25]: each cue votes for a direction (8 bins) and a
speed (20 bins of 0.5 px) of the target's motion from its predicted position,
with neighbourhood voting (half a vote to each adjacent bin); the measurement
is the prediction moved by the winning direction at the winning speed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from servo.errors import ConfigError
from servo.tracking.window import Window

N_DIRECTIONS = 8  # R, RU, U, LU, L, LD, D, RD [004 eq. 20]
N_SPEEDS = 20
SPEED_BIN_PX = 0.5
NEIGHBOUR_VOTE = 0.5


def weighted_plurality(responses: list[np.ndarray], weights) -> np.ndarray:
    """Votes d(x) = sum_i w_i O_i(x) [004 eqs. 5, 18] for responses of equal shape."""
    votes = np.zeros_like(responses[0], dtype=np.float64)
    for w, r in zip(weights, responses, strict=True):
        if w != 0.0:
            votes += w * r
    return votes


def plurality_winners(votes: np.ndarray, tolerance: float = 1e-9) -> np.ndarray:
    """Boolean mask of the actions with the maximal vote [004 eq. 6]; ties all win."""
    top = votes.max()
    return votes >= top - tolerance * max(1.0, abs(top))


def response_fusion(responses: list[np.ndarray], weights, window: Window):
    """(measurement (u, v) [px], winners): the first moment of the maximally voted pixels
    [004 eq. 19] and their boolean mask over the window; (None, None) when nothing is voted."""
    votes = weighted_plurality(responses, weights)
    if votes.max() <= 0.0:
        return None, None
    winners = plurality_winners(votes)
    # the winners' mean pixel from their column and row counts
    columns = winners.sum(axis=0)
    rows = winners.sum(axis=1)
    count = float(columns.sum())
    z = np.array(
        [
            window.u0 + float(columns @ np.arange(len(columns))) / count,
            window.v0 + float(rows @ np.arange(len(rows))) / count,
        ]
    )
    return z, winners


@dataclass(frozen=True)
class ActionBins:
    """The bins of action fusion's vote: ``directions`` sectors of the image plane and
    ``speeds`` bins of ``speed_bin_px`` [px per frame]; a larger motion falls in the last
    speed bin. Default: the paper's 8 directions and 20 bins of 0.5 px [004 §4.4.2]."""

    directions: int = N_DIRECTIONS
    speeds: int = N_SPEEDS
    speed_bin_px: float = SPEED_BIN_PX

    def __post_init__(self) -> None:
        if self.directions < 4 or self.speeds < 2 or not self.speed_bin_px > 0:
            raise ConfigError(
                f"ActionBins needs >= 4 directions, >= 2 speeds and a positive bin width, "
                f"got {self}"
            )


PAPER_BINS = ActionBins()


def direction_bin(action: np.ndarray, directions: int = N_DIRECTIONS) -> int:
    """Bin of an image displacement (du, dv): 0 = right, counter-clockwise (with 8 bins
    up = 2)."""
    angle = np.arctan2(-action[1], action[0])  # image v points down
    return int(np.round(angle / (2 * np.pi / directions))) % directions


def direction_vector(bin_index: int, directions: int = N_DIRECTIONS) -> np.ndarray:
    """Unit image displacement (du, dv) of a direction bin (the S of [004 eq. 25])."""
    angle = bin_index * 2 * np.pi / directions
    return np.array([np.cos(angle), -np.sin(angle)])


def speed_bin(action: np.ndarray, bins: ActionBins = PAPER_BINS) -> int:
    return int(min(bins.speeds - 1, np.linalg.norm(action) // bins.speed_bin_px))


def bin_speed(speed_bin_index: int, bins: ActionBins = PAPER_BINS) -> float:
    """The step [px] a speed bin moves by: its centre; bin 0 is "wait" (no move)."""
    return 0.0 if speed_bin_index == 0 else (speed_bin_index + 0.5) * bins.speed_bin_px


def action_fusion(
    actions: list[np.ndarray | None],
    weights,
    predicted: np.ndarray,
    bins: ActionBins = PAPER_BINS,
):
    """Measurement (u, v): the prediction moved by the voted direction and speed [004 eq. 25].

    Returns (measurement or None, direction histogram (directions,), speed histogram
    (speeds,)).
    """
    n_dir, n_speed = bins.directions, bins.speeds
    directions = np.zeros(n_dir)
    speeds = np.zeros(n_speed)
    for a, w in zip(actions, weights, strict=True):
        if a is None or w == 0.0:
            continue
        d, s = direction_bin(a, n_dir), speed_bin(a, bins)
        directions[d] += w
        directions[(d - 1) % n_dir] += NEIGHBOUR_VOTE * w
        directions[(d + 1) % n_dir] += NEIGHBOUR_VOTE * w
        speeds[s] += w
        if s > 0:
            speeds[s - 1] += NEIGHBOUR_VOTE * w
        if s < n_speed - 1:
            speeds[s + 1] += NEIGHBOUR_VOTE * w
    if speeds.sum() == 0.0:
        return None, directions, speeds
    d_star = int(np.argmax(directions))
    s_star = int(np.argmax(speeds))
    step = bin_speed(s_star, bins)
    return predicted + step * direction_vector(d_star, n_dir), directions, speeds


def quantised_action(action: np.ndarray, bins: ActionBins = PAPER_BINS) -> np.ndarray:
    """The displacement action fusion moves by when every cue votes ``action`` (2,) [px]:
    the floor its bins put under its error."""
    step = bin_speed(speed_bin(action, bins), bins)
    return step * direction_vector(direction_bin(action, bins.directions), bins.directions)
