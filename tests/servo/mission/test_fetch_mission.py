"""The fetch state machine with scripted perception (no simulator)."""

import numpy as np
import pytest

from servo.errors import ConfigError
from servo.geometry.camera import CameraModel
from servo.interfaces import CameraFrame, Detection, Observation, Track2D, TrackStatus
from servo.mission.fetch import (
    FailureReason,
    FetchConfig,
    FetchMission,
    Phase,
    projected_window,
)

CAM = CameraModel.from_fovy(1.0, 320, 240)


def obs(t):
    frame = CameraFrame("hand", np.zeros((240, 320, 3), np.uint8), CAM, np.eye(4), t)
    return Observation(t, {"hand": frame}, np.zeros(6), np.zeros(6), 0.1, 0.0, np.eye(4), np.eye(4))


class NeverFinds:
    def detect(self, frame, label):
        return None


class CountsCalls(NeverFinds):
    def __init__(self):
        self.calls = 0

    def detect(self, frame, label):
        self.calls += 1
        return None


def test_searching_runs_the_detector_at_its_own_rate_not_every_step():
    detector = CountsCalls()
    m = FetchMission("rice_package", detector, LosesTrack(), None, None)
    steps = 250  # 10 s at 25 Hz
    for k in range(steps):
        m.step(obs(0.04 * k))
    assert detector.calls == int(steps * 0.04 / m.config.search_detect_period_s)


class FindsOnce:
    def __init__(self):
        self.calls = 0

    def detect(self, frame, label):
        self.calls += 1
        return Detection(label, (150, 110, 20, 20), 2.0) if self.calls == 1 else None


class LosesTrack:
    def start(self, frame, detection):
        return self.update(frame)

    def update(self, frame):
        return Track2D(np.full(2, np.nan), np.zeros(2), (0, 0, 0, 0), TrackStatus.LOST)


def test_target_never_seen_fails_as_not_found_after_searching():
    m = FetchMission("rice_package", NeverFinds(), LosesTrack(), None, None)
    turns = []
    t = 0.0
    while not m.finished and t < 100:
        cmd = m.step(obs(t))
        turns.append(cmd.base_twist[2])
        t += 0.04
    assert m.phase is Phase.FAILED and m.failure is FailureReason.NOT_FOUND
    assert m.failure_phase is Phase.RECOGNISE
    assert t < m.config.timeouts[Phase.RECOGNISE] + 0.5
    assert min(turns[:-1]) > 0  # it searched by turning the base


def test_lost_track_searches_then_fails_with_lost_track():
    m = FetchMission("rice_package", FindsOnce(), LosesTrack(), None, None)
    m.step(obs(0.0))
    assert m.phase is Phase.TRANSPORT
    t = 0.04
    while not m.finished and t < 100:
        cmd = m.step(obs(t))
        t += 0.04
    assert m.failure is FailureReason.LOST_TRACK and m.failure_phase is Phase.TRANSPORT
    assert "transport" in m.status().phase_durations
    assert cmd.base_twist is not None


# The hand camera looking along the base's x axis (image right = base -y, down = -z),
# 0.5 m above the base's centre.
T_BASE_HAND = np.array(
    [[0.0, 0.0, 1.0, 0.0], [-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.5], [0.0, 0.0, 0.0, 1.0]]
)


def obs_hand(t):
    frame = CameraFrame("hand", np.zeros((240, 320, 3), np.uint8), CAM, T_BASE_HAND, t)
    return Observation(t, {"hand": frame}, np.zeros(6), np.zeros(6), 0.1, 0.0, np.eye(4), np.eye(4))


class TracksThenLoses:
    """OK for ``frames`` updates at an image position and apparent height, then LOST."""

    def __init__(self, position_px, height_px, frames=5):
        self.position, self.height, self.frames, self.updates = position_px, height_px, frames, 0

    def start(self, frame, detection):
        return self.update(frame)

    def update(self, frame):
        self.updates += 1
        if self.updates > self.frames:
            return LosesTrack().update(frame)
        u, v = self.position
        window = (u - self.height / 4, v - self.height / 2, self.height / 2, self.height)
        return Track2D(np.array(self.position, float), np.zeros(2), window, TrackStatus.OK)


def search_after_loss(distance_m, u_px, period=0.04):
    """Base twists (N, 3) from the step the track is lost on, and the mission."""
    height_px = CAM.fy * 0.2 / distance_m  # rice_package: 0.2 m tall
    m = FetchMission(
        "rice_package", FindsOnce(), TracksThenLoses((u_px, 120.0), height_px), None, None
    )
    twists, t = [], 0.0
    while not m.finished and t < 20:
        cmd = m.step(obs_hand(t))
        if m._lost_at is not None:
            twists.append(cmd.base_twist)
        t += period
    return np.array(twists), m


