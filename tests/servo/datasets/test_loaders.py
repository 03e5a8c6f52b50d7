"""The OTB and ViSP loaders and the OTB scores, on made-up files and on the shared data."""

import cv2
import numpy as np
import pytest

from servo.datasets import (
    DataNotFoundError,
    data_path,
    load_otb,
    otb_scores,
    pose_from_points,
    read_init_points,
    read_pose_file,
    read_video,
    read_visp_camera,
)
from servo.datasets.otb import OtbFormatError, overlaps, read_boxes
from servo.datasets.visp import VispFormatError
from servo.geometry.camera import CameraModel
from servo.geometry.se3 import so3_exp, so3_log


def shared(*parts):
    try:
        return data_path(*parts)
    except DataNotFoundError as exc:
        pytest.skip(f"real data: {exc}")


def _otb_folder(tmp_path, boxes, sep=","):
    (tmp_path / "img").mkdir()
    for k in range(len(boxes)):
        img = np.full((60, 80, 3), 20 * k, np.uint8)
        cv2.imwrite(str(tmp_path / "img" / f"{k + 1:04d}.jpg"), img)
    (tmp_path / "groundtruth_rect.txt").write_text(
        "\n".join(sep.join(str(v) for v in b) for b in boxes) + "\n"
    )
    return tmp_path


def test_otb_boxes_become_0_based_and_follow_a_resize(tmp_path):
    folder = _otb_folder(tmp_path, [(11, 21, 30, 20), (13, 22, 30, 20), (15, 23, 30, 20)], "\t")
    seq = load_otb(folder, width=40)
    assert seq.frames.shape == (3, 30, 40, 3) and seq.scale == 0.5
    assert np.allclose(seq.boxes[0], [5.0, 10.0, 15.0, 10.0])  # (11 - 1) / 2, ...
    assert np.allclose(seq.centres[1], [(12 + 15) / 2, (21 + 10) / 2])
    assert len(load_otb(folder, max_frames=2).boxes) == 2


def test_bad_otb_folders_are_named(tmp_path):
    with pytest.raises(OtbFormatError, match="no img/"):
        load_otb(tmp_path)
    (tmp_path / "bad.txt").write_text("1,2,3\n")
    with pytest.raises(OtbFormatError, match="expected x,y,w,h, got 3"):
        read_boxes(tmp_path / "bad.txt")
    (tmp_path / "x").mkdir()
    folder = _otb_folder(tmp_path / "x", [(1, 1, 5, 5)])
    (folder / "groundtruth_rect.txt").write_text("1,1,5,5\n2,2,5,5\n")
    with pytest.raises(OtbFormatError, match="2 boxes but 1 frames"):
        load_otb(folder)


def test_overlap_and_scores_against_hand_computed_values():
    truth = np.array([[0, 0, 10, 10], [0, 0, 10, 10], [0, 0, 10, 10], [0, 0, 10, 10.0]])
    boxes = np.array([[0, 0, 10, 10], [5, 0, 10, 10], [20, 20, 5, 5], [np.nan] * 4])
    assert np.allclose(overlaps(boxes, truth), [1.0, 50 / 150, 0.0, 0.0])
    s = otb_scores(boxes, truth)
    assert s["success"] == 0.25  # only the exact box overlaps by more than 0.5
    errors = s["centre_error_px"]
    assert np.allclose(errors[:3], [0.0, 5.0, np.hypot(17.5, 17.5)])  # centres 5,5 / 22.5
    assert s["precision"] == 0.5  # 0 and 5 px are within 20 px; 24.7 px and no box are not
    assert errors[3] == np.inf  # no answer: never within a threshold
    assert s["success_curve"][0] == 0.5 and s["success_curve"][-1] == 0.0


def test_visp_files(tmp_path):
    xml = tmp_path / "cam.xml"
    xml.write_text("<conf><camera><u0>320</u0><v0>240</v0><px>800</px><py>810</py></camera></conf>")
    cam = read_visp_camera(xml, 640, 480)
    assert np.allclose(cam.K, [[800, 0, 320], [0, 810, 240], [0, 0, 1]]) and cam.width == 640
    with pytest.raises(VispFormatError, match="no image size"):
        read_visp_camera(xml)
    init = tmp_path / "o.init"
    init.write_text("2  # points\n0 0 0  # a\n0.1 0 0.05\n")
    assert np.allclose(read_init_points(init), [[0, 0, 0], [0.1, 0, 0.05]])
    init.write_text("3\n0 0 0\n")
    with pytest.raises(VispFormatError, match="3 points need 9 coordinates"):
        read_init_points(init)
    pos = tmp_path / "p.pos"
    pos.write_text("0.1\n-0.2\n0.5\n0.0\n0.3\n0.0\n")
    T = read_pose_file(pos)
    assert np.allclose(T[:3, 3], [0.1, -0.2, 0.5]) and np.allclose(so3_log(T[:3, :3]), [0, 0.3, 0])


def test_pnp_recovers_a_known_pose(rng):
    cam = CameraModel(np.array([[800.0, 0, 320], [0, 800, 240], [0, 0, 1]]), 640, 480)
    X = np.array([[0, 0, 0], [0.165, 0, 0], [0.165, 0, -0.08], [0.165, 0.068, -0.08]])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = so3_exp([0.3, -0.4, 0.2]), [0.02, -0.01, 0.5]
    uv = cam.project(X @ T[:3, :3].T + T[:3, 3])
    T_est = pose_from_points(X, uv, cam)
    assert np.allclose(T_est, T, atol=1e-6)


def test_the_shared_sequences_read():
    seq = load_otb(shared("otb", "tiger1"), width=320)
    assert seq.frames.shape[1:] == (240, 320, 3) and len(seq.boxes) == len(seq.frames) == 354
    assert np.all(seq.boxes[:, 2:] > 5)
    cam = read_visp_camera(shared("visp_cube", "cube.xml"))
    assert (cam.width, cam.height) == (640, 480) and np.isclose(cam.K[0, 0], 547.7367575)
    frames = read_video(shared("visp_cube", "cube.mp4"), max_frames=3)
    assert frames.shape == (3, 480, 640, 3)
