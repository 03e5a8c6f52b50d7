"""View-based SVM recognition: features, scoring, the kernel verifier, and train -> detect
on synthetic scenes (two patterned "objects" on cluttered backgrounds)."""

from __future__ import annotations

import numpy as np
import pytest

from servo.errors import ConfigError
from servo.geometry.camera import CameraModel
from servo.interfaces import CameraFrame
from servo.recognition import (
    RecognitionConfig,
    SvmDetector,
    TrainingConfig,
    cell_features,
    feature_pyramid,
    iou,
    train_templates,
)
from servo.recognition.features import N_CHANNELS, N_ORIENTATIONS
from servo.recognition.scoring import TemplateBank
from servo.recognition.templates import PropTemplate, window_box, window_features
from servo.recognition.training import locate

H, W = 120, 160


def _pattern(kind: str, h: int, w: int) -> np.ndarray:
    """A patterned object (h, w, 3): red/white stripes or a blue board with yellow dots."""
    img = np.zeros((h, w, 3), np.uint8)
    if kind == "stripes":
        rows = (np.arange(h) // max(2, h // 8)) % 2 == 0
        img[rows] = (210, 30, 30)
        img[~rows] = (235, 235, 235)
    else:
        img[:] = (30, 40, 200)
        yy, xx = np.mgrid[0:h, 0:w]
        dots = ((yy % max(4, h // 5)) < max(2, h // 10)) & ((xx % max(4, w // 3)) < max(2, w // 6))
        img[dots] = (240, 220, 40)
    return img


def _scene(rng, present: dict[str, bool]):
    """A noisy, blocky background with the present objects pasted; returns image, boxes."""
    blocks = rng.integers(40, 200, size=(6, 8, 3)).astype(np.uint8)
    img = np.kron(blocks, np.ones((20, 20, 1), np.uint8))[:H, :W]
    img = np.clip(img + rng.normal(0, 6, img.shape), 0, 255).astype(np.uint8)
    boxes: dict[str, tuple] = {}
    taken: list[tuple] = []
    for kind, on in present.items():
        if not on:
            continue
        for _ in range(50):
            h = int(rng.integers(24, 60))
            w = int(h * (0.6 if kind == "stripes" else 0.9))
            u0, v0 = int(rng.integers(0, W - w)), int(rng.integers(0, H - h))
            box = (float(u0), float(v0), float(w), float(h))
            if all(iou(box, t) == 0 for t in taken):
                break
        img[v0 : v0 + h, u0 : u0 + w] = _pattern(kind, h, w)
        boxes[kind] = box
        taken.append(box)
    return img, boxes


CONFIG = RecognitionConfig(height_cells=6, min_object_px=20.0, max_object_px=70.0)


def _training_set(seed: int, n: int):
    """n synthetic scenes: images (n, H, W, 3), per image the boxes and visible shares."""
    rng = np.random.default_rng(seed)
    images, boxes = [], []
    for _ in range(n):
        img, b = _scene(rng, {"stripes": rng.random() < 0.8, "dots": rng.random() < 0.8})
        images.append(img)
        boxes.append(b)
    return np.array(images), boxes, [dict.fromkeys(b, 1.0) for b in boxes]


@pytest.fixture(scope="module")
def trained():
    images, boxes, visible = _training_set(3, 70)
    training = TrainingConfig(negatives_per_image=6, hard_per_image=3, verifier_dims=24)
    return train_templates(images, boxes, visible, ["stripes", "dots"], CONFIG, training)


def test_cell_features_shape_and_contrast_invariance(rng):
    img = np.clip(rng.normal(128, 40, (48, 64, 3)), 0, 255).astype(np.uint8)
    f = cell_features(img, 4.0)
    assert f.shape == (12, 16, N_CHANNELS)
    # halving the contrast (light) barely moves the normalised orientation histograms
    dim = (img.astype(float) * 0.5).astype(np.uint8)
    g = cell_features(dim, 4.0)
    hist_f, hist_g = f[..., :N_ORIENTATIONS], g[..., :N_ORIENTATIONS]
    assert np.abs(hist_f - hist_g).mean() < 0.1 * hist_f.mean()
    # colour names tell red from green
    red = np.zeros((16, 16, 3), np.uint8)
    red[..., 0] = 200
    green = np.zeros((16, 16, 3), np.uint8)
    green[..., 1] = 200
    assert np.abs(cell_features(red) - cell_features(green))[..., N_ORIENTATIONS:].max() > 0.9


def test_bad_image_is_named():
    with pytest.raises(ConfigError, match=r"\(H, W, 3\) uint8"):
        cell_features(np.zeros((10, 10), np.uint8))


def test_pyramid_level_matches_direct_pooling(rng):
    img = np.clip(rng.normal(128, 50, (96, 128, 3)), 0, 255).astype(np.uint8)
    levels = feature_pyramid(img, np.array([2.0, 4.0, 8.0]))
    assert [lv.cell_px for lv in levels] == [2.0, 4.0, 8.0]
    direct = cell_features(img, 8.0)
    assert levels[2].features.shape == direct.shape
    # pooling a pooled map by an integer factor is exact up to normalisation borders
    np.testing.assert_allclose(levels[2].features, direct, atol=1e-4)


def test_pyramid_border_lets_a_window_reach_past_the_image_edge(rng):
    """Zero cells around each map: the interior is the unpadded map, and an object
    touching the image corner gets the window framing it, its margin in the border."""
    img = np.clip(rng.normal(128, 50, (96, 128, 3)), 0, 255).astype(np.uint8)
    sizes = np.array([4.0, 8.0])
    plain = feature_pyramid(img, sizes)
    padded = feature_pyramid(img, sizes, border_cells=2)
    for a, b in zip(plain, padded, strict=True):
        assert b.features.shape == (a.features.shape[0] + 4, a.features.shape[1] + 4, N_CHANNELS)
        np.testing.assert_array_equal(b.features[2:-2, 2:-2], a.features)
        assert not b.features[:2].any() and not b.features[:, -2:].any()
    config = RecognitionConfig(height_cells=6, margin_cells=1, border_cells=2)
    width = 4
    box = (0.0, 0.0, width * 8.0, 6 * 8.0)  # the object fills the corner's cells of level 1
    k, r, c = locate(padded, config, width, box)
    assert (k, r, c) == (1, 1, 1)  # the margin's row and column lie in the border
    assert window_features(padded[k], r, c, (8, width + 2)) is not None
    np.testing.assert_allclose(window_box(config, width, padded[k].cell_px, r, c), box)
    unpadded = RecognitionConfig(height_cells=6, margin_cells=1, border_cells=0)
    k, r, c = locate(plain, unpadded, width, box)
    assert window_features(plain[k], r, c, (8, width + 2)) is None  # no such window


def test_bank_scores_are_the_window_dot_products(rng):
    img = np.clip(rng.normal(128, 50, (80, 96, 3)), 0, 255).astype(np.uint8)
    level = feature_pyramid(img, np.array([4.0]))[0]
    hc, wc = level.features.shape[:2]
    # two templates of different widths scored together (the narrow one padded)
    templates = [
        PropTemplate(name, cols - 2, rng.normal(size=(5, cols, N_CHANNELS)).astype(np.float32),
                     bias, np.zeros((4, 1)), np.zeros(4))
        for name, cols, bias in (("wide", 5, 0.25), ("narrow", 3, -0.5))
    ]  # fmt: skip
    maps = TemplateBank(templates).scores(level)
    for t, s in zip(templates, maps, strict=True):
        cols = t.weights.shape[1]
        assert s.shape == (hc - 4, wc - cols + 1)  # every window inside the map, no more
        for r, c in [(0, 0), (3, 7), (s.shape[0] - 1, s.shape[1] - 1)]:
            f = window_features(level, r, c, (5, cols))
            assert s[r, c] == pytest.approx(float(t.weights.ravel() @ f) + t.bias, abs=1e-4)


def test_kernel_verifier_matches_scikit_learn(rng):
    from sklearn.decomposition import PCA
    from sklearn.svm import SVC

    from servo.recognition import KernelSvm

    x = rng.normal(size=(200, 30))
    y = np.where(x[:, 0] + 0.5 * x[:, 1] ** 2 > 0.5, 1, -1)
    pca = PCA(10).fit(x)
    svc = SVC(gamma="scale").fit(pca.transform(x), y)
    k = KernelSvm(
        pca.mean_,
        pca.components_,
        svc.support_vectors_,
        svc.dual_coef_[0],
        float(svc.intercept_[0]),
        float(svc._gamma),
    )
    test = rng.normal(size=(20, 30))
    np.testing.assert_allclose(
        k.decision(test), svc.decision_function(pca.transform(test)), rtol=1e-4, atol=1e-4
    )


def _frame(img):
    return CameraFrame("hand", img, CameraModel.from_fovy(np.radians(60), W, H), np.eye(4), 0.0)


def test_trained_detector_finds_each_object_and_tells_them_apart(trained):
    det = SvmDetector(trained, config=CONFIG)
    rng = np.random.default_rng(99)
    hits, found_absent, n_present, n_absent = 0, 0, 0, 0
    for _ in range(30):
        present = {"stripes": rng.random() < 0.6, "dots": rng.random() < 0.6}
        img, boxes = _scene(rng, present)
        for label in ("stripes", "dots"):
            d = det.detect(_frame(img), label)
            if present[label]:
                n_present += 1
                hits += d is not None and iou(d.window, boxes[label]) >= 0.5
            else:
                n_absent += 1
                found_absent += d is not None
    assert hits / n_present >= 0.9
    assert found_absent / max(n_absent, 1) <= 0.1


def test_confidence_above_one_for_its_object_below_for_the_other(trained):
    det = SvmDetector(trained, config=CONFIG, rivals=())
    rng = np.random.default_rng(7)
    own, other = [], []
    for _ in range(10):
        img, boxes = _scene(rng, {"stripes": True, "dots": False})
        own.append(det.candidates(img, ["stripes"])["stripes"].confidence)
        # the dots classifier's best window in a scene with only the stripes
        other.append(det.candidates(img, ["dots"])["dots"].confidence)
    assert np.median(own) > 1.0
    assert np.median(other) < 1.0 and max(other) < np.median(own)


def test_box_regression_tightens_the_window(trained):
    det = SvmDetector(trained, config=CONFIG)
    rng = np.random.default_rng(11)
    ious = []
    for _ in range(15):
        img, boxes = _scene(rng, {"stripes": True, "dots": True})
        c = det.candidates(img, ["dots"], ["stripes", "dots"])["dots"]
        ious.append(iou(c.box, boxes["dots"]))
    assert np.median(ious) >= 0.7


def test_training_with_worker_processes_gives_the_same_templates():
    """The images of each pass shared out to two processes and the fits to two
    threads: every weight, bias, support vector and box coefficient as with one."""
    images, boxes, visible = _training_set(5, 30)
    training = TrainingConfig(negatives_per_image=6, hard_per_image=3, verifier_dims=16)
    labels = ["stripes", "dots"]
    one = train_templates(images, boxes, visible, labels, CONFIG, training, workers=1)
    two = train_templates(images, boxes, visible, labels, CONFIG, training, workers=2)
    for label in labels:
        a, b = one[label], two[label]
        np.testing.assert_array_equal(a.weights, b.weights)
        assert a.bias == b.bias
        np.testing.assert_array_equal(a.verifier.vectors, b.verifier.vectors)
        np.testing.assert_array_equal(a.verifier.coef, b.verifier.coef)
        np.testing.assert_array_equal(a.box_coef, b.box_coef)


def test_training_rejects_bad_images_and_worker_counts():
    img = np.zeros((2, H, W), np.uint8)
    with pytest.raises(ConfigError, match=r"images must be \(N, H, W, 3\)"):
        train_templates(img, [{}, {}], [{}, {}], ["cup"], CONFIG)
    with pytest.raises(ConfigError, match="workers must be >= 1"):
        blank = np.zeros((2, H, W, 3), np.uint8)
        train_templates(blank, [{}, {}], [{}, {}], ["cup"], CONFIG, workers=0)
    with pytest.raises(ConfigError, match="remine_every must be >= 1"):
        bad = TrainingConfig(remine_every=0)
        train_templates(blank, [{}, {}], [{}, {}], ["cup"], CONFIG, bad)


def test_training_needs_views_of_each_label():
    img = np.zeros((2, H, W, 3), np.uint8)
    with pytest.raises(ConfigError, match="well-visible views of 'cup'"):
        train_templates(img, [{}, {}], [{}, {}], ["cup"], CONFIG)


def test_greedy_suppression_keeps_each_box_that_overlaps_none_kept_before(rng):
    """The vectorised suppression against the rule itself, on random overlapping boxes."""
    from servo.recognition.scoring import greedy_nms, iou

    for _ in range(20):
        boxes = np.column_stack(
            [rng.uniform(0, 40, (60, 2)), rng.uniform(5, 30, (60, 1)).repeat(2, axis=1)]
        )
        boxes[:, 3] *= rng.uniform(0.8, 1.6, 60)
        for n in (1, 6, 60):
            expected: list[int] = []
            for i, b in enumerate(boxes):
                if len(expected) < n and all(iou(b, boxes[j]) <= 0.3 for j in expected):
                    expected.append(i)
            assert greedy_nms(boxes, 0.3, n) == expected