def test_lost_close_up_holds_still_backs_off_then_turns_towards_the_last_side():
    twists, m = search_after_loss(0.8, u_px=260.0)  # right of centre, near the stand-off
    c, period = m.config, 0.04
    hold = int(round(c.search_hold_s / period))
    backoff = int(round(c.search_backoff_m / c.search_backoff_speed / period))
    np.testing.assert_array_equal(twists[: hold - 1], 0.0)  # the whole image searched first
    backing = twists[hold + 1 : hold + backoff - 1]
    assert len(backing) > 50
    np.testing.assert_allclose(
        backing, np.broadcast_to([-c.search_backoff_speed, 0, 0], backing.shape)
    )
    turns = twists[hold + backoff + 1 :]
    assert len(turns) > 10
    np.testing.assert_allclose(turns[:, 2], -c.search_turn_rate)  # right: clockwise


def test_lost_far_away_turns_towards_the_last_side_without_backing_off():
    twists, m = search_after_loss(2.0, u_px=60.0)  # left of centre, far
    hold = int(round(m.config.search_hold_s / 0.04))
    np.testing.assert_array_equal(twists[: hold - 1], 0.0)
    turns = twists[hold + 1 :]
    np.testing.assert_array_equal(turns[:, 0], 0.0)
    np.testing.assert_allclose(turns[:, 2], m.config.search_turn_rate)  # left: anticlockwise


class FixedPose:
    def __init__(self, T):
        self.T = T

    def initialize(self, frame, detection):
        return self.T.copy()


class LosesModelTrack:
    """``start_status`` (OK) at start, then LOST on every update."""

    start_status = TrackStatus.OK

    def __init__(self):
        self.starts = 0

    def start(self, frame, label, T_cam_obj):
        from servo.interfaces import ModelTrack

        self.starts += 1
        return ModelTrack(T_cam_obj, np.eye(6), self.start_status)

    def update(self, frame):
        from servo.interfaces import ModelTrack

        return ModelTrack(np.eye(4), np.eye(6), TrackStatus.LOST)


def test_lost_model_track_is_bridged_then_reinitialised_then_fails():
    T = np.eye(4)
    T[:3, 3] = [0.0, 0.3, 0.5]  # in front of the (identity) camera, below the hand
    tracker = LosesModelTrack()
    m = FetchMission("rice_package", FindsOnce(), LosesTrack(), FixedPose(T), tracker)
    m._enter(Phase.INIT_POSE)
    m.detection = Detection("rice_package", (150, 110, 20, 20), 2.0)
    t, align_steps_before_reinit = 0.0, 0
    while not m.finished and t < 30:
        cmd = m.step(obs(t))
        if m.phase is Phase.ALIGN and tracker.starts == 1:
            align_steps_before_reinit += 1
            # bridged: still servoing on the last good estimate
            assert np.all(np.isfinite(m.T_cam_obj))
            np.testing.assert_allclose(m.T_cam_obj, T)
        t += 0.04
    bridge_s = align_steps_before_reinit * 0.04
    assert m.config.reinit_after_lost_s - 0.1 <= bridge_s <= m.config.reinit_after_lost_s + 0.2
    assert tracker.starts == 1 + m.config.max_reinitialisations
    assert m.failure is FailureReason.TRACK_LOST_IN_ALIGN
    assert cmd is not None


class RecordsWindows(FixedPose):
    """FixedPose that records the window of every detection it initialises from."""

    def __init__(self, T):
        super().__init__(T)
        self.windows = []

    def initialize(self, frame, detection):
        self.windows.append(detection.window)
        return super().initialize(frame, detection)


def test_reinitialisation_starts_from_the_last_estimates_box_not_the_stale_track():
    T = np.eye(4)
    T[:3, 3] = [0.02, 0.03, 0.45]
    init = RecordsWindows(T)
    no_tightening = FetchConfig(tighten_window_grow=None)  # the windows as they come
    m = FetchMission(
        "rice_package", NeverFinds(), LosesTrack(), init, LosesModelTrack(), config=no_tightening
    )
    m._enter(Phase.INIT_POSE)
    stale = (10.0, 10.0, 20.0, 20.0)  # the 2-D track's window from the end of transport
    m.detection = Detection("rice_package", stale, 1.0)
    t = 0.0
    while not m.finished and t < 30 and len(init.windows) < 2:
        m.step(obs(t))
        t += 0.04
    assert len(init.windows) == 2
    assert init.windows[0] == stale  # first: the 2-D track's window
    box = projected_window(CAM, T, m.model.outline_points(8))
    np.testing.assert_allclose(init.windows[1], box)  # again: where the last estimate puts it
    u, v, w, h = box
    assert u > 30 and w > 30  # far from the stale window


