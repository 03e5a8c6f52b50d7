"""Props are printed like packaging: real texture inside their rendered masks."""

import cv2
import numpy as np
import pytest

from envs.assets import MODELS_ROOT, prop_catalog
from envs.config import PropPlacement, SceneConfig
from envs.sim import Simulation

pytestmark = pytest.mark.render


def texture_stats(image: np.ndarray, mask: np.ndarray) -> tuple[float, float]:
    """Inside the eroded mask: standard deviation of the high-pass intensity
    (image minus its Gaussian blur, so smooth shading does not count) and the
    Canny edge density."""
    gray = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY).astype(np.float32)
    inner = cv2.erode(mask.astype(np.uint8), np.ones((7, 7), np.uint8)).astype(bool)
    high = gray - cv2.GaussianBlur(gray, (0, 0), 2.0)
    edges = cv2.Canny(gray.astype(np.uint8), 50, 150) > 0
    return float(high[inner].std()), float(edges[inner].mean())


@pytest.fixture(scope="module")
def views():
    """Per prop: (textured stats, flat stats) seen by the stand-alone camera at 640x480."""
    out = {}
    for name in prop_catalog():
        sim = Simulation(
            SceneConfig(
                scene="pedestal",
                props=(PropPlacement(name, -0.2, 0, 0.4),),
                camera_width=640,
                camera_height=480,
            ),
            observe_cameras=(),
        )
        mask = sim.segmentation("standalone") == 0
        textured = texture_stats(sim.render("standalone"), mask)
        # The same prop, flat-coloured with its texture's mean colour.
        atlas = cv2.imread(str(MODELS_ROOT / prop_catalog()[name]["texture"]))
        sim.set_prop_texture(
            name, np.broadcast_to(atlas.reshape(-1, 3).mean(axis=0).astype(np.uint8), atlas.shape)
        )
        flat = texture_stats(sim.render("standalone"), mask)
        out[name] = (textured, flat, int(mask.sum()))
        sim.close()
    return out


@pytest.mark.parametrize("name", sorted(prop_catalog()))
def test_prop_is_highly_textured(views, name):
    (std_tex, edges_tex), (std_flat, edges_flat), area = views[name]
    assert area > 1000
    assert std_tex > 8.0 and std_tex > 3.0 * std_flat, (std_tex, std_flat)
    assert edges_tex > 0.05 and edges_tex > 3.0 * max(edges_flat, 0.005), (edges_tex, edges_flat)
