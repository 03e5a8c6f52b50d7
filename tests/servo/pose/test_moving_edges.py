"""The 1-D edge search along model-edge normals [004 §5.3] on synthetic images."""

import numpy as np
import pytest

from servo.errors import ConfigError
from servo.pose.moving_edges import gradient_angles, search_along_normals, search_image


def step_image(edge_u: float, ramp: float = 0.0, size=(40, 50)) -> np.ndarray:
    """(H, W, 3) float32: dark (50) left of the vertical line u = edge_u, bright (150)
    right of it, each pixel the area-weighted mix (pixel centres at integers); ``ramp``
    levels per pixel of shading on the bright side, darkest at the edge, for 3 px."""
    h, w = size
    u = np.arange(w, dtype=float)
    bright = np.clip(u + 0.5 - edge_u, 0.0, 1.0)  # share of the pixel right of the edge
    beyond = np.clip(u - edge_u, 0.0, 3.0)
    row = 50.0 + bright * (100.0 + ramp * (beyond - 3.0))
    return np.repeat(np.tile(row, (h, 1))[..., None], 3, axis=2).astype(np.float32)


def oblique_step(normal, offset: float, node=(24.0, 20.0), size=(40, 50)) -> np.ndarray:
    """(H, W, 3) float32: 50 where (x - node) . normal < offset, 150 beyond, each pixel the
    mean of 8 x 8 sub-samples (an anti-aliased straight edge)."""
    h, w = size
    sub = (np.arange(8) + 0.5) / 8 - 0.5
    v, u = np.mgrid[0:h, 0:w].astype(float)
    uu = u[..., None, None] + sub[None, None, None, :]
    vv = v[..., None, None] + sub[None, None, :, None]
    side = (uu - node[0]) * normal[0] + (vv - node[1]) * normal[1] >= offset
    img = 50.0 + 100.0 * side.mean(axis=(2, 3))
    return np.repeat(img[..., None], 3, axis=2).astype(np.float32)


@pytest.mark.parametrize("edge_u", [24.0, 24.25, 24.5, 24.8, 25.6, 22.3])
def test_a_step_is_found_at_its_sub_pixel_position_with_the_normal_sign(edge_u):
    node, normal = np.array([[24.0, 20.0]]), np.array([[1.0, 0.0]])
    m = search_along_normals(step_image(edge_u), node, normal, 4, 6.0)
    assert m.found[0]
    assert abs(m.distance[0] - (edge_u - 24.0)) < 0.2
    flipped = search_along_normals(step_image(edge_u), node, -normal, 4, 6.0)
    assert abs(flipped.distance[0] + m.distance[0]) < 1e-9


@pytest.mark.parametrize("angle_deg", [0.0, 20.0, 45.0, 70.0, 90.0, 120.0, 160.0])
def test_every_quantised_direction_finds_an_edge_parallel_to_the_model_edge(angle_deg):
    a = np.radians(angle_deg)
    normal = np.array([np.cos(a), np.sin(a)])
    # the samples are one step apart along the quantised direction: 1 px, or sqrt(2) px
    # diagonally; the parabola through three edge strengths errs by up to ~1/4 step
    q = np.radians(45.0) * np.round(a / np.radians(45.0))
    step_px = np.sqrt(2.0) if round(np.degrees(q)) % 90 else 1.0
    for offset in (-2.6, -0.8, 0.3, 1.7):
        m = search_along_normals(
            oblique_step(normal, offset), np.array([[24.0, 20.0]]), normal[None], 4, 6.0
        )
        assert m.found[0] and abs(m.distance[0] - offset) < 0.3 * step_px, (angle_deg, offset)


def test_shading_next_to_the_edge_pulls_it_little():
    # 20 levels/px of shading over 3 px inside the bright side: a central-difference
    # (Sobel) search puts this edge ~0.4 px into the shading
    m = search_along_normals(
        step_image(24.5, ramp=20.0), np.array([[24.0, 20.0]]), np.array([[1.0, 0.0]]), 4, 6.0
    )
    assert m.found[0] and abs(m.distance[0] - 0.5) < 0.2


