"""Stretches of motion clips as the constrained-tracking experiment plays them, and the
easy / hard sets they are sorted into by measurement ([002 §8]'s S1 and S2).

A sequence is named ``"clip"`` or ``"clip@k"``: the stretch of a clip from its frame k
(counted at 20 fps, the pose library's rate, whatever rate it is tracked at).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

IN_PLACE = ("02_01", "07_01", "08_01", "09_01", "16_35", "35_01")  # walks and runs: a treadmill
MIN_STRETCH = 20  # the shortest candidate stretch: 1 s at 20 fps
SETS_RULE = (
    "easy: mean upper-body speed below {slow:g} m/s and a limb hidden in fewer than "
    "{occluded:g} % of the frames; hard: at least {slow:g} m/s and at least {occluded:g} %; "
    "other: the rest (slow with self-occlusions, or fast without)"
)


def segment(name: str) -> tuple[str, int]:
    """A sequence name "clip" or "clip@start" -> (clip, first frame at 20 fps)."""
    clip, _, start = name.partition("@")
    if start and not start.isdigit():
        raise SystemExit(f"sequence {name!r}: expected clip or clip@first_frame")
    return clip, int(start or 0)


def at_rate(start: int, frames: int, fps: float) -> tuple[int, int]:
    """A stretch from frame ``start`` (at 20 fps) tracked for ``frames`` frames at ``fps``:
    its first frame at fps, and the frames at 20 fps it spans (the library's rate)."""
    return int(round(start * fps / 20.0)), int(np.ceil(frames * 20.0 / fps))


def played(clip: str, motion) -> np.ndarray:
    """The poses (n, nq) the studio plays of a loaded clip: centred on the floor; a walk or
    a run of IN_PLACE held at its mean place, as on a treadmill (else it crosses the studio
    and leaves one static stereo head's view)."""
    q = motion.centred().qpos
    if clip in IN_PLACE:
        q = q.copy()
        q[:, :2] = q[:, :2].mean(axis=0)
    return q


def candidate_stretches(lengths: dict[str, int], span: int) -> list[str]:
    """Every stretch of ``span`` frames (at 20 fps) of each clip (name -> frames at 20 fps)
    as "clip" / "clip@k"; a clip's last one however short, if at least MIN_STRETCH."""
    return [
        name if start == 0 else f"{name}@{start}"
        for name, n in lengths.items()
        for start in range(0, n, span)
        if start == 0 or n - start >= MIN_STRETCH
    ]


def assign_sets(measures: dict[str, dict], slow_mps: float, occluded_pct: float) -> dict:
    """S1 and S2 of [002 §8] by measurement: sequence -> {"speed", "hidden"} (mean upper-body
    speed [m/s], share of frames with a limb hidden [%]) -> {"easy": [...], "hard": [...],
    "other": [...]} (SETS_RULE); an empty set is left out."""
    sets = {"easy": [], "hard": [], "other": []}
    for name, m in measures.items():
        fast, occluded = m["speed"] >= slow_mps, m["hidden"] >= occluded_pct
        sets["hard" if fast and occluded else "easy" if not (fast or occluded) else "other"].append(
            name
        )
    return {k: v for k, v in sets.items() if v}


def measured_sets(
    measures: dict, sorted_: list[str], whole_body: list[str], slow_mps: float, occluded_pct: float
) -> dict:
    """assign_sets of the sequences ``sorted_`` by ``slow_mps`` and ``occluded_pct``, then the
    whole-body set (not sorted: beyond [002]'s setting)."""
    sets = assign_sets({c: measures[c] for c in sorted_}, slow_mps, occluded_pct)
    if whole_body:
        sets["whole-body"] = list(whole_body)
    return sets


def sequence_poses(mocap: Path, studio, seq: str, frames: int, fps: float) -> np.ndarray:
    """The poses (n <= frames + 1, nq) the studio plays of a sequence "clip" / "clip@k"."""
    from envs.motion import load_clip

    name, start = segment(seq)
    q = played(name, load_clip(mocap / f"{name}.amc", studio.physics, fps=fps))
    first = at_rate(start, frames, fps)[0]
    q = q[first : first + frames + 1]
    if len(q) < 2:
        raise SystemExit(f"sequence {seq!r}: the clip ends before frame {start}")
    return q


def landmark_truth(model, q) -> np.ndarray:
    """(n, 8, 3) the upper-body landmarks [m] at the poses q (n, nq)."""
    from servo.human.constrained.limb_icp import LANDMARKS

    ids = [model.body(b) for b in LANDMARKS]
    return np.array([model.forward(x)[0][ids] for x in q])


def hidden_limbs(model, q, points_m) -> int:
    """How many of the six upper-body limbs the stereo points (M, 3) [m] leave unseen at the
    true pose q (nq,): fewer than the ICP's MIN_LIMB_POINTS (15) within its gate (6 cm) of
    the limb — hidden by another limb, turned away, or out of view."""
    from servo.human.constrained.limb_icp import MIN_LIMB_POINTS, UpperBody, icp_motions

    body, R, p = UpperBody.of_body(model, q)
    return int(np.sum(icp_motions(body, R, p, points_m)[2] < MIN_LIMB_POINTS))


def measure(studio, model, q, views, backgrounds, fps: float) -> dict:
    """What sorts a sequence (poses q (n, nq)) into a set: its mean upper-body speed
    relative to the thorax [m/s] and the share [%] of its frames (after the first) in which
    the stereo points leave a limb hidden at the true pose."""
    from servo.human.common.depth import person_points

    rel = landmark_truth(model, q)
    rel = rel - rel[:, :1]
    hidden = []
    for k in range(1, len(q)):
        studio.set_pose(q[k])
        frames = studio.frames(t=k / fps, cameras=tuple(views), depth=True)
        hidden.append(hidden_limbs(model, q[k], person_points(frames, backgrounds)) > 0)
    return {
        "speed": float(np.linalg.norm(np.diff(rel, axis=0), axis=2).mean() * fps),
        "hidden": 100.0 * float(np.mean(hidden)),
        "frames": len(q) - 1,
    }
