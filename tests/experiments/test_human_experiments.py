"""Helpers of the human-capture experiment scripts."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from experiments import apf_tracking as apf
from experiments import articulated_tracking as at
from experiments import constrained_tracking as ct
from experiments import kinematics as kin
from experiments import temporal_sfs as tsfs
from experiments import visual_hull as vh
from experiments.common import RowLog, read_rows


def test_the_turntable_turns_the_whole_body_about_the_vertical():
    from servo.human.common.body import quat_to_matrix

    q0 = np.zeros(63)
    q0[:3] = (0.3, 0.1, 1.0)
    q0[3:7] = (math.cos(0.3), math.sin(0.3), 0.0, 0.0)  # some tilt of the root
    q = tsfs._turned(q0, math.radians(30))
    Rz = quat_to_matrix([math.cos(math.radians(15)), 0, 0, math.sin(math.radians(15))])
    assert np.allclose(quat_to_matrix(q[3:7]), Rz @ quat_to_matrix(q0[3:7]))
    assert np.allclose(q[:3], Rz @ q0[:3]) and np.array_equal(q[7:], q0[7:])


def test_iou_of_silhouettes():
    a = np.zeros((4, 4), bool)
    b = np.zeros((4, 4), bool)
    a[:2], b[1:3] = True, True
    assert vh._iou(a, b) == 4 / 12 and vh._iou(a, a) == 1.0
    assert vh._iou(np.zeros((2, 2), bool), np.zeros((2, 2), bool)) == 1.0


def test_the_acquisition_moves_one_limb_from_the_rest_pose():
    from servo.human.common.body import BodyModel

    rest = np.linspace(0.0, 0.5, 12)
    q0 = kin.exercise(rest, [7, 8, 9], False, 0, 8)
    assert np.array_equal(q0, rest)  # frame 0 is the rest pose
    q = kin.exercise(rest, [7, 8, 9], False, 3, 8)
    assert np.array_equal(q[:7], rest[:7]) and np.array_equal(q[10:], rest[10:])
    assert np.all(np.abs(q[7:10] - rest[7:10]) <= 2 * kin.AMPLITUDE_RAD)
    assert kin.exercise(rest, [11], True, 7, 8)[11] == rest[11] + kin.HINGE_RAD
    # a two-body chain: points on the child's capsule are on its subtree, the root's not
    eye = np.eye(3)
    model = BodyModel(
        ("root", "limb"), np.array([-1, 0]), np.array([[0, 0, 0], [0.5, 0, 0]], float),
        np.array([eye, eye]), ("hinge",), np.array([1]), np.array([[0, 0, 1.0]]),
        np.array([7]), np.zeros(1), np.array([0, 1]),
        np.array([[[0, 0, -0.2], [0, 0, 0.2]], [[0.05, 0, 0], [0.4, 0, 0]]]),
        np.array([0.1, 0.05]), 8,
    )  # fmt: skip
    q = np.array([0, 0, 1, 1, 0, 0, 0, 0.0])
    points = np.array([[0.1, 0, 1.0], [0.7, 0.05, 1.0], [0.0, 0.0, 1.3]])
    assert kin.on_subtree(model, q, 1, points).tolist() == [False, True, False]
    assert kin.on_subtree(model, q, 0, points).all()


def test_apf_summary_averages_segments_and_names_the_worst():
    rows = [
        {"clip": "c", "method": "apf", "frame": k, "mpjpe_mm": 10.0 * k, "sdiff": 0.0,
         "model_inside_hull": 0.8, "hull_covered": 0.6, "seconds": 1.0, "filter_s": 1.0,
         "refine_s": 0.5, "diff_head": 0.1 * k, "diff_lhand": 0.5, "diff_rfoot": float("nan")}
        for k in (1, 2)
    ]  # fmt: skip
    (s,) = apf.summarise(rows)
    # head 0.15 and left hand 0.5 on average; the foot has no voxels and no say
    assert s["SDiff_mean_%"] == round(100 * (0.15 + 0.5) / 2, 1)
    assert s["worst_segment"] == "lhand 50 %" and s["MPJPE_mm"] == 15.0
    header, table = apf.per_segment_table(rows)
    assert header[2:] == ["head", "lhand", "rfoot"] and table[0][2:4] == ["15", "50"]


def test_apf_runs_made_apart_merge_into_one_summary(tmp_path):

    def run(folder, clip, diff):
        folder.mkdir()
        with (folder / "frames.csv").open("w", newline="") as fh:
            log = RowLog(fh)
            for k in (1, 2):
                log.write({"clip": clip, "method": "apf", "frame": k, "mpjpe_mm": 10.0,
                           "sdiff": diff, "model_inside_hull": 0.8, "hull_covered": 0.7,
                           "seconds": 1.0, "filter_s": 1.0, "refine_s": 0.0,
                           "diff_head": diff, "diff_lhand": diff, "diff_rfoot": diff,
                           "diff_rcalf": diff})  # fmt: skip
        (folder / "summary.md").write_text(f"# t\n\nsetting of {clip}\n")

    run(tmp_path / "a", "charleston1", 0.1)
    run(tmp_path / "b", "backflip", 0.3)
    apf.merge([tmp_path / "a", tmp_path / "b"], tmp_path / "m")
    merged = apf.read_rows(tmp_path / "m" / "frames.csv")
    assert len(merged) == 4 and {r["clip"] for r in merged} == {"charleston1", "backflip"}
    assert merged[0]["sdiff"] == 0.1 and isinstance(merged[0]["frame"], float)
    text = (tmp_path / "m" / "summary.md").read_text()
    assert "setting of charleston1" in text and "setting of backflip" in text
    assert "| backflip | apf | 2 | 30.0 |" in text and "| charleston1 | apf | 2 | 10.0 |" in text
    with pytest.raises(SystemExit, match="no frames.csv"):
        apf.merge([tmp_path / "nowhere"], tmp_path / "m2")


def test_constrained_summary_pools_the_seeds(tmp_path):
    rows = [
        {"seed": sd, "set": "easy", "clip": "a", "tracker": t, "frame": k,
         "correct": int(k <= (2 if sd == 0 else 4)), "mean_err_mm": 20.0, "seconds": 0.1,
         "hidden_limbs": int(k >= 3)}  # a limb hidden in frames 3 and 4
        for sd in (0, 1) for t in ct.TRACKERS for k in range(1, 5)
    ]  # fmt: skip

    class Args:
        views, frames, C, sigma, out, fps = "cam0", 4, 100.0, 2.0, tmp_path, 10.0
        mirror, joint_prior, svm_rounds, rosen_steps, svm_gate = False, 1e-3, 8, 5, 25.0
        negative_hinges, slow, occluded = "joint-ranges", 0.2, 15.0

    ct.write_summary(
        rows, {"a": {"speed": 0.1, "hidden": 50.0, "frames": 4}}, {"easy": ["a"]}, Args
    )
    text = (tmp_path / "summary.md").read_text()
    assert "| easy | 75.0 % (50 / 100) |" in text  # 6 of 8 frames; seed 0: 2/4, seed 1: 4/4
    assert "10 fps" in text and "Sets given." in text
    assert "| easy | a | 0.10 | 50 | 4 |" in text  # a limb hidden in half the frames
    assert "easy +0.0 / +0.0" in text  # every tracker the same rows: no margin
    # the frames split by self-occlusion: seed 0 lost exactly the two with a limb hidden
    assert "| no limb hidden | 50 % | 100.0 % (100 / 100) |" in text
    assert "| a limb hidden | 50 % | 50.0 % (0 / 100) |" in text
    assert "| easy: a limb hidden | 50 % | 50.0 % (0 / 100) |" in text  # and per set


def test_the_tracking_summary_counts_the_clip_frames_only():
    from servo.human.sfs.articulated_model import JOINTS, LIMBS

    rows = []
    for k in range(8):
        phase = "transition" if k < 3 else "clip"
        err = {f"err_{j}_mm": 10.0 for j in JOINTS}
        err["err_lknee_mm"] = 150.0 if k in (4, 5, 7) else 20.0  # beyond 10 cm: 2 in a row
        r = {"phase": phase, "status": "ok", "mpjpe_mm": 999.0 if phase == "transition" else 12.0,
             "track_s": 1.0, "torso_s": 0.4, "limbs_s": 0.5, **err}  # fmt: skip
        for j_prox, j_hinge, *_ in LIMBS:
            r |= {f"{j_prox}_{a}_{w}": 0.0 for a in "xyz" for w in ("est", "true")}
            r[f"{j_hinge}_est"], r[f"{j_hinge}_true"] = math.radians(5), 0.0
        rows.append(r)
    (s,) = at.summarise([{"clip": "c", "model": "m", "rows": rows}])
    assert s["frames"] == 5 and s["transition MPJPE [mm]"] == 999.0
    assert s["worst joint within 10 cm"] == "lknee 40 %" and s["longest run beyond 10 cm"] == 2
    assert s["elbow/knee angle error [deg]"] == "5.0 / 5.0 / 5.0 / 5.0"


def test_true_segment_motions_move_only_what_a_joint_turns():
    """apf_tracking's oracle: the rest pose to itself is no motion; bending the left elbow
    turns the left forearm and hand about the elbow and leaves every other segment."""
    from envs.capture import CaptureStudio
    from servo.human.apf.twist_skeleton import SEGMENT_NAMES

    studio = CaptureStudio()
    model, q = studio.body_model(), studio.model.qpos0.copy()
    studio.close()
    R, p = apf.segment_motions(model, q, q)
    assert np.allclose(R, np.eye(3), atol=1e-9) and np.allclose(p, 0.0, atol=1e-9)
    bent = q.copy()
    bent[model.joint_qadr[model.joint("lradiusrx")]] += 0.7
    R, p = apf.segment_motions(model, q, bent)
    moved = {SEGMENT_NAMES[s] for s in range(len(R)) if not np.allclose(R[s], np.eye(3))}
    assert moved == {"lforearm", "lhand"}
    elbow = model.forward(q)[0][model.body("lradius")]
    i = SEGMENT_NAMES.index("lforearm")
    assert np.allclose(R[i] @ elbow + p[i], elbow, atol=1e-9)  # it turns about the elbow
    angle = np.degrees(np.arccos((np.trace(R[i]) - 1) / 2))
    assert abs(angle - np.degrees(0.7)) < 1e-6


def test_runs_of_different_seeds_merge_into_one_summary(tmp_path):
    import csv

    measures = {"a": {"speed": 0.1, "hidden": 0.0, "frames": 2}}
    for sd in (0, 1):
        run = tmp_path / f"s{sd}"
        run.mkdir()
        ct.write_sequences(run / "sequences.csv", measures, {"easy": ["a"]}, measured=True)
        with (run / "frames.csv").open("w", newline="") as fh:
            columns = "seed set clip tracker frame correct mean_err_mm seconds hidden_limbs"
            w = csv.DictWriter(fh, [*columns.split(), "decision"])
            w.writeheader()
            for t in ct.TRACKERS:
                for k in (1, 2):  # seed 0 gets both frames right, seed 1 one of them
                    w.writerow({"seed": sd, "set": "easy", "clip": "a", "tracker": t, "frame": k,
                                "correct": int(sd == 0 or k == 1), "mean_err_mm": 10.0,
                                "seconds": 0.1, "hidden_limbs": 0, "decision": 0.5})  # fmt: skip
    args = ct.parse_args(["--merge", "x", "--out", str(tmp_path / "m")])
    ct.merge([tmp_path / "s0", tmp_path / "s1"], args)
    text = (tmp_path / "m" / "summary.md").read_text()
    assert "| easy | 75.0 % (100 / 50) |" in text  # 3 of 4 frames over both runs
    assert len(read_rows(tmp_path / "m" / "frames.csv", ("set", "clip", "tracker"))) == 12
    # measured sets are sorted again by the merge's thresholds: at 0.05 m/s "a" is fast
    args = ct.parse_args(["--merge", "x", "--out", str(tmp_path / "m3"), "--slow", "0.05"])
    ct.merge([tmp_path / "s0", tmp_path / "s1"], args)
    text = (tmp_path / "m3" / "summary.md").read_text()
    assert "| other | 75.0 % (100 / 50) |" in text and "| easy |" not in text
    with pytest.raises(SystemExit, match="no frames.csv"):
        ct.merge([tmp_path / "nowhere"], args)
    other = {"b": {"speed": 0.1, "hidden": 0.0, "frames": 2}}  # a run of other sequences
    ct.write_sequences(tmp_path / "s0" / "sequences.csv", other, {"easy": ["b"]}, measured=True)
    with pytest.raises(SystemExit, match=r"\['a'\] are not in"):
        ct.merge([tmp_path / "s0", tmp_path / "s1"], args)


def test_an_unknown_clip_is_an_error_not_a_rest_pose(tmp_path):
    """visual_hull used to fall back to a turning rest pose without a word."""
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    done = subprocess.run(
        [sys.executable, "-m", "experiments.visual_hull", "--clip", str(tmp_path / "no.amc"),
         "--out", str(tmp_path / "out")],
        capture_output=True, text=True, timeout=120, cwd=root,
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert f"no clip '{tmp_path / 'no.amc'}'" in done.stderr
    assert not (tmp_path / "out" / "studio.csv").exists()


def test_the_comparison_takes_any_amc_path_and_says_when_a_clip_is_too_short(tmp_path):
    """--clips takes a path to any .amc file; a stretch the clip does not have is an error
    naming the clip and its length, before any tracking; a missing clip names itself."""
    import subprocess
    import sys
    from pathlib import Path

    from envs.motion import AMC_SEGMENTS
    from experiments.common import clip_paths

    root = Path(__file__).resolve().parents[2]
    amc = tmp_path / "short.amc"
    lines = [":FULLY-SPECIFIED", ":DEGREES"]
    for k in range(1, 25):  # 0.2 s at 120 fps: 4 frames at 20 fps
        lines.append(str(k))
        lines += [f"{name} " + " ".join(["0"] * n) for name, n in AMC_SEGMENTS]
    amc.write_text("\n".join(lines) + "\n")
    assert clip_paths(tmp_path, [str(amc), "short"]) == [amc, amc]  # a path, or a name there
    with pytest.raises(SystemExit, match="no_such"):
        clip_paths(tmp_path, ["no_such"])
    done = subprocess.run(
        [sys.executable, "-m", "experiments.human_comparison", "--clips", str(amc),
         "--frames", "40", "--trackers", "002 T1", "--mocap", str(tmp_path),
         "--out", str(tmp_path / "out")],
        capture_output=True, text=True, timeout=300, cwd=root,
    )  # fmt: skip
    assert done.returncode != 0
    assert re.search(r"clip 'short' has \d frames at 20 fps; frames 0\.\.40 were", done.stderr)


@pytest.mark.parametrize(
    "script", ["apf_tracking", "articulated_tracking", "human_tracking", "human_comparison"]
)
def test_every_human_script_names_a_missing_clip_given_by_name_or_path(tmp_path, script):
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    missing = tmp_path / "elsewhere" / "dance.amc"
    done = subprocess.run(
        [sys.executable, "-m", f"experiments.{script}", "--clips", f"no_such,{missing}",
         "--mocap", str(tmp_path), "--out", str(tmp_path / "out")],
        capture_output=True, text=True, timeout=120, cwd=root,
    )  # fmt: skip
    assert done.returncode != 0
    assert f"clips not found: ['{tmp_path / 'no_such.amc'}', '{missing}']" in done.stderr
