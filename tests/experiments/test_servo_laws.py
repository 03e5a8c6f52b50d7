"""The PBVS / IBVS comparison: both converge on the large motion and show their known paths."""

from __future__ import annotations

from experiments import servo_laws as sl


def test_pbvs_goes_straight_in_space_ibvs_straight_in_the_image():
    pbvs = sl.run("pbvs", 90.0, 40.0, 0.2)
    ibvs = sl.run("ibvs-current", 90.0, 40.0, 0.2)
    mean = sl.run("ibvs-mean", 90.0, 40.0, 0.2)
    for r in (pbvs, ibvs, mean):
        assert r["converged_s"] < 20.0, r["law"]  # all converge on the [004 Fig. 15]-like case
    assert pbvs["path_over_straight"] < 1.01 < ibvs["path_over_straight"]
    assert ibvs["image_path_over_straight"] < 1.02 < pbvs["image_path_over_straight"]
    assert ibvs["retreat_mm"] > 20.0 and pbvs["retreat_mm"] < 1.0
