"""Annealed particle filtering on labelled hulls [003 §IV-C–D] and the hull tracker."""

from __future__ import annotations

import numpy as np
import pytest

from servo.errors import ConfigError
from servo.geometry.se3 import so3_exp
from servo.human.apf.particle_filter import (
    AnnealedParticleFilter,
    ApfConfig,
    OccupancyGrid,
    annealing_exponent,
    combine_by_segment,
    motion_diff,
    sdiff,
    segment_diff,
    weight,
)
from servo.human.apf.twist_skeleton import skeleton_from_body
from servo.human.apf.volume_tracker import VolumeApfTracker, coverage, moved_volume_points
from servo.human.common.hull import VoxelGrid
from servo.interfaces import TrackStatus

GRID = VoxelGrid.cube((-0.9, -0.5, 0.0), (0.9, 0.5, 1.8), 90)  # 2 cm voxels
LANDMARKS = ("root", "head", "lradius", "lwrist", "rwrist", "lfoot", "rtibia")


@pytest.fixture(scope="module")
def body(humanoid, capsule_hull):
    model, q = humanoid
    skeleton, _ = skeleton_from_body(model, q, LANDMARKS)
    return model, q, skeleton, capsule_hull


def test_the_occupancy_lookup():
    centres = np.array([[0.0, 0, 0], [0.1, 0, 0], [0.1, 0.1, 0.2]])
    grid = OccupancyGrid.of_points(centres, 0.1)
    probe = np.array([[0.04, 0.04, -0.04], [0.06, 0, 0], [0.1, 0.1, 0.21], [0.0, 0.1, 0.0],
                      [5.0, 0, 0], [-0.2, 0, 0]])  # fmt: skip
    assert grid.contains(probe).tolist() == [True, True, True, False, False, False]


def test_a_coarse_cell_is_occupied_when_any_of_its_voxels_is():
    rng = np.random.default_rng(3)
    grid = OccupancyGrid(rng.random((9, 7, 5)) < 0.05, np.array([0.1, -0.2, 0.3]), 0.01)
    coarse = grid.coarsened(4)
    assert coarse.occupied.shape == (3, 2, 2) and np.isclose(coarse.voxel_m, 0.04)
    for ijk in np.ndindex(coarse.occupied.shape):
        block = grid.occupied[tuple(slice(4 * i, 4 * i + 4) for i in ijk)]
        assert coarse.occupied[ijk] == block.any()
    assert np.array_equal(coarse.lower_m, grid.lower_m)
    with pytest.raises(ConfigError, match="cells"):
        grid.coarsened(0)


def test_the_fill_term_is_the_share_of_coarse_cells_no_sample_falls_in():
    rng = np.random.default_rng(4)
    hull = (np.argwhere(rng.random((30, 20, 40)) < 0.5) + 0.5) * 0.01
    target = OccupancyGrid.of_points(hull, 0.01)
    fill = target.coarsened(4)
    samples = [hull[rng.choice(len(hull), n)] for n in (40, 0, 25)]  # one segment empty
    N = 6
    R = np.tile(np.eye(3), (N, 3, 1, 1))
    p = rng.normal(scale=0.04, size=(N, 3, 3))
    diffs, empty = motion_diff(R, p, samples, target, fill)
    assert np.array_equal(diffs, motion_diff(R, p, samples, target), equal_nan=True)
    for n in range(N):  # brute force: the set of occupied coarse cells the points fall in
        pts = np.concatenate([v + p[n, s] for s, v in enumerate(samples)])
        ijk = np.floor((pts - fill.lower_m) / fill.voxel_m).astype(int)
        ok = np.all((ijk >= 0) & (ijk < fill.occupied.shape), axis=1)
        cells = {tuple(c) for c in ijk[ok] if fill.occupied[tuple(c)]}
        assert np.isclose(empty[n], 1 - len(cells) / fill.occupied.sum())