def test_the_nearest_maximum_wins_over_a_stronger_farther_one():
    img = step_image(27.5)
    img[:, :21] -= 30.0  # a weaker step at u = 20.5, nearer the node at 22
    m = search_along_normals(img, np.array([[22.0, 20.0]]), np.array([[1.0, 0.0]]), 7, 6.0)
    assert m.found[0] and abs(m.distance[0] - (20.5 - 22.0)) < 0.2
    strongest = search_along_normals(
        img, np.array([[22.0, 20.0]]), np.array([[1.0, 0.0]]), 7, 6.0, nearest=False
    )
    assert abs(strongest.distance[0] - (27.5 - 22.0)) < 0.2


def test_no_edge_in_range_or_below_threshold_is_not_found():
    flat = np.full((40, 50, 3), 90.0, np.float32)
    m = search_along_normals(flat, np.array([[24.0, 20.0]]), np.array([[1.0, 0.0]]), 4, 6.0)
    assert not m.found[0]
    far = search_along_normals(
        step_image(34.5), np.array([[24.0, 20.0]]), np.array([[1.0, 0.0]]), 4, 6.0
    )
    assert not far.found[0]


def test_search_image_names_a_wrong_shape():
    with pytest.raises(ConfigError, match="shape"):
        search_image(np.zeros((4, 5, 2), np.uint8))
    assert search_image(np.zeros((4, 5), np.uint8)).shape == (4, 5, 1)


def test_a_remembered_polarity_passes_over_the_nearer_edge_of_the_other_sign():
    # dark 50 | bright 150 from u = 20.5 | dark 60 from u = 26.5: the node at 22 is nearer the
    # first edge (rising along +u); remembering a falling edge there selects the second
    img = step_image(20.5)
    img[:, 27:] = 60.0
    node, normal = np.array([[22.0, 20.0]]), np.array([[1.0, 0.0]])
    free = search_along_normals(img, node, normal, 6, 6.0)
    assert abs(free.distance[0] - (20.5 - 22.0)) < 0.2
    assert np.all(free.contrast[0] > 0)  # rising along the normal
    falling = search_along_normals(img, node, normal, 6, 6.0, expected=np.full((1, 3), -90.0))
    assert falling.found[0] and abs(falling.distance[0] - (26.5 - 22.0)) < 0.2
    assert np.all(falling.contrast[0] < 0)
    # the contrast is signed along the normal, whichever way the search steps
    flipped = search_along_normals(img, node, -normal, 6, 6.0, expected=np.full((1, 3), 90.0))
    assert abs(flipped.distance[0] + (26.5 - 22.0)) < 0.2 and np.all(flipped.contrast[0] > 0)
    unknown = search_along_normals(img, node, normal, 6, 6.0, expected=np.full((1, 3), np.nan))
    assert unknown.distance[0] == free.distance[0]


def test_a_least_contrast_cosine_passes_over_an_edge_of_another_colour():
    # grey 100 | bluish from u = 20.5 (+30, 0, +100) | then + (100, 100, 0) from u = 26.5:
    # both edges rise, in other colours; the remembered edge rose in red and green
    img = np.full((40, 50, 3), 100.0, np.float32)
    img[:, 21:] += np.array([30.0, 0.0, 100.0], np.float32)
    img[:, 27:] += np.array([100.0, 100.0, 0.0], np.float32)
    node, normal = np.array([[22.0, 20.0]]), np.array([[1.0, 0.0]])
    expected = np.array([[90.0, 90.0, 0.0]])  # cosine 0.22 with the first edge, 0.99 the second
    same_sign = search_along_normals(img, node, normal, 6, 6.0, expected=expected)
    assert same_sign.found[0] and abs(same_sign.distance[0] - (20.5 - 22.0)) < 0.2
    strict = search_along_normals(img, node, normal, 6, 6.0, expected=expected, min_cosine=0.5)
    assert strict.found[0] and abs(strict.distance[0] - (26.5 - 22.0)) < 0.2
    # a change of lighting scales the contrast, not its direction: still kept
    dim = search_along_normals(0.45 * img, node, normal, 6, 2.0, expected=expected, min_cosine=0.5)
    assert abs(dim.distance[0] - (26.5 - 22.0)) < 0.2


