"""The Rerun recording of a fetch episode: what is logged, and a real episode's file."""

import shutil
import subprocess
from types import SimpleNamespace

import numpy as np
import pytest

from envs.rerun_log import RerunRecorder
from servo.geometry.camera import CameraModel
from servo.geometry.se3 import so3_exp
from servo.interfaces import CameraFrame, Detection, Track2D, TrackStatus
from servo.mission.fetch import Phase

pytest.importorskip("rerun", reason="rerun-sdk (the test and rerun extras) is not installed")


class Capture:
    """A stand-in for the recording stream: keeps what is logged, by entity."""

    def __init__(self):
        self.logged, self.times = {}, []

    def log(self, entity, archetype, static=False):
        self.logged.setdefault(entity, []).append(archetype)

    def set_time(self, timeline, duration):
        self.times.append((timeline, duration))


def _pose(rotvec, t):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = so3_exp(np.asarray(rotvec, float)), t
    return T


def test_the_logged_poses_boxes_and_path_are_the_episode_s(tmp_path):
    rec = RerunRecorder(tmp_path / "e.rrd", "rice_package")
    rec.rec = capture = Capture()
    T_world_cam = _pose([0.1, -0.2, 0.3], [1.0, 0.5, 1.2])
    T_world_obj = _pose([0.0, 0.0, 0.7], [2.0, 0.1, 0.8])
    T_cam_obj = _pose([0.05, 0.0, 0.0], [0.02, -0.01, 0.6])
    tcp = iter([np.array([0.1, 0, 1.0]), np.array([0.2, 0, 1.0])])
    sim = SimpleNamespace(
        T_world_camera=lambda name: T_world_cam,
        T_world_prop=lambda name: T_world_obj,
        T_world_tcp=lambda: _pose([0, 0, 0], next(tcp)),
    )
    cam = CameraModel.from_fovy(1.0, 64, 48)
    image = np.zeros((48, 64, 3), np.uint8)
    mission = SimpleNamespace(
        track=Track2D(np.array([10.0, 12.0]), np.zeros(2), (5.0, 6.0, 10.0, 12.0), TrackStatus.OK),
        detection=Detection("rice_package", (4.0, 5.0, 11.0, 13.0), 1.7),
        T_cam_obj=T_cam_obj,
        phase=Phase.TRANSPORT,
        pose_error=np.array([0.003, 0.0, 0.004, 0.0, 0.01, 0.0]),
    )
    for t in (0.04, 0.08):
        obs = SimpleNamespace(t=t, frames={"hand": CameraFrame("hand", image, cam, np.eye(4), t)})
        rec.log(sim, obs, mission)
    assert capture.times == [("sim_time", 0.04), ("sim_time", 0.08)]
    true_box = capture.logged["world/object/true"][-1]
    est_box = capture.logged["world/object/estimate"][-1]
    assert np.allclose(true_box.centers.as_arrow_array().to_pylist()[0], T_world_obj[:3, 3])
    expected = (T_world_cam @ T_cam_obj)[:3, 3]
    assert np.allclose(est_box.centers.as_arrow_array().to_pylist()[0], expected, atol=1e-6)
    assert len(capture.logged["mission/phase"]) == 1  # logged once per change
    path = capture.logged["world/gripper_path"][-1].strips.as_arrow_array().to_pylist()[0]
    assert np.allclose(path, [[0.1, 0, 1.0], [0.2, 0, 1.0]])
    err = capture.logged["mission/pose_error"][-1].scalars.as_arrow_array().to_pylist()
    assert np.allclose(np.ravel(err), [5.0, np.rad2deg(0.01)])


@pytest.mark.render
@pytest.mark.slow
def test_a_recorded_episode_holds_every_entity_on_the_sim_time_line(tmp_path):
    from envs.episode import run_episode
    from envs.tasks.fetch import FetchTaskConfig

    path = tmp_path / "episode.rrd"
    record = run_episode(FetchTaskConfig(), 101, "oracle", rerun=str(path))
    assert record["success"]
    rerun = shutil.which("rerun")
    assert rerun is not None, "the rerun-sdk wheel installs the rerun command"
    listing = subprocess.run(
        [rerun, "rrd", "print", "-vv", str(path)], capture_output=True, text=True, timeout=120
    ).stdout  # -vv: the chunks' headers, their index columns among them
    for entity in ("/world/hand_camera/image", "/world/hand_camera/image/window",
                   "/world/object/true", "/world/object/estimate", "/world/gripper_path",
                   "/mission/phase", "/mission/pose_error"):  # fmt: skip
        assert entity in listing, entity
    assert "index_name: sim_time" in listing