def test_projected_window_is_the_points_box_cut_to_the_image():
    cube = np.array([[x, y, z] for x in (-0.05, 0.05) for y in (-0.05, 0.05) for z in (0, 0.1)])
    T = np.eye(4)
    T[:3, 3] = [0.0, 0.0, 0.5]
    uv = CAM.project(cube + T[:3, 3])
    u, v, w, h = projected_window(CAM, T, cube)
    np.testing.assert_allclose([u, v, u + w, v + h], [*uv.min(axis=0), *uv.max(axis=0)])
    T[0, 3] = 0.4  # partly beyond the right edge
    u, v, w, h = projected_window(CAM, T, cube)
    assert u + w == CAM.width and w < 100
    T[2, 3] = -0.5  # behind the camera
    assert projected_window(CAM, T, cube) is None


def test_the_track_window_is_tightened_onto_the_object_where_the_detector_finds_nothing():
    image = np.zeros((240, 320, 3), np.uint8)
    image[:] = (170, 190, 225)  # cloth
    image[80:180, 60:200] = (225, 180, 40)  # the object: 140 x 100 px
    image[80:180, 60:110] = (170, 30, 30)  # its red end
    frame = CameraFrame("hand", image, CAM, np.eye(4), 0.0)
    observation = Observation(
        0.0, {"hand": frame}, np.zeros(6), np.zeros(6), 0.1, 0.0, np.eye(4), np.eye(4)
    )
    T = np.eye(4)
    T[:3, 3] = [0.0, 0.0, 0.45]
    init = RecordsWindows(T)
    m = FetchMission("rice_package", NeverFinds(), LosesTrack(), init, LosesModelTrack())
    m._enter(Phase.INIT_POSE)
    m.detection = Detection("rice_package", (90.0, 110.0, 60.0, 40.0), 1.0)  # its middle
    m.step(observation)
    np.testing.assert_allclose(init.windows[0], (60, 80, 140, 100), atol=2)


class BoxRefiner:
    """A WindowRefiner that answers one fixed box, keeping the detection's confidence."""

    def __init__(self):
        self.seen = []

    def refine(self, frame, detection):
        self.seen.append(detection.window)
        return Detection(detection.label, (10.0, 20.0, 30.0, 40.0), detection.confidence)


def test_the_perceptions_window_refiner_is_the_one_the_mission_tightens_with():
    from servo.perception import Perception

    image = np.zeros((240, 320, 3), np.uint8)
    frame = CameraFrame("hand", image, CAM, np.eye(4), 0.0)
    observation = Observation(
        0.0, {"hand": frame}, np.zeros(6), np.zeros(6), 0.1, 0.0, np.eye(4), np.eye(4)
    )
    T = np.eye(4)
    T[:3, 3] = [0.0, 0.0, 0.45]
    init, refiner = RecordsWindows(T), BoxRefiner()
    perception = Perception(NeverFinds(), LosesTrack(), init, LosesModelTrack(), refiner)
    m = FetchMission.from_perception("rice_package", perception)
    m._enter(Phase.INIT_POSE)
    m.detection = Detection("rice_package", (90.0, 110.0, 60.0, 40.0), 1.0)
    m.step(observation)
    assert refiner.seen == [(90.0, 110.0, 60.0, 40.0)]
    assert init.windows[0] == (10.0, 20.0, 30.0, 40.0)
    with pytest.raises(ConfigError, match="is not a WindowRefiner: it lacks refine"):
        Perception(NeverFinds(), LosesTrack(), init, LosesModelTrack(), object())


def test_search_settings_out_of_range_are_named():
    with pytest.raises(ConfigError, match="search_backoff_speed > 0"):
        FetchConfig(search_backoff_speed=0.0)
    with pytest.raises(ConfigError, match="search_hold_s and search_detect_period_s"):
        FetchConfig(search_hold_s=float("nan"))
    with pytest.raises(ConfigError, match="tighten_window_grow must be >= 1"):
        FetchConfig(tighten_window_grow=0.5)


