"""The ViSP .cao reader: the tea-box model, parts placed by load(), and errors that name
the problem."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from servo.errors import ModelError
from servo.pose.cao import load_cao
from servo.pose.wireframe import box_wireframe


def test_teabox_cao_parses_to_8_points_and_6_faces(shared_data):
    wf = load_cao(shared_data("visp_teabox", "teabox.cao"))
    assert wf.vertices.shape == (8, 3)
    assert len(wf.faces) == 6
    assert len(wf.edges) == 12
    assert np.allclose(np.ptp(wf.vertices, axis=0), [0.165, 0.068, 0.08])


def test_cao_errors_name_the_problem(tmp_path):
    with pytest.raises(ModelError, match="not found"):
        load_cao(tmp_path / "missing.cao")
    bad = tmp_path / "bad.cao"
    bad.write_text("V1\n8\n0 0 0\n")
    with pytest.raises(ModelError, match="ends inside points"):
        load_cao(bad)
    inward = tmp_path / "inward.cao"
    pts = "\n".join(" ".join(map(str, v)) for v in box_wireframe((1, 1, 1)).vertices)
    faces = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
    inward.write_text(
        "V1\n8\n" + pts + "\n0\n0\n6\n" + "\n".join("4 " + " ".join(map(str, f)) for f in faces)
    )
    with pytest.raises(ModelError, match="point inwards"):
        load_cao(inward)


BRICK = Path(__file__).resolve().parents[2] / "data" / "lego_parts" / "brick-2x4.cao"


def test_loaded_parts_are_placed_by_t_and_tu(tmp_path):
    """load("part", t=[...], tu=[...]) puts the part's vertices at R(tu) p + t; two bricks
    side by side, the second turned a quarter round z, make one non-convex model."""
    (tmp_path / "parts").mkdir()
    (tmp_path / "parts" / "brick.cao").write_text(BRICK.read_text())
    model = tmp_path / "pair.cao"
    model.write_text(
        'V1\nload("parts/brick.cao")\n'
        'load("parts/brick.cao", t=[0.048; 0.0; 0.0], tu=[0; 0; 90 deg]) # the second\n'
    )
    wf = load_cao(model)
    assert wf.vertices.shape == (16, 3) and len(wf.faces) == 12
    brick = load_cao(BRICK)
    np.testing.assert_allclose(wf.vertices[:8], brick.vertices)
    turned = brick.vertices @ np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]]).T + [0.048, 0, 0]
    np.testing.assert_allclose(wf.vertices[8:], turned, atol=1e-12)
    np.testing.assert_allclose(wf.vertices.max(axis=0), [0.048, 0.032, 0.0096], atol=1e-12)


def test_load_errors_name_the_part_and_the_argument(tmp_path):
    model = tmp_path / "m.cao"
    model.write_text('V1\nload("lego_parts/brick-2x4.cao", t=[0; 0; 0])\n')
    with pytest.raises(ModelError, match="brick-2x4.cao' not found at"):
        load_cao(model)
    assert len(load_cao(model, parts_dir=BRICK.parents[1]).faces) == 6  # found in parts_dir
    model.write_text('V1\nload("lego_parts/brick-2x4.cao", t=[0; 0])\n')
    with pytest.raises(ModelError, match="needs 3 values"):
        load_cao(model, parts_dir=BRICK.parents[1])
    model.write_text('V1\nload("lego_parts/brick-2x4.cao", tu=[0; 0; 90 grad])\n')
    with pytest.raises(ModelError, match="expected deg or rad"):
        load_cao(model, parts_dir=BRICK.parents[1])
    model.write_text('V1\nload("lego_parts/brick-2x4.cao", scale=[1; 1; 1])\n')
    with pytest.raises(ModelError, match="not supported"):
        load_cao(model, parts_dir=BRICK.parents[1])