def test_the_fill_term_tells_an_arm_hidden_in_the_trunk_from_one_in_place(body):
    """Eq. 4 is one-sided: a forearm and hand moved inside the chest score as well as in
    their place; with the fill term the model that leaves the arm's cells empty is worse."""
    skeleton = body[2]
    voxels = _labelled_template(body)._voxels_template
    target = OccupancyGrid.of_points(np.concatenate(voxels), 0.02)
    names = skeleton.segment_names
    S = len(names)
    R = np.tile(np.eye(3), (2, S, 1, 1))
    p = np.zeros((2, S, 3))
    arm = [names.index("lforearm"), names.index("lhand")]
    rng = np.random.default_rng(0)
    samples = [v[rng.choice(len(v), min(len(v), 60), replace=False)] for v in voxels]
    pts = np.concatenate([samples[i] for i in arm])
    centre = pts.mean(axis=0)
    axis = np.linalg.svd(pts - centre)[2][0]  # the arm's long axis -> upright, in the trunk
    up = np.array([0.0, 0.0, 1.0])
    turn = so3_exp(np.cross(axis, up) / np.linalg.norm(np.cross(axis, up)) * np.arccos(axis @ up))
    assert np.allclose(turn @ axis, up)
    for c in voxels[names.index("chest")]:  # a place in the chest that holds it all
        R[1, arm], p[1, arm] = turn, c - turn @ centre
        if np.nanmax(motion_diff(R[1:], p[1:], samples, target)) == 0.0:
            break
    else:
        pytest.fail("no place in the chest holds the upright forearm and hand")
    plain = motion_diff(R, p, samples, target)
    assert np.nanmax(plain) == 0.0  # both inside the hull throughout: [003 eq. 4] cannot tell
    f = AnnealedParticleFilter(skeleton, ApfConfig(fill_weight=1.0))
    _, empty = motion_diff(R, p, samples, target, target.coarsened(f.config.fill_cell_voxels))
    assert empty[1] > empty[0] + 0.01
    chi = np.zeros((1, 42))  # no fill grid given: the filter's fitness is [003 eq. 4] alone
    eq4 = motion_diff(*skeleton.transforms(chi), samples, target)
    assert np.array_equal(f.fitness(chi, samples, target), eq4, equal_nan=True)


def test_diff_sdiff_and_weight_follow_eqs_4_to_6(body):
    _, _, skeleton, _ = body
    target = OccupancyGrid.of_points(np.array([[0.0, 0, 0]]), 0.1)
    inside, outside = np.zeros((1, 3)), np.array([[1.0, 0, 0]])
    samples = [np.zeros((0, 3))] * 15
    samples[0] = np.concatenate([inside, inside, inside, outside])  # Diff 1/4
    samples[5] = np.concatenate([outside, outside])  # Diff 1
    d = segment_diff(skeleton, np.zeros(42), samples, target)
    assert d.shape == (1, 15)
    assert np.isclose(d[0, 0], 0.25) and np.isclose(d[0, 5], 1.0)
    assert np.isnan(d[0, 1])  # a segment without samples has no say
    assert np.isclose(sdiff(d)[0], 0.625) and np.isclose(weight(d)[0], np.exp(-0.625))


def test_the_annealing_exponent_gives_the_survival_rate():
    log_w = -np.random.default_rng(0).uniform(0.1, 0.6, size=300)
    for alpha in (0.3, 0.5, 0.8):
        beta = annealing_exponent(log_w, alpha)
        pi = np.exp(beta * (log_w - log_w.max()))
        assert np.isclose(pi.sum() ** 2 / (300 * (pi**2).sum()), alpha, atol=1e-4)
    assert annealing_exponent(np.zeros(10), 0.5) == 1.0  # equal weights: nothing to anneal


def test_local_memorisation_takes_each_element_from_the_best_of_its_segments():
    affects = np.array([[True, True, False], [True, False, True]])  # 2 segments, 3 elements
    particles = np.array([[1.0, 10, 100], [2.0, 20, 200], [3.0, 30, 300]])
    diffs = np.array([[0.5, 0.1], [0.2, 0.9], [0.9, 0.3]])  # best: seg 0 -> 1, seg 1 -> 0
    new = combine_by_segment(particles, diffs, affects, 2)
    # element 0 moves both segments: the mean of their best; 1 only seg 0; 2 only seg 1
    assert np.allclose(new[0], [(2.0 + 1.0) / 2, 20, 100])
    assert np.allclose(new[1], [(1.0 + 3.0) / 2, 10, 300])  # the second best of each


