import cv2
import numpy as np

from servo.tracking.cues import (
    TEMPLATE_UPDATE_FRAMES,
    ColourCue,
    MotionCue,
    SsdCue,
    VariationCue,
    chromaticity,
    fill_gaps,
)
from servo.tracking.window import Window

from .conftest import H, W, compose


def gray(img):
    return cv2.cvtColor(img, cv2.COLOR_RGB2GRAY).astype(np.float32)


def test_ssd_finds_a_known_shift_within_a_pixel(scene):
    bg, p = scene
    c0 = np.array([150.0, 120.0])
    cue = SsdCue()
    img0 = compose(bg, p, c0)
    cue.train(img0, Window.around(c0, (41, 41), W, H))
    for shift in ([5, -3], [-4, 5], [2, -6]):  # within the 6 px search margin at rest
        c1 = c0 + shift
        peak, _ = cue.locate(gray(compose(bg, p, c1)), c0, np.zeros(2))
        assert np.linalg.norm(peak - c1) <= 1.0, (shift, peak)
    # Its response is the Gaussian of [004 eq. 16]: 255 at the peak, s = 5 px.
    win = Window.around(c0, (60, 60), W, H)
    r = cue.response(None, gray(compose(bg, p, c0 + [4, 0])), None, win, c0, np.zeros(2))
    v, u = np.unravel_index(np.argmax(r), r.shape)
    assert r.max() > 250 and abs(win.u0 + u - (c0[0] + 4)) <= 1
    ring = r[v, min(u + 5, r.shape[1] - 1)]
    assert abs(ring - 255 * np.exp(-0.5)) < 10


def test_colour_cue_ignores_a_brightness_scaling(scene):
    bg, p = scene
    c = np.array([160.0, 120.0])
    img = compose(bg, p, c)
    cue = ColourCue()
    cue.train(img, Window.around(c, (39, 39), W, H))
    darker = (img.astype(float) * 0.6).round().astype(np.uint8)
    a, b = cue.response_of(img), cue.response_of(darker)
    target = np.zeros((H, W), bool)
    target[101:140, 141:180] = True
    assert a[target].mean() > 100 and a[~target].mean() < 5  # it finds the patch
    assert np.abs(a - b)[target].mean() < 12  # and brightness does not matter
    np.testing.assert_allclose(
        chromaticity(np.array([[10, 20, 30]])), chromaticity(np.array([[20, 40, 60]])), atol=0.01
    )


def test_motion_cue_is_silent_on_a_static_image_and_fires_on_change(scene):
    bg, p = scene
    img = compose(bg, p, (160, 120))
    cue, win = MotionCue(), Window(100, 80, 220, 160)
    assert not cue.response(None, gray(img), gray(img), win, None, None).any()
    moved = compose(bg, p, (166, 120))
    r = cue.response(None, gray(moved), gray(img), win, None, None)
    assert set(np.unique(r)) == {0.0, 255.0} and r.mean() > 10


def test_variation_cue_expects_the_targets_texture(scene, rng):
    bg, p = scene
    img = compose(bg, p, (160, 120))
    cue = VariationCue()
    cue.train(img, Window.around((160, 120), (39, 39), W, H))
    assert cue.textured
    r = cue.response(None, gray(img), None, Window(100, 60, 220, 180), None, None)
    assert r[40:80, 40:80].mean() > 2 * r[:20, :20].mean()
    flat = np.full((H, W, 3), 120, np.uint8)
    cue.train(flat, Window(100, 100, 140, 140))
    assert not cue.textured


