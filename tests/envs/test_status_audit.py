"""The audit of the model tracker's OK against ground truth."""

from __future__ import annotations

import numpy as np
import pytest

from envs.status_audit import ModelTrackAudit, symmetric_pose_error
from servo.geometry.se3 import so3_exp
from servo.interfaces import ModelTrack, TrackStatus


def pose(t=(0.0, 0.0, 0.5), w=(0.0, 0.0, 0.0)) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = so3_exp(np.array(w, float)), t
    return T


def test_a_box_half_turned_about_z_or_a_spun_can_is_not_an_error():
    truth = pose(w=(0.3, -0.2, 0.1))
    half = truth.copy()
    half[:3, :3] = truth[:3, :3] @ np.diag([-1.0, -1.0, 1.0])
    assert symmetric_pose_error(half, truth, "rice_package") == pytest.approx((0.0, 0.0), abs=1e-6)
    spun = truth.copy()
    spun[:3, :3] = truth[:3, :3] @ so3_exp(np.array([0.0, 0.0, 1.0]))
    assert symmetric_pose_error(spun, truth, "soda_can")[1] == pytest.approx(0.0, abs=1e-6)
    assert symmetric_pose_error(spun, truth, "rice_package")[1] == pytest.approx(57.3, abs=0.1)
    tilted = truth.copy()
    tilted[:3, :3] = truth[:3, :3] @ so3_exp(np.array([0.1, 0.0, 0.0]))
    assert symmetric_pose_error(tilted, truth, "soda_can")[1] == pytest.approx(5.73, abs=0.01)


class Scripted:
    """Returns the given tracks in turn."""

    def __init__(self, tracks):
        self.tracks = list(tracks)

    def start(self, frame, label, T_cam_obj):
        return self.tracks.pop(0)

    def update(self, frame):
        return self.tracks.pop(0)


def test_only_ok_tracks_count_and_each_is_judged_once():
    truth = pose()
    near = pose(t=(0.004, 0.0, 0.5), w=(0.0, 0.03, 0.0))  # 4 mm, 1.7°
    off = pose(t=(0.02, 0.0, 0.5))  # 2 cm
    turned = pose(w=(0.0, 0.0, 0.2))  # 11.5°
    ok = lambda T: ModelTrack(T, np.eye(6), TrackStatus.OK)  # noqa: E731
    lost = ModelTrack(off, np.eye(6), TrackStatus.LOST)
    audit = ModelTrackAudit(Scripted([ok(near), ok(off), lost, ok(turned)]))
    audit.start(None, "rice_package", truth)
    audit.update(None)
    audit.judge(truth, "rice_package")
    assert (audit.ok, audit.wrong) == (2, 1)
    audit.update(None)  # LOST, however far off: not an OK to judge
    audit.update(None)
    audit.judge(truth, "rice_package")
    audit.judge(truth, "rice_package")  # nothing new since
    assert (audit.ok, audit.wrong) == (3, 2)


def test_the_summary_pools_the_episodes_reports_and_says_the_share_wrong():
    from envs.evaluate import format_summary, summarise

    base = {"success": True, "failure": None, "wall_time_s": 1.0, "sim_time_s": 1.0}
    records = [
        base | {"seed": 0, "model_track_ok": 300, "model_track_ok_wrong": 3},
        base | {"seed": 1, "model_track_ok": 100, "model_track_ok_wrong": 0},
        base | {"seed": 2},  # an exception record: no audit
    ]
    summary = summarise(records)
    assert summary["model_track_ok"] == {"reports": 400, "wrong": 3, "share_wrong": 0.0075}
    assert "400 reports, 3 beyond 1 cm or 5° of the truth (0.75 %)" in format_summary(summary)