def _moved_voxels(skeleton, voxels, chi):
    R, p = skeleton.transforms(chi)
    return [v @ R[0, s].T + p[0, s] for s, v in enumerate(voxels)]


def _labelled_template(body):
    model, q, skeleton, capsule_hull = body
    tracker = VolumeApfTracker(model, q, GRID, landmark_bodies=LANDMARKS)
    tracker.update_hull(capsule_hull(model, q, GRID))
    return tracker


def test_apf_recovers_a_known_motion_better_with_local_memorisation(body):
    skeleton = body[2]
    voxels = _labelled_template(body)._voxels_template
    rng = np.random.default_rng(5)
    truth = np.zeros(42)
    truth[:3] = [0.03, -0.02, 0.01]
    truth[3:6] = rng.normal(scale=0.03, size=3)
    truth[6:] = rng.normal(scale=0.1, size=36)
    target = OccupancyGrid.of_points(np.concatenate(_moved_voxels(skeleton, voxels, truth)), 0.02)
    samples = [v[np.random.default_rng(s).choice(len(v), 60)] for s, v in enumerate(voxels)]
    result = {}
    for lm in (False, True):
        f = AnnealedParticleFilter(skeleton, ApfConfig(local_memorisation=lm, keep_below=0.0))
        r = f.estimate(np.zeros(42), samples, target)
        err = np.linalg.norm(skeleton.landmarks(r.chi) - skeleton.landmarks(truth), axis=1)
        result[lm] = (np.nanmean(r.diffs), err.mean())
        assert r.evaluations == 1 + 10 * (300 + (150 if lm else 0)) + 1
    start = np.linalg.norm(skeleton.landmarks(np.zeros(42)) - skeleton.landmarks(truth), axis=1)
    assert result[True][0] < result[False][0]  # lower mismatch
    assert result[True][1] < 0.6 * start.mean()  # 62 mm at the start


def test_the_filter_keeps_a_pose_that_already_fits(body):
    skeleton = body[2]
    voxels = _labelled_template(body)._voxels_template
    target = OccupancyGrid.of_points(np.concatenate(voxels), 0.02)
    r = AnnealedParticleFilter(skeleton).estimate(np.zeros(42), voxels, target)
    assert r.kept and np.all(r.chi == 0) and r.evaluations == 1


def test_a_fitting_previous_pose_is_kept_whatever_the_prediction(body):
    """The paper's 5 % rule judges the previous pose, not the predicted start: a fitting
    pose stays put (a prediction kept unjudged would carry a slide on frame after frame)."""
    skeleton = body[2]
    voxels = _labelled_template(body)._voxels_template
    target = OccupancyGrid.of_points(np.concatenate(voxels), 0.02)
    change = np.zeros(42)
    change[6:] = 0.05
    r = AnnealedParticleFilter(skeleton).estimate(np.zeros(42), voxels, target, change, 0.5)
    assert r.kept and np.all(r.chi == 0)


def test_the_search_widens_with_the_last_change(body):
    skeleton = body[2]
    f = AnnealedParticleFilter(skeleton, ApfConfig(velocity_spread=0.5))
    change = np.zeros(42)
    change[4], change[10] = 0.6, 0.01  # a fast turn of the body, a slow joint
    sigma = f.frame_sigma(change)
    assert np.array_equal(f.frame_sigma(None), f.sigma)
    assert np.isclose(sigma[4], np.hypot(0.06, 0.3)) and sigma[4] > 5 * f.sigma[4]
    assert np.isclose(sigma[10], f.sigma[10], rtol=2e-3)  # small changes barely count
    assert np.array_equal(np.delete(sigma, [4, 10]), np.delete(f.sigma, [4, 10]))
    still = AnnealedParticleFilter(skeleton, ApfConfig(velocity_spread=0.0))
    assert np.array_equal(still.frame_sigma(change), still.sigma)


