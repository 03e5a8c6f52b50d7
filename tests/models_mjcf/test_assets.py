"""The shipped prop assets: what the generator writes, realistic, and loadable."""

import importlib.util
import json

import cv2
import numpy as np
import pytest
from dm_control import mjcf

from envs.assets import MODELS_ROOT, prop_catalog

SEVEN = ("rice_package", "raisin_box", "soda_can", "cup", "cleaner_bottle", "soup_can", "fruit_can")


def _generator():
    path = MODELS_ROOT / "props" / "generate_props.py"
    spec = importlib.util.spec_from_file_location("generate_props", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_committed_assets_are_what_the_generator_writes(tmp_path):
    catalog = _generator().generate_all(tmp_path)
    assert json.loads((MODELS_ROOT / "props" / "catalog.json").read_text()) == catalog
    for name in catalog:
        for suffix in ("prop.xml", f"{name}.obj"):
            assert (tmp_path / name / suffix).read_text() == (
                MODELS_ROOT / "props" / name / suffix
            ).read_text(), (name, suffix)
        fresh = cv2.imread(str(tmp_path / name / f"{name}.png")).astype(float)
        committed = cv2.imread(str(MODELS_ROOT / "props" / name / f"{name}.png")).astype(float)
        assert fresh.shape == committed.shape
        assert np.abs(fresh - committed).mean() < 1.0, name


def test_the_seven_props_of_paper_004_with_realistic_sizes_and_masses():
    cat = prop_catalog()
    assert set(SEVEN) <= set(cat)
    for name in SEVEN:
        spec = cat[name]
        dims = spec["size_m"]
        extent = max(dims) if spec["shape"] == "box" else max(2 * dims[0], dims[1])
        assert 0.08 <= extent <= 0.30, name  # hand-sized household objects
        assert 0.1 <= spec["mass_kg"] <= 1.0, name
        volume = np.prod(dims) if spec["shape"] == "box" else np.pi * dims[0] ** 2 * dims[1]
        density = spec["mass_kg"] / volume
        assert 150 <= density <= 1500, (name, density)  # packaging to full cans [kg/m^3]


def test_a_distractor_shares_the_rice_packages_dominant_colour():
    cat = prop_catalog()
    rice = np.array(cat["rice_package"]["dominant_rgb"], float)
    distractors = [n for n, s in cat.items() if s["role"] == "distractor"]
    assert distractors
    closest = min(np.linalg.norm(np.array(cat[n]["dominant_rgb"]) - rice) for n in distractors)
    assert closest < 20


def test_dominant_colour_really_dominates_the_texture():
    for name, spec in prop_catalog().items():
        img = cv2.cvtColor(cv2.imread(str(MODELS_ROOT / spec["texture"])), cv2.COLOR_BGR2RGB)
        near = np.linalg.norm(img.astype(float) - spec["dominant_rgb"], axis=2) < 40
        assert near.mean() > 0.2, name


@pytest.mark.parametrize("name", sorted(prop_catalog()))
def test_each_prop_compiles_alone_with_its_mass(name):
    root = mjcf.from_path(str(MODELS_ROOT / prop_catalog()[name]["mjcf"]))
    frame = mjcf.RootElement(model="world").worldbody.attach(root)
    frame.add("freejoint")
    physics = mjcf.Physics.from_mjcf_model(frame.root)
    assert physics.model.body_mass[1] == pytest.approx(prop_catalog()[name]["mass_kg"])
    assert physics.model.ntex == 1 and physics.model.nmesh == 1
