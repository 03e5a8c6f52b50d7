"""Edge model tracker on rendered props: recovery of a known motion, tracking, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from envs.tasks.model_tracking import render_model_sequence
from servo.errors import ConfigError
from servo.geometry.se3 import se3_exp, so3_log
from servo.interfaces import CameraFrame, TrackStatus
from servo.pose import EdgeModelTracker, EdgeTrackerConfig
from servo.pose.moving_edges import search_image

pytestmark = pytest.mark.render


@pytest.fixture(scope="module")
def box_sequence():
    return render_model_sequence(
        "rice_package", 3, 20, 0.55, 0.45, sweep_deg=15, occlusion=False, lighting_change=False
    )


def _frame(seq, k):
    return CameraFrame("standalone", seq.frames[k], seq.camera, np.eye(4), 0.04 * k)


def test_a_known_small_motion_is_recovered_in_one_frame(box_sequence):
    seq = box_sequence
    T_true = seq.T_cam_obj[5]
    moved = se3_exp(np.array([0.002, -0.0015, 0.003, 0.0, 0.01, -0.008])) @ T_true
    tracker = EdgeModelTracker()
    track = tracker.start(_frame(seq, 5), "rice_package", moved)
    assert track.status is TrackStatus.OK
    before = np.linalg.norm(moved[:3, 3] - T_true[:3, 3])
    after = np.linalg.norm(track.T_cam_obj[:3, 3] - T_true[:3, 3])
    assert after < 0.25 * before and after < 2.5e-3
    rot = np.degrees(np.linalg.norm(so3_log(T_true[:3, :3].T @ track.T_cam_obj[:3, :3])))
    assert rot < 1.0


def test_tracks_a_turning_approaching_box_within_tolerance(box_sequence):
    seq = box_sequence
    tracker = EdgeModelTracker()
    tracker.start(_frame(seq, 0), "rice_package", seq.T_cam_obj[0])
    errors = []
    for k in range(1, len(seq.frames)):
        track = tracker.update(_frame(seq, k))
        assert track.status is TrackStatus.OK
        T = seq.T_cam_obj[k]
        errors.append(np.linalg.norm(track.T_cam_obj[:3, 3] - T[:3, 3]) / np.linalg.norm(T[:3, 3]))
    assert np.median(errors) < 0.01  # 1 % of the distance


def test_a_pose_far_from_the_object_is_lost(box_sequence):
    seq = box_sequence
    wrong = seq.T_cam_obj[0].copy()
    wrong[0, 3] += 0.25  # 25 cm to the side: no edges of the model there
    track = EdgeModelTracker().start(_frame(seq, 0), "rice_package", wrong)
    assert track.status is TrackStatus.LOST


def test_bad_input_is_named(box_sequence):
    tracker = EdgeModelTracker()
    with pytest.raises(ConfigError, match="before start"):
        tracker.update(_frame(box_sequence, 0))
    with pytest.raises(ConfigError, match="finite"):
        tracker.start(_frame(box_sequence, 0), "rice_package", np.full((4, 4), np.nan))
    with pytest.raises(ConfigError, match="in front"):
        T = np.eye(4)
        T[2, 3] = -0.5
        tracker.start(_frame(box_sequence, 0), "rice_package", T)
    for cosine in (1.0, -1.5, float("nan")):
        with pytest.raises(ConfigError, match="min_contrast_cosine"):
            EdgeTrackerConfig(min_contrast_cosine=cosine)


def test_start_refines_a_coarse_initial_pose(box_sequence):
    """The refinement after the pose initialiser [004 §5.2]: 1 cm and 5° off, about the centre."""
    seq = box_sequence
    converged = 0
    rng = np.random.default_rng(7)
    for k in (0, 10, 19):
        T_true = seq.T_cam_obj[k]
        for _ in range(3):
            v, w = rng.normal(size=3), rng.normal(size=3)
            xi = np.concatenate(
                [0.01 * v / np.linalg.norm(v), np.radians(5) * w / np.linalg.norm(w)]
            )
            track = EdgeModelTracker().start(_frame(seq, k), "rice_package", T_true @ se3_exp(xi))
            err_t = np.linalg.norm(track.T_cam_obj[:3, 3] - T_true[:3, 3])
            err_r = np.degrees(np.linalg.norm(so3_log(T_true[:3, :3].T @ track.T_cam_obj[:3, :3])))
            converged += track.status is TrackStatus.OK and err_t < 3e-3 and err_r < 1.5
    assert converged >= 8  # of 9 (7 without the pyramid level)


def test_projection_error_is_small_at_the_true_pose_and_large_off_it(box_sequence):
    """The model's edges lie along the image gradient at the true pose; turned 10° and
    moved 2 cm they cross it, and a measurement forced there is refused."""
    seq = box_sequence
    tracker = EdgeModelTracker()
    tracker.start(_frame(seq, 5), "rice_package", seq.T_cam_obj[5])
    frame = _frame(seq, 5)
    intensities = search_image(frame.image)
    at_truth = tracker.projection_error(intensities, frame, seq.T_cam_obj[5])
    off = se3_exp(np.array([0.012, -0.012, 0.01, 0.1, -0.1, 0.1])) @ seq.T_cam_obj[5]
    away = tracker.projection_error(intensities, frame, off)
    assert at_truth < 15.0 and away > 25.0
    strict = EdgeModelTracker(EdgeTrackerConfig(max_projection_error_deg=at_truth - 1.0))
    assert strict.start(frame, "rice_package", seq.T_cam_obj[5]).status is TrackStatus.LOST


def test_a_run_of_frames_with_a_high_projection_error_loses_the_track(box_sequence):
    """Frames that match edges but stay above the drift projection error: OK for
    drift_frames - 1 of them, then LOST until start() (a locked-on wrong outline); a
    start resets the count."""
    seq = box_sequence
    config = EdgeTrackerConfig(drift_projection_error_deg=0.0, drift_frames=4)
    tracker = EdgeModelTracker(config)
    tracker.start(_frame(seq, 0), "rice_package", seq.T_cam_obj[0])
    status = [tracker.update(_frame(seq, k)).status for k in range(1, 9)]
    assert status[:3] == [TrackStatus.OK] * 3
    assert status[3:] == [TrackStatus.LOST] * 5  # stays lost, though every frame matches
    tracker.start(_frame(seq, 9), "rice_package", seq.T_cam_obj[9])
    assert tracker.update(_frame(seq, 10)).status is TrackStatus.OK


def test_faces_seen_at_the_last_accepted_pose_keep_the_lower_width_threshold(box_sequence):
    """After an accepted frame the faces visible at its pose may narrow to
    keep_face_width_px before they are hidden; the others need min_face_width_px."""
    seq = box_sequence
    config = EdgeTrackerConfig(min_face_width_px=4.0, keep_face_width_px=2.5)
    tracker = EdgeModelTracker(config)
    assert tracker.config.keep_face_width_px == 2.5
    track = tracker.start(_frame(seq, 0), "rice_package", seq.T_cam_obj[0])
    assert track.status is TrackStatus.OK
    seen = tracker.last.nodes.faces_visible  # at the pose of the frame's last pass
    truth = tracker.wireframe.visible_samples(seq.T_cam_obj[0], seq.camera, 3.0, np.radians(87))
    assert np.array_equal(seen, truth.faces_visible) and 1 <= seen.sum() <= 3
    thresholds = np.asarray(tracker.face_width_thresholds())
    assert np.array_equal(thresholds, np.where(seen, 2.5, 4.0))
    with pytest.raises(ConfigError, match="keep_face_width_px"):
        EdgeTrackerConfig(min_face_width_px=4.0, keep_face_width_px=5.0)


def test_a_start_beyond_the_basin_never_reports_a_wrong_pose_after_five_frames(box_sequence):
    """Started 4 cm and 25° off (beyond the refinement's basin, as from a wrong initial
    pose): from the 6th frame on, every frame the track reports OK is within 1 cm and 5°
    of the truth (it was confirmed only where its edges' directions match, or is LOST)."""
    seq = box_sequence
    rng = np.random.default_rng(7)
    for _ in range(4):
        v, w = rng.normal(size=3), rng.normal(size=3)
        xi = np.concatenate([0.04 * v / np.linalg.norm(v), np.radians(25) * w / np.linalg.norm(w)])
        tracker = EdgeModelTracker()
        tracker.start(_frame(seq, 0), "rice_package", seq.T_cam_obj[0] @ se3_exp(xi))
        for k in range(1, 14):
            track = tracker.update(_frame(seq, k))
            if k >= 5 and track.status is TrackStatus.OK:
                T = seq.T_cam_obj[k]
                assert np.linalg.norm(track.T_cam_obj[:3, 3] - T[:3, 3]) < 0.01
                dR = T[:3, :3].T @ track.T_cam_obj[:3, :3]
                turned = min(  # the box's half-turn about z, which its edges cannot tell
                    np.linalg.norm(so3_log(dR @ np.diag(d)))
                    for d in ((1.0, 1.0, 1.0), (-1.0, -1.0, 1.0))
                )
                assert np.degrees(turned) < 5.0


def test_an_unconfirmed_start_is_lost_then_given_up(box_sequence):
    """A track is OK only once a frame's projection error is low enough; its accepted but
    unconfirmed frames are LOST and count towards giving up (max_coast_frames)."""
    seq = box_sequence
    never = EdgeTrackerConfig(confirm_projection_error_deg=-1.0)
    tracker = EdgeModelTracker(never)
    assert tracker.start(_frame(seq, 0), "rice_package", seq.T_cam_obj[0]).status is (
        TrackStatus.LOST
    )
    assert tracker.last.ok  # the measurement itself was accepted
    for k in range(1, never.max_coast_frames + 1):
        assert tracker.update(_frame(seq, k)).status is TrackStatus.LOST
    assert tracker.health.given_up
    confirmed = EdgeModelTracker()  # the default threshold: the truth confirms at once
    assert confirmed.start(_frame(seq, 0), "rice_package", seq.T_cam_obj[0]).status is (
        TrackStatus.OK
    )


def test_frames_outside_the_ok_band_report_lost_while_the_filter_follows_them(box_sequence):
    """A band below every frame's projection error: each frame LOST, the reported pose
    still the followed one (not a coast), the track never given up; a band around the
    correct frames' figures: each frame OK."""
    seq = box_sequence
    strict = EdgeModelTracker(EdgeTrackerConfig(ok_projection_error_deg=0.5))
    wide = EdgeModelTracker(EdgeTrackerConfig(ok_projection_error_deg=30.0, ok_match_share=0.3))
    for tracker in (strict, wide):
        tracker.start(_frame(seq, 0), "rice_package", seq.T_cam_obj[0])
    for k in range(1, 10):
        s, w = strict.update(_frame(seq, k)), wide.update(_frame(seq, k))
        assert s.status is TrackStatus.LOST and w.status is TrackStatus.OK
        assert np.linalg.norm(s.T_cam_obj[:3, 3] - seq.T_cam_obj[k][:3, 3]) < 0.01
    assert not strict.health.given_up
    with pytest.raises(ConfigError, match="ok_match_share in"):
        EdgeTrackerConfig(ok_match_share=1.5)