def test_the_tracker_folds_the_body_turn_into_the_root(body):
    """After a frame the state's global angles are zero and the turn is the skeleton's
    root base; the reported joints and the next search's velocity are unchanged by it."""
    model, q, skeleton, capsule_hull = body
    tracker = _labelled_template(body)
    chi = np.zeros(42)
    chi[3:6] = [0.1, 1.3, -0.2]
    chi[8] = 0.3
    pose = tracker.follow(capsule_hull(model, q, GRID), chi)
    assert np.allclose(pose.joint_positions, skeleton.landmarks(chi), atol=1e-12)
    assert pose.joint_names == LANDMARKS
    assert np.all(tracker.chi[3:6] == 0) and tracker.chi[8] == 0.3
    assert np.allclose((tracker.chi - tracker.chi_prev)[3:6], chi[3:6])
    fixed = VolumeApfTracker(model, q, GRID, landmark_bodies=LANDMARKS, rebase_root=False)
    fixed.update_hull(capsule_hull(model, q, GRID))
    assert np.allclose(
        fixed.follow(capsule_hull(model, q, GRID), chi).joint_positions, pose.joint_positions
    )
    assert np.array_equal(fixed.chi, chi)


def test_the_tracker_follows_a_bending_arm(body):
    model, q, _, capsule_hull = body
    # 2 cm voxels: 30 % of the hull gives ~100 samples per segment (the paper: 5 % of 1 cm)
    tracker = VolumeApfTracker(model, q, GRID, landmark_bodies=LANDMARKS, sample_share=0.3)
    elbow, shoulder = (
        model.joint_qadr[model.joint("lradiusrx")],
        model.joint_qadr[model.joint("lhumerusrz")],
    )
    start = model.forward(q)[0][model.body("lwrist")]
    errors, travel = [], []
    wrist = LANDMARKS.index("lwrist")
    for k in range(4):
        qk = q.copy()
        qk[elbow] += 0.25 * k
        qk[shoulder] += 0.12 * k
        pose = tracker.update_hull(capsule_hull(model, qk, GRID))
        pos, _ = model.forward(qk)
        truth = np.array([pos[model.body(b)] for b in LANDMARKS])
        errors.append(np.linalg.norm(pose.joint_positions - truth, axis=1))
        travel.append(np.linalg.norm(truth[wrist] - start))
        assert pose.status is TrackStatus.OK
    assert errors[0][wrist] < 1e-9  # the template's own pose
    # the wrist travels 0.07-0.2 m (14 deg of elbow a frame); the track follows it (an
    # unmoved model would be off by the whole travel) within half of it
    assert travel[-1] > 0.15
    assert all(e[wrist] < 0.5 * d for e, d in zip(errors[1:], travel[1:], strict=True))
    stats = tracker.last_stats
    assert 0.0 <= stats["sdiff"] < 0.25 and stats["hull_covered"] > 0.7


def test_given_true_segment_motions_fit_the_next_hull(body):
    """follow_motion (the experiment's oracle): the labelled model moved by the segments'
    true motions fits the bent arm's hull better than left in place."""
    model, q, skeleton, capsule_hull = body
    qk = q.copy()
    qk[model.joint_qadr[model.joint("lradiusrx")]] += 0.8
    (pos0, rot0), (pos, rot) = model.forward(q), model.forward(qk)
    S = len(skeleton.segment_names)
    R, p = np.tile(np.eye(3), (S, 1, 1)), np.zeros((S, 3))
    b = model.body("lradius")
    turn = rot[b] @ rot0[b].T
    for seg in ("lforearm", "lhand"):  # the elbow turns both about the elbow
        i = skeleton.segment_names.index(seg)
        R[i], p[i] = turn, pos[b] - turn @ pos0[b]
    hull = capsule_hull(model, qk, GRID)
    still = _labelled_template(body).follow_motion(hull, np.tile(np.eye(3), (S, 1, 1)), p * 0)
    moved = _labelled_template(body).follow_motion(hull, R, p)
    forearm = skeleton.segment_names.index("lforearm")
    assert still["segment_diff"][forearm] > 0.6 and moved["segment_diff"][forearm] < 0.2
    assert moved["model_inside_hull"] > still["model_inside_hull"]
    assert moved["hull_covered"] > still["hull_covered"]
    with pytest.raises(ConfigError, match="follow_motion"):
        _labelled_template(body).follow_motion(hull, R[:3], p)


def test_coverage_counts_the_target_cells_hit():
    target = OccupancyGrid.of_points(
        np.array([[0.0, 0, 0], [0.1, 0, 0], [0.2, 0, 0], [0.3, 0, 0]]), 0.1
    )
    assert coverage(np.array([[0.0, 0, 0], [0.01, 0, 0], [0.2, 0.0, 0], [9, 9, 9]]), target) == 0.5


