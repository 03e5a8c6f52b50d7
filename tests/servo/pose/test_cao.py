"""The ViSP .cao reader: the tea-box model, and errors that name the problem."""

from __future__ import annotations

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
