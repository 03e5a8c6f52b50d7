"""The valid-pose SVMs of the human experiments ([002 §6.2]): trained on the pose library
(``envs.human_library.pose_library``) without the tracked clip, or without its stretch.
"""

from __future__ import annotations

import numpy as np

from experiments.common.sequences import segment

GUARD_FRAMES = 40  # 2 s at 20 fps kept out of the library either side of a tracked stretch


def library_without(library: dict, clip: str, stretch: tuple[int, int] | None) -> np.ndarray:
    """(M, F) library features without ``clip`` — or, with ``stretch`` (first, last frame),
    without the clip's frames from GUARD_FRAMES before the stretch to GUARD_FRAMES after."""
    parts = [f for name, f in library.items() if name != clip]
    if stretch is not None:
        own = library[clip]
        keep = np.ones(len(own), dtype=bool)
        keep[max(stretch[0] - GUARD_FRAMES, 0) : stretch[1] + GUARD_FRAMES + 1] = False
        parts.append(own[keep])
    return np.concatenate(parts).reshape(-1, next(iter(library.values())).shape[-1])


def train_svms(
    library, sequences, frames, model, ranges, C: float, sigma: float, seed: int, stretch=True
):
    """Per sequence name: (SVM without its clip, SVM without its stretch — None unless
    ``stretch``); ranges: (J, 2) hinge ranges [rad] for the random negatives."""
    from servo.human.constrained.pose_prior import ValidPoseSvm, pose_features, random_poses

    negatives = pose_features(model, random_poses(model, ranges, 6000, np.random.default_rng(seed)))
    clip_out, out = {}, {}
    for name in sequences:
        clip, start = segment(name)
        if clip not in clip_out:
            clip_out[clip] = ValidPoseSvm(C, sigma).fit(
                library_without(library, clip, None), negatives
            )
        stretch_out = None
        if stretch:
            valid = library_without(library, clip, (start, start + frames))
            stretch_out = ValidPoseSvm(C, sigma).fit(valid, negatives)
        out[name] = (clip_out[clip], stretch_out)
    return out
