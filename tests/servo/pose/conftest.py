"""Fixtures of the pose tests: a trained eigenspace model and its views (rendered)."""

from __future__ import annotations

import math

import pytest

from servo.pose.eigenspace import EigenspacePoseModel


@pytest.fixture(scope="session")
def trained():
    """The baseline grid of rice_package views, its eigenspace model, and one grid view
    seen again off-centre, centred, and off-centre by a rolled camera."""
    from envs.tasks.views import grid_views, render_views

    views = grid_views("rice_package", "baseline")
    model = EigenspacePoseModel().fit(views.images, views.T_cam_obj, views.windows, views.camera)
    # one view of the grid seen again, the camera aimed 6 cm beside the box
    az, el, d = 2 * math.pi * 3 / 8, math.radians(40.0), 0.6
    shifted = render_views(
        "rice_package",
        [(az, el, d, (0.06, -0.04)), (az, el, d, (0.0, 0.0)), (az, el, d, (0.03, 0.02), 0.6)],
    )
    return views, model, shifted