def test_a_node_at_the_border_averages_only_the_samples_inside():
    """The mean along the edge uses only pixels inside the image: at the top row a
    vertical step keeps its position and 3/5 of its strength; a batch with a border
    node (the path that masks samples) gives the interior node its own result."""
    img, normal = step_image(24.3), np.array([[1.0, 0.0]])
    inside = search_along_normals(img, np.array([[24.0, 20.0]]), normal, 4, 6.0)
    top = search_along_normals(img, np.array([[24.0, 0.0]]), normal, 4, 6.0)
    assert top.found[0]
    assert top.distance[0] == pytest.approx(inside.distance[0], abs=1e-6)
    assert top.strength[0] == pytest.approx(0.6 * inside.strength[0], rel=1e-6)
    both = search_along_normals(
        img, np.array([[24.0, 20.0], [24.0, 0.0]]), normal.repeat(2, 0), 4, 6.0
    )
    assert both.distance[0] == pytest.approx(inside.distance[0], abs=1e-9)
    assert both.strength[0] == pytest.approx(inside.strength[0], rel=1e-9)


def disc_image(centre, radius: float, size=(60, 60)) -> np.ndarray:
    """(H, W, 3) float32: 150 inside the circle, 50 outside, each pixel the mean of
    8 x 8 sub-samples (an anti-aliased curved edge)."""
    h, w = size
    sub = (np.arange(8) + 0.5) / 8 - 0.5
    v, u = np.mgrid[0:h, 0:w].astype(float)
    uu = u[..., None, None] + sub[None, None, None, :]
    vv = v[..., None, None] + sub[None, None, :, None]
    inside = np.hypot(uu - centre[0], vv - centre[1]) <= radius
    img = 50.0 + 100.0 * inside.mean(axis=(2, 3))
    return np.repeat(img[..., None], 3, axis=2).astype(np.float32)


@pytest.mark.parametrize("radius", [3.0, 5.0, 8.0])
def test_a_curved_edge_is_found_near_the_curve_once_its_curvature_is_given(radius):
    """Averaging 5 px along a straight line puts a circle of radius r px about 1 / r px
    inside itself; given its curvature (-1 / r along the outward normal) the search finds
    the circle, on average all round, within half that, wherever its centre falls."""
    a = np.radians(np.arange(0.0, 360.0, 5.0))
    normals = np.column_stack([np.cos(a), np.sin(a)])  # outward
    plain, curved = [], []
    for centre in ([30.3, 29.6], [30.0, 30.0], [29.8, 30.45], [30.1, 29.9]):
        nodes = np.asarray(centre) + radius * normals
        img = disc_image(centre, radius)
        p = search_along_normals(img, nodes, normals, 3, 6.0)
        c = search_along_normals(
            img, nodes, normals, 3, 6.0, curvature=np.full(len(a), -1.0 / radius)
        )
        assert p.found.all() and c.found.all()
        plain.append(p.distance)
        curved.append(c.distance)
        # a straight edge (zero curvature) is left as it was
        straight = search_along_normals(img, nodes, normals, 3, 6.0, curvature=np.zeros(len(a)))
        assert np.array_equal(straight.distance, p.distance)
    assert np.mean(plain) < -0.7 / radius  # inside the circle
    assert abs(np.mean(curved)) < 0.5 * abs(np.mean(plain))


@pytest.mark.parametrize("angle_deg", [0.0, 30.0, 45.0, 100.0])
def test_gradient_angles_measure_the_turn_between_normal_and_image_edge(angle_deg):
    a = np.radians(angle_deg)
    normal = np.array([np.cos(a), np.sin(a)])
    img = oblique_step(normal, 0.0)
    node = np.array([[24.0, 20.0]])
    for turn in (0.0, 20.0, 60.0, 90.0):
        b = a + np.radians(turn)
        angles, strong = gradient_angles(img, node, np.array([[np.cos(b), np.sin(b)]]), 6.0)
        assert strong[0]
        assert angles[0] == pytest.approx(turn if turn <= 90 else 180 - turn, abs=4.0)
        # the edge's polarity does not matter
        flipped, _ = gradient_angles(img, node, -np.array([[np.cos(b), np.sin(b)]]), 6.0)
        assert flipped[0] == pytest.approx(angles[0], abs=1e-6)
    flat = np.full((40, 50, 3), 90.0, np.float32)
    assert not gradient_angles(flat, node, normal[None], 6.0)[1][0]
