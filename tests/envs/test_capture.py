"""The capture studio and its motion clips (papers 000, 001)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from envs.capture import CaptureStudio, StudioConfig
from envs.motion import AMC_SEGMENTS, check_amc, load_clip
from servo.errors import ConfigError


@pytest.fixture(scope="module")
def studio():
    s = CaptureStudio()
    yield s
    s.close()


def _write_amc(path: Path, frames: int, edit=None) -> Path:
    """A synthetic CMU AMC clip: the root walks along x, one knee bends."""
    lines = ["# synthetic", ":FULLY-SPECIFIED", ":DEGREES"]
    for f in range(1, frames + 1):
        lines.append(str(f))
        for name, count in AMC_SEGMENTS:
            values = [0.0] * count
            if name == "root":
                values = [0.5 * f, 17.0, 0.0, 0.0, 0.0, 0.0]
            if name == "ltibia":
                values = [3.0 * f]
            lines.append(" ".join([name] + [f"{v:g}" for v in values]))
    text = "\n".join(lines) + "\n"
    if edit:
        text = edit(text)
    path.write_text(text)
    return path


def test_amc_check_names_what_is_wrong(tmp_path):
    good = _write_amc(tmp_path / "good.amc", 6)
    assert check_amc(good) == 6
    cases = {
        "unknown joint 'lknee'": lambda t: t.replace("ltibia", "lknee"),
        "ends before segment 'ltoes'": lambda t: t.replace("ltoes 0\n", ""),
        "'lfemur' has 2 values": lambda t: t.replace("lfemur 0 0 0", "lfemur 0 0"),
        "could not convert": lambda t: t.replace("rtibia 0", "rtibia x"),
        "count from 1": lambda t: t.replace("\n3\n", "\n7\n"),
    }
    for message, edit in cases.items():
        with pytest.raises(ConfigError, match=message):
            check_amc(_write_amc(tmp_path / "bad.amc", 6, edit))
    with pytest.raises(ConfigError, match="not found"):
        check_amc(tmp_path / "missing.amc")


def test_a_clip_is_resampled_onto_the_humanoid(studio, tmp_path):
    path = _write_amc(tmp_path / "walk.amc", 60)  # 0.5 s at 120 fps
    clip = load_clip(path, studio.physics, fps=20)
    assert clip.fps == 20 and 9 <= clip.n_frames <= 10
    assert clip.qpos.shape[1] == studio.model.nq == 63
    assert np.allclose(np.linalg.norm(clip.qpos[:, 3:7], axis=1), 1.0, atol=1e-6)
    # the knee bends 3 deg per source frame: 18 deg per output frame at 20 fps
    knee = studio.model.joint("ltibiarx").qposadr[0]
    assert np.allclose(np.diff(np.degrees(clip.qpos[:, knee])), 18.0, atol=0.5)
    # the root moves along one axis on the floor, at a constant speed
    steps = np.linalg.norm(np.diff(clip.qpos[:, :2], axis=0), axis=1)
    assert np.ptp(steps) < 1e-3 * steps.mean() + 1e-9 and steps.mean() > 0
    centred = clip.centred()
    xy = centred.qpos[:, :2]
    assert np.allclose(xy.min(axis=0) + xy.max(axis=0), 0.0, atol=1e-9)
    with pytest.raises(ConfigError, match="fps"):
        load_clip(path, studio.physics, fps=500)
    part = clip.stretch(3, 4)  # frames 3..6, never cut short silently
    np.testing.assert_array_equal(part.qpos, clip.qpos[3:7])
    with pytest.raises(ConfigError, match=rf"has {clip.n_frames} frames at 20 fps; frames 3\.\."):
        clip.stretch(3, clip.n_frames)
    xy = clip.stretch(0, 4).centred().qpos[:, :2]  # the stretch's own path centred
    assert np.allclose(xy.min(axis=0) + xy.max(axis=0), 0.0, atol=1e-9)
    assert np.abs(centred.qpos[:4, 0]).max() > np.abs(xy[:, 0]).max() + 0.1  # the clip's: off


def test_cameras_stand_on_a_ring_looking_at_the_centre(studio):
    c = studio.config
    target = np.array(c.target_m)
    azimuths = []
    for name in studio.camera_names:
        T = studio.T_world_cam(name)
        eye = T[:3, 3]
        assert math.isclose(np.hypot(*eye[:2]), c.radius_m, rel_tol=1e-6)
        assert math.isclose(eye[2], c.camera_height_m, rel_tol=1e-6)
        uv = studio.camera(name).project((target - eye) @ T[:3, :3])
        assert np.allclose(uv, [(c.width - 1) / 2, (c.height - 1) / 2], atol=1e-3)
        azimuths.append(math.atan2(eye[1], eye[0]))
    gaps = np.diff(np.unwrap(azimuths))
    assert np.allclose(gaps, 2 * math.pi / c.n_cameras)


@pytest.mark.render
def test_the_body_projects_into_its_silhouettes(studio, rng):
    studio.set_pose(studio.model.qpos0)
    P = rng.uniform([-0.5, -0.5, 0.0], [0.5, 0.5, 1.9], (20000, 3))
    inside = studio.inside_body(P)
    assert inside.sum() > 300
    for name in studio.camera_names[:3]:
        sil = studio.silhouette(name)
        T, cam = studio.T_world_cam(name), studio.camera(name)
        uv = np.rint(cam.project((P[inside] - T[:3, 3]) @ T[:3, :3])).astype(int)
        assert sil[uv[:, 1], uv[:, 0]].mean() > 0.98
        # the person is a small part of the view, the rest is background
        assert 0.01 < sil.mean() < 0.3
        image = studio.render(name)
        assert image.shape == (studio.config.height, studio.config.width, 3)
        # clothes are textured: colour varies inside the silhouette
        assert image[sil].std(axis=0).mean() > 10


@pytest.mark.render
def test_depth_views_see_the_body_surface_with_stereo_noise(studio):
    from servo.human.common.depth import DepthBackground, depth_points

    studio.set_pose(studio.model.qpos0)
    name = "cam0"
    cam, T = studio.camera(name), studio.T_world_cam(name)
    clean = studio.depth(name, noise=False)
    sil = studio.silhouette(name)
    P = depth_points(clean, sil, cam, T)
    rays = (P - T[:3, 3]) / np.linalg.norm(P - T[:3, 3], axis=1, keepdims=True)
    # each seen point is on the surface: 1 cm further along its ray is inside the body
    assert studio.inside_body(P + 0.01 * rays).mean() > 0.95
    assert not studio.inside_body(P - 0.01 * rays).mean() > 0.05
    noisy = studio.depth(name)
    c = studio.config
    sigma = clean**2 * c.stereo_disparity_noise_px / (cam.fx * c.stereo_baseline_m)
    z = np.isfinite(clean)
    assert np.isclose(np.std((noisy[z] - clean[z]) / sigma[z]), 1.0, atol=0.05)
    # the person is what a depth background model of the empty studio finds
    fg = DepthBackground(studio.empty_depth(name)).foreground(noisy)
    assert (fg & sil).sum() / sil.sum() > 0.9 and (fg & ~sil).sum() < 0.05 * sil.sum()
    (frame,) = studio.frames(cameras=(name,), depth=True).values()
    assert frame.depth.shape == clean.shape and np.allclose(frame.depth[sil], clean[sil], atol=0.2)
    assert studio.frames(cameras=(name,))[name].depth is None  # colour only unless asked


def test_bad_studio_input_is_named(studio):
    with pytest.raises(ConfigError, match="n_cameras"):
        StudioConfig(n_cameras=1)
    with pytest.raises(ConfigError, match="stereo_baseline_m"):
        StudioConfig(stereo_baseline_m=0.0)
    with pytest.raises(ConfigError, match="unknown studio camera 'cam9'"):
        studio.render("cam9")
    with pytest.raises(ConfigError, match="qpos must be finite"):
        studio.set_pose(np.full(studio.model.nq, np.nan))


def test_real_clips_load_and_keep_the_person_on_the_floor(studio, shared_data):
    for name in ("35_01", "14_24", "lambada", "16_35"):
        path = shared_data("cmu_mocap", f"{name}.amc")
        clip = load_clip(path, studio.physics, fps=20)
        n_source = check_amc(path)
        assert abs(clip.n_frames - n_source / 6) <= 1
        feet = []
        for q in clip.qpos[:: max(1, clip.n_frames // 10)]:
            studio.set_pose(q)
            feet.append(studio.joint_positions()[[11, 14], 2].min())
        assert 0.0 < np.median(feet) < 0.2, name  # ankles just above the floor


def test_the_oracle_human_tracker_reports_the_pose_it_was_given(studio, rng):
    from envs.capture import OracleHumanTracker
    from servo.interfaces import HumanTracker, TrackStatus

    oracle = OracleHumanTracker(studio)
    assert isinstance(oracle, HumanTracker)
    q = studio.model.qpos0.copy()
    knee = studio.model.joint("rtibiarx").qposadr[0]
    q[knee] = 1.2
    studio.set_pose(q)
    pose = oracle.update({})
    assert pose.status is TrackStatus.OK and pose.joint_angles.shape == (56,)
    assert pose.joint_angles[knee - 7] == 1.2
    # the right ankle moved when the knee bent; the hips did not
    straight = studio.model.qpos0.copy()
    studio.set_pose(straight)
    rest = oracle.update({}).joint_positions
    assert np.linalg.norm(pose.joint_positions[14] - rest[14]) > 0.2
    assert np.allclose(pose.joint_positions[12], rest[12])


def test_the_body_model_matches_the_simulated_person(studio, rng):
    """servo's kinematics and capsule silhouettes against MuJoCo's for random poses."""
    from servo.human.common.model_render import cast_views

    model = studio.body_model()
    assert len(model.joint_names) == 56
    for _ in range(5):
        q = studio.model.qpos0.copy()
        q[:3] = rng.uniform(-0.3, 0.3, 3) + [0, 0, 1.0]
        w = rng.normal(size=4)
        q[3:7] = w / np.linalg.norm(w)
        q[7:] += rng.uniform(-0.5, 0.5, 56)
        studio.set_pose(q)
        pos, rot = model.forward(q)
        assert np.allclose(pos, studio.data.xpos[1:], atol=1e-9)
        assert np.allclose(rot, studio.data.xmat[1:].reshape(-1, 3, 3), atol=1e-9)
    # the rasterised capsules against the renderer's silhouette, in every view
    studio.set_pose(studio.model.qpos0)
    q = studio.model.qpos0.copy()
    names = studio.camera_names
    cast = cast_views(model, q, [studio.camera(n) for n in names],
                      [studio.T_world_cam(n) for n in names])  # fmt: skip
    for name, geometry in zip(names, cast, strict=True):
        ours = model.silhouette(q, studio.camera(name), studio.T_world_cam(name))
        truth = studio.silhouette(name)
        assert (ours & truth).sum() / (ours | truth).sum() > 0.95
        # the ray-cast model (the motion field's renderer) too, pixel for pixel
        assert (geometry.mask & truth).sum() / (geometry.mask | truth).sum() > 0.965


@pytest.mark.render
def test_xor_tracking_follows_a_raised_arm_and_a_step(studio):
    """Background subtraction + XOR fitting on 8 views, against the studio's joints; the
    corrective motion field [001 §9] on the same frames brings the pose closer."""
    from servo.human.common import BackgroundModel
    from servo.human.xor import MotionFieldConfig, SilhouetteXorTracker

    model = studio.body_model()
    empty = studio.empty_views()
    backgrounds = {n: BackgroundModel(empty[n]) for n in studio.camera_names}
    q0 = studio.model.qpos0.copy()
    shoulder = model.joint_qadr[model.joint("rhumerusrz")]
    knee = model.joint_qadr[model.joint("ltibiarx")]
    tracker = SilhouetteXorTracker(model, backgrounds, q0)
    corrected = SilhouetteXorTracker(model, backgrounds, q0, motion_field=MotionFieldConfig())
    errors, errors_mf, still = [], [], []
    for k in range(1, 9):
        q = q0.copy()
        q[shoulder] -= 0.12 * k  # the right arm comes down, 7 deg a frame
        q[knee] += 0.1 * k  # the left knee bends
        q[0] += 0.015 * k  # the person moves 1.5 cm a frame
        studio.set_pose(q)
        frames = studio.frames()
        pose = tracker.update(frames)
        pose_mf = corrected.update(frames)
        truth = studio.joint_positions()
        errors.append(np.linalg.norm(pose.joint_positions - truth, axis=1).mean())
        errors_mf.append(np.linalg.norm(pose_mf.joint_positions - truth, axis=1).mean())
        studio.set_pose(q0)
        still.append(np.linalg.norm(studio.joint_positions() - truth, axis=1).mean())
    assert pose.status.value == "ok" and pose_mf.status.value == "ok"
    assert np.mean(errors) < 0.04 and errors[-1] < 0.05
    assert errors[-1] < 0.4 * still[-1]  # it moved with the person
    assert corrected.last_stats["motion_field"]["with_flow"] > 500
    assert np.mean(errors_mf[1:]) < 0.8 * np.mean(errors[1:])  # from the 2nd frame on
    studio.set_pose(q0)