class NeverConfirms(LosesModelTrack):
    """LOST at start (the edges do not confirm the initial pose) and on every update."""

    start_status = TrackStatus.LOST


def test_an_unconfirmed_initial_pose_is_not_servoed_on_the_camera_backs_off_and_looks_again():
    """An initial pose the model tracker never confirms: the arm holds still in ALIGN (it
    does not approach a grasp on a guess), after unconfirmed_reinit_s the camera backs off
    along its optical axis, the pose is initialised again, and after max_reinitialisations
    the mission fails with the track lost."""
    T = np.eye(4)
    T[:3, 3] = [0.0, 0.3, 0.5]
    tracker = NeverConfirms()
    m = FetchMission("rice_package", FindsOnce(), LosesTrack(), FixedPose(T), tracker)
    c = m.config
    m._enter(Phase.INIT_POSE)
    m.detection = Detection("rice_package", (150, 110, 20, 20), 2.0)
    t, phases, held, backing = 0.0, [], [], []
    while not m.finished and t < 30:
        cmd = m.step(obs(t))
        phases.append(m.phase)
        if m.phase is Phase.ALIGN:
            held.append(cmd.arm_twist)
        elif m.phase is Phase.INIT_POSE and np.any(cmd.arm_twist):
            backing.append(cmd.arm_twist)
        t += 0.04
    assert m.failure is FailureReason.TRACK_LOST_IN_ALIGN
    assert tracker.starts == 1 + c.max_reinitialisations
    np.testing.assert_array_equal(held, 0.0)  # never moved towards the unconfirmed pose
    per_look = c.look_again_backoff_m / c.look_again_speed / 0.04
    assert len(backing) == pytest.approx(
        c.max_reinitialisations * per_look, abs=c.max_reinitialisations
    )
    for twist in backing:  # straight back along the camera's optical axis
        np.testing.assert_allclose(twist, [0, 0, -c.look_again_speed, 0, 0, 0])
    align_steps = sum(p is Phase.ALIGN for p in phases)
    expected = (1 + c.max_reinitialisations) * c.unconfirmed_reinit_s / 0.04
    assert align_steps == pytest.approx(expected, abs=2 * (1 + c.max_reinitialisations))


class ConfirmsOneWindow(NeverConfirms):
    """OK at start only on the pose initialised from the window ``good`` (LOST on the
    others); the initialiser tags each pose with its window's u in T[0, 3]."""

    def __init__(self, good_u):
        super().__init__()
        self.good_u = good_u

    def start(self, frame, label, T_cam_obj):
        from servo.interfaces import ModelTrack

        self.starts += 1
        ok = T_cam_obj[0, 3] == self.good_u
        return ModelTrack(T_cam_obj, np.eye(6), TrackStatus.OK if ok else TrackStatus.LOST)


class TagsWindow:
    def initialize(self, frame, detection):
        T = np.eye(4)
        T[:3, 3] = [detection.window[0], 0.3, 0.5]
        return T


class FindsPart:
    """A detector whose window holds only part of the object."""

    def detect(self, frame, label):
        return Detection(label, (120.0, 110.0, 30.0, 60.0), 0.8)


def test_the_track_window_is_tried_where_the_detectors_gives_no_confirmed_pose():
    tracker = ConfirmsOneWindow(good_u=100.0)
    no_tightening = FetchConfig(tighten_window_grow=None)
    m = FetchMission(
        "rice_package", FindsPart(), LosesTrack(), TagsWindow(), tracker, config=no_tightening
    )
    m._enter(Phase.INIT_POSE)
    m.detection = Detection("rice_package", (100.0, 90.0, 50.0, 110.0), 1.0)  # the 2-D track
    m.step(obs(0.0))
    assert m.phase is Phase.ALIGN and m._confirmed
    assert m.T_cam_obj[0, 3] == 100.0  # the pose from the track's window, confirmed
    assert tracker.starts == 2  # the detector's window first, then the track's


def test_with_no_window_at_all_the_initialisation_waits_for_one():
    """Neither the detector nor a 2-D track gives a window: INIT_POSE waits (and times
    out as not found), it does not initialise from nothing."""
    init = RecordsWindows(np.eye(4))
    m = FetchMission("rice_package", NeverFinds(), LosesTrack(), init, LosesModelTrack())
    m._enter(Phase.INIT_POSE)
    m.detection = None
    for k in range(5):
        m.step(obs(0.04 * k))
    assert m.phase is Phase.INIT_POSE and init.windows == []
