import numpy as np

from servo.geometry.se3 import so3_exp, transform
from servo.grasp.grasps import MAX_OPENING_M, choose_grasp, predefined_grasps
from servo.objects import object_models


def test_every_prop_has_valid_grasps_that_fit_the_hand():
    for model in object_models().values():
        grasps = predefined_grasps(model)
        assert grasps, model.name
        for g in grasps:
            R = g.T_obj_ee[:3, :3]
            np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
            assert np.linalg.det(R) > 0
            assert g.width <= MAX_OPENING_M
            # The tool centre point is inside the object, below its top.
            assert g.T_obj_ee[2, 3] < model.height / 2
            # The pre-grasp is back along the approach, above the object.
            assert g.T_obj_pregrasp[2, 3] > g.T_obj_ee[2, 3] + 0.05


def test_box_is_closed_across_a_dimension_that_fits():
    rice = object_models()["rice_package"]
    for g in predefined_grasps(rice):
        closing = g.T_obj_ee[:3, 0]
        assert abs(closing @ [0, 1, 0]) > 0.99  # 5.5 cm depth, not the 12 cm width


def test_choice_prefers_least_rotation_and_rejects_a_toppled_object():
    model = object_models()["soda_can"]
    grasps = predefined_grasps(model)
    T_base_obj = transform(np.eye(3), [0.7, 0.0, 0.8])
    wanted = grasps[3]
    T_base_ee = T_base_obj @ wanted.T_obj_pregrasp @ transform(so3_exp([0, 0, 0.05]), [0, 0, 0])
    assert choose_grasp(grasps, T_base_obj, T_base_ee).name == wanted.name
    lying = transform(so3_exp([np.pi / 2, 0, 0]), [0.7, 0.0, 0.78])
    assert choose_grasp(grasps, lying, T_base_ee) is None