def test_colour_table_look_up_is_the_divided_chromaticity_cell(rng):
    """response_of reads cells from an integer table: the same cells as dividing."""
    from servo.tracking.cues import LUT_BINS

    img = rng.integers(0, 256, (60, 80, 3), dtype=np.uint8)
    img[0, :4] = [(0, 0, 0), (255, 255, 255), (255, 0, 0), (0, 255, 1)]  # the extremes
    cue = ColourCue()
    cue.train(img, Window(20, 15, 50, 45))
    x = img.astype(np.int64)
    s = x.sum(axis=-1) + 1
    expected = cue.lut[(x[..., 0] * LUT_BINS) // s, (x[..., 1] * LUT_BINS) // s]
    assert np.array_equal(cue.response_of(img), expected)


def test_the_integer_cell_tables_equal_the_float_chromaticity_cells():
    """The histogram's 16 cells from the table equal floor(16 x chromaticity) on every
    RGB triple; the histogram and the sub-region variance match their plain versions."""
    from servo.tracking.cues import block_variance, cell_table
    from servo.tracking.tracker import chroma_histogram

    table = cell_table(16)
    R, G = np.meshgrid(np.arange(256), np.arange(256), indexing="ij")
    for B in range(0, 256, 5):  # every 5th blue level: 3.4 M triples
        rgb = np.stack([R, G, np.full_like(R, B)], -1).astype(np.uint8)
        plain = (chromaticity(rgb) * 16).clip(0, 15.999).astype(np.int32)
        s = R + G + B
        assert np.array_equal(table[R * 766 + s], plain[..., 0])
        assert np.array_equal(table[G * 766 + s], plain[..., 1])
    rng = np.random.default_rng(3)
    img = rng.integers(0, 256, (37, 53, 3), dtype=np.uint8)
    rg = (chromaticity(img) * 16).clip(0, 15.999).astype(np.int32).reshape(-1, 2)
    hist = np.bincount(rg[:, 0] * 16 + rg[:, 1], minlength=256).reshape(16, 16)
    assert np.allclose(chroma_histogram(img), hist / hist.sum())
    gray = img[..., 0].astype(np.float32)
    padded = np.pad(gray, ((0, 3), (0, 2)), mode="edge")  # 40 x 55 = 8 x 11 blocks of 5
    var = padded.reshape(8, 5, 11, 5).var(axis=(1, 3))
    assert np.allclose(block_variance(gray, 5), np.repeat(np.repeat(var, 5, 0), 5, 1)[:37, :53])


def test_ssd_template_is_renewed_on_its_cycle_only_from_a_like_patch(scene):
    """The 25-frame cycle of [004 §4.2]; the renewal takes the patch at the SSD peak when it
    still correlates with the template, and refuses an unlike one or one at the border."""
    bg, p = scene
    c0 = np.array([150.0, 120.0])
    target = Window.around(c0, (41, 41), W, H)
    cue = SsdCue()
    cue.train(compose(bg, p, c0), target)
    assert [cue.cycle_ends() for _ in range(2 * TEMPLATE_UPDATE_FRAMES)].count(True) == 2
    assert not cue.cycle_ends()  # the counter restarted at each end
    dimmer = gray(compose(bg, (p * 0.8).round().astype(np.uint8), c0))
    peak, _ = cue.locate(dimmer, c0, np.zeros(2))
    assert np.array_equal(cue.box_at(peak, W, H).slices, target.slices)
    other = gray(compose(bg, np.random.default_rng(7).permutation(p), c0))  # shuffled rows
    assert not cue.renew(other, peak)  # normalised correlation < TEMPLATE_MIN_NCC
    assert not cue.renew(dimmer, (3.0, 120.0))  # clipped by the image border
    assert np.array_equal(cue.template, cue.template0)
    assert cue.renew(dimmer, peak)
    assert np.array_equal(cue.template, dimmer[target.slices])
    cue.reset()
    assert np.array_equal(cue.template, cue.template0) and cue.frames == 0


def test_fill_gaps_closes_a_label_between_two_bands_and_adds_nothing_outside():
    mask = np.zeros((40, 40), bool)
    mask[2:12, 5:35] = True  # top band
    mask[22:32, 5:35] = True  # bottom band: a 10 px gap (the label) between them
    filled = fill_gaps(mask, (30, 30), 0.5)  # gaps under 15 px close
    assert filled[12:22, 5:35].all()
    assert not filled[:, :5].any() and not filled[:, 35:].any()  # nothing beyond the bands
    assert not filled[:2].any() and not filled[32:].any()
    assert (filled[mask]).all()
    # a gap longer than the share of the size stays open, across rows and columns alike
    assert not fill_gaps(mask, (30, 30), 0.2)[12:22].any()
    assert (fill_gaps(mask.T, (30, 30), 0.5) == filled.T).all()


def test_fill_gaps_adds_nothing_between_a_band_and_the_windows_edge():
    mask = np.zeros((40, 40), bool)
    mask[10:20, 3:40] = True  # a band 3 px from the left edge, touching the right one
    filled = fill_gaps(mask, (30, 30), 0.5)
    assert (filled == mask).all()
