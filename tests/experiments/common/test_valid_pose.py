"""The valid-pose SVMs' libraries: a tracked clip or stretch is kept out of its own."""

from __future__ import annotations

import numpy as np
import pytest

from experiments.common import valid_pose
from experiments.common.sequences import segment


def test_a_stretch_left_out_keeps_its_frames_and_their_guard_out_of_the_library():
    # features = (clip id, frame index): which poses a library holds, read off its rows
    library = {
        name: np.stack([np.full(n, i), np.arange(n)], axis=1)[:, None, :].astype(float)
        for i, (name, n) in enumerate((("a", 300), ("b", 50)))
    }
    assert segment("a@120") == ("a", 120) and segment("b") == ("b", 0)
    with pytest.raises(SystemExit, match="clip@first_frame"):
        segment("a@x")
    out = valid_pose.library_without(library, "a", None)
    assert set(out[:, 0]) == {1.0} and len(out) == 50
    out = valid_pose.library_without(library, "a", (120, 220))
    own = out[out[:, 0] == 0, 1]
    g = valid_pose.GUARD_FRAMES
    assert len(out) == 50 + 300 - (220 + g - (120 - g) + 1)
    assert own.max() == 299 and own.min() == 0
    assert not np.any((own >= 120 - g) & (own <= 220 + g))  # nothing tracked, nothing near