@pytest.mark.parametrize("deg", [10.0, 30.0, 45.0])
def test_a_turned_voxel_volume_covers_its_own_turned_cells(deg):
    """Voxel centres turned with their segment miss cells of the volume they fill (a
    turned lattice re-binned); the volume's 2 x 2 x 2 samples per voxel miss none."""
    v = 0.01
    box = (np.mgrid[0:30, 0:10, 0:10].reshape(3, -1).T + 0.5) * v
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    R = np.array([[[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]])
    p = np.array([[0.3, -0.1, 0.05]])
    # the truth: the cells at least half inside the turned box (a fine sampling of it)
    fine = (np.mgrid[0:120, 0:40, 0:40].reshape(3, -1).T + 0.5) * (v / 4)
    ijk = np.floor((fine @ R[0].T + p[0]) / v).astype(int)
    lower = ijk.min(axis=0)
    counts = np.zeros(ijk.max(axis=0) - lower + 1)
    np.add.at(counts, tuple((ijk - lower).T), 1)
    target = OccupancyGrid(counts >= 32, lower * v, v)
    centres = box @ R[0].T + p[0]
    assert coverage(moved_volume_points([box], R, p, v), target) == 1.0
    assert coverage(centres, target) < 0.96
    assert target.contains(centres).mean() > 0.98  # the centres do lie inside it


def test_bad_settings_are_refused(body):
    model, q, _, _ = body
    with pytest.raises(ConfigError, match="survival"):
        ApfConfig(survival=1.0)
    with pytest.raises(ConfigError, match="velocity_spread"):
        ApfConfig(velocity_spread=-0.1)
    with pytest.raises(ConfigError, match="fill_weight"):
        ApfConfig(fill_weight=float("nan"))
    with pytest.raises(ConfigError, match="fill_cell_voxels"):
        ApfConfig(fill_cell_voxels=0)
    with pytest.raises(ConfigError, match="samples_from"):
        VolumeApfTracker(model, q, GRID, samples_from="mean")
    with pytest.raises(ConfigError, match="prediction"):
        VolumeApfTracker(model, q, GRID, prediction=2.0)
    with pytest.raises(ConfigError, match="background"):
        VolumeApfTracker(model, q, GRID).update({"cam0": None})


def test_update_carves_the_subtracted_silhouettes(body, camera_ring):
    """The HumanTracker path: images -> background subtraction -> hull -> APF."""
    from servo.geometry.camera import CameraModel
    from servo.human.common.body import rasterise_views
    from servo.human.common.silhouette import BackgroundModel
    from servo.interfaces import CameraFrame

    model, q, _, _ = body
    cam = CameraModel(np.array([[220.0, 0, 160], [0, 220.0, 120], [0, 0, 1]]), 320, 240)
    poses = camera_ring(8, 3.0, 1.5, (0.0, 0.0, 0.9))
    rng = np.random.default_rng(2)
    empty = [rng.integers(60, 120, size=(240, 320, 3)).astype(np.uint8) for _ in poses]
    backgrounds = {f"c{k}": BackgroundModel(e) for k, e in enumerate(empty)}
    tracker = VolumeApfTracker(model, q, GRID, backgrounds, landmark_bodies=LANDMARKS)
    elbow = model.joint_qadr[model.joint("lradiusrx")]
    for k in range(2):
        qk = q.copy()
        qk[elbow] += 0.6 * k
        ends, radius = model.capsules_world(qk)
        frames = {}
        for v, (sil, T) in enumerate(zip(rasterise_views(ends, radius, [cam] * 8, poses),
                                         poses, strict=True)):  # fmt: skip
            image = empty[v].copy()
            image[sil] = (200, 40, 40)
            frames[f"c{v}"] = CameraFrame(f"c{v}", image, cam, T, 0.05 * k)
        pose = tracker.update(frames)
    pos, _ = model.forward(qk)
    wrist = np.linalg.norm(pose.joint_positions[3] - pos[model.body("lwrist")])
    travel = np.linalg.norm(pos[model.body("lwrist")] - model.forward(q)[0][model.body("lwrist")])
    assert pose.status is TrackStatus.OK and travel > 0.09 and wrist < 0.4 * travel
