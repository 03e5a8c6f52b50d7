"""The slip task [004 §6.2]: disturbances, the gripper model servo uses, and runs."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest

from envs.config import PropPlacement, SceneConfig
from envs.episode import run_episode
from envs.sim import Simulation
from envs.tasks.slip import PAD_FRICTION, SlipTask, slip_setup
from servo.errors import ConfigError
from servo.geometry.se3 import invert
from servo.grasp.gripper import gripper_boxes
from servo.interfaces import Command


@pytest.fixture(scope="module")
def sim():
    s = Simulation(
        SceneConfig(scene="pedestal", props=(PropPlacement("rice_package", -0.2, -0.08, 0.0),)),
        observe_cameras=(),
    )
    yield s
    s.close()


def test_bad_task_is_named():
    with pytest.raises(ConfigError, match="unknown scenario 'shake'"):
        SlipTask(scenario="shake")
    with pytest.raises(ConfigError, match="unknown prop"):
        SlipTask(prop="teapot")
    with pytest.raises(ConfigError, match="heavy_hold_ratio"):
        SlipTask(heavy_hold_ratio=(0.5, 1.2))


def test_drawn_disturbances_stay_in_their_ranges():
    pull, heavy = SlipTask(scenario="pull"), SlipTask(scenario="heavy")
    for seed in range(20):
        _, d = slip_setup(pull, seed)
        assert pull.pull_force_n[0] <= d.pull_force_n <= pull.pull_force_n[1]
        assert 2 * PAD_FRICTION * d.grip_force_n < pull.pull_force_n[0]  # the person wins
        assert 0 <= np.degrees(d.pull_tilt_rad) <= pull.pull_tilt_deg and d.pull_side in (-1, 1)
        _, h = slip_setup(heavy, seed)
        weight = h.mass_kg * 9.81
        assert heavy.heavy_mass_kg[0] <= h.mass_kg <= heavy.heavy_mass_kg[1]
        assert 2 * PAD_FRICTION * h.grip_force_n < 0.85 * weight  # too weak to hold it
    # the same seed, the same draw; another seed, another
    assert slip_setup(pull, 3) == slip_setup(pull, 3) != slip_setup(pull, 4)


def test_force_and_mass_act_on_the_prop_and_reset_restores_the_mass(sim):
    sim.reset(0)
    m0 = sim.prop_mass("rice_package")
    z0 = sim.T_world_prop("rice_package")[2, 3]
    sim.set_prop_mass("rice_package", 3 * m0)
    assert sim.T_world_prop("rice_package")[2, 3] == z0  # the state is untouched
    # 1.5 m0 g upwards lifts the prop of mass m0 but not one of 3 m0
    sim.apply_prop_force("rice_package", [0.0, 0.0, 1.5 * m0 * 9.81])
    for _ in range(5):
        sim.step(Command())
    assert abs(sim.T_world_prop("rice_package")[2, 3] - z0) < 1e-3
    sim.reset(0)
    assert sim.prop_mass("rice_package") == pytest.approx(m0)
    sim.apply_prop_force("rice_package", [0.0, 0.0, 1.5 * m0 * 9.81])
    sim.step(Command())
    v = sim.prop_velocity("rice_package")
    assert v[2] > 0.05 and sim.T_world_prop("rice_package")[2, 3] > z0
    with pytest.raises(ConfigError, match="finite"):
        sim.apply_prop_force("rice_package", [np.nan, 0.0, 0.0])
    with pytest.raises(ConfigError, match="unknown prop 'teapot'"):
        sim.set_prop_mass("teapot", 1.0)
    sim.reset(0)


def test_servos_gripper_boxes_cover_the_simulated_gripper(sim):
    """servo's gripper description (its own robot spec) against the MJCF the sim runs."""
    m, d = sim.model, sim.data
    sim.reset(0)
    for opening in (0.02, 0.055, 0.1):
        q = (0.12 - opening) / 2
        d.qpos[sim.robot.finger_qadr] = q
        mujoco.mj_forward(m, d)
        T_world_ee = sim.T_world_tcp()
        boxes = gripper_boxes(sim.observe(()).gripper_opening, margin_m=0.0)
        assert sim.observe(()).gripper_opening == pytest.approx(opening)
        names = ["palm", "flange", "camera_housing", "finger_left", "finger_right"]
        for name in names:
            g = m.geom(f"arm/parallel_gripper/{name}").id
            half = m.geom_size[g].copy()
            if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CYLINDER:
                half = np.array([half[0], half[0], half[1]])
            signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
            corners_world = d.geom_xpos[g] + (signs * half) @ d.geom_xmat[g].reshape(3, 3).T
            corners_ee = corners_world @ invert(T_world_ee)[:3, :3].T + invert(T_world_ee)[:3, 3]
            # a box that holds all its corners and is no bigger than it
            holding = [
                b for b in boxes
                if np.all(np.abs(corners_ee - b.T_frame_box[:3, 3]) <= b.half_size_m + 1e-6)
                and np.all(b.half_size_m <= half + 1e-6)
            ]  # fmt: skip
            assert holding, name
    sim.reset(0)


@pytest.mark.render
def test_oracle_runs_place_a_firm_grasp_and_catch_a_pull():
    stable = run_episode(SlipTask(scenario="stable"), 0, "oracle")
    assert stable["success"] and stable["placed"] and stable["detected_s"] is None
    assert stable["max_true_mm"] < 2.0 and stable["place_error_mm"] < 5.0
    pull = run_episode(SlipTask(scenario="pull"), 0, "oracle")
    assert pull["success"] and pull["final_phase"] == "handed_over"
    assert pull["detected_s"] > pull["pull_onset_s"]
    assert pull["latency_s"] <= 0.2 and pull["max_true_mm"] > 30  # the person has it


@pytest.mark.render
def test_vision_sees_the_heavy_object_slide_and_the_robot_grips_harder():
    r = run_episode(SlipTask(scenario="heavy"), 1, "model_tracker=vision")
    assert r["success"] and r["true_slip_s"] is not None
    assert -0.1 <= r["latency_s"] <= 0.2
    # after gripping harder the object is put down where it should be
    assert r["placed"] and r["place_error_mm"] < 10.0
    series = r["series"]
    est = np.array([v for v in series["est_mm"] if v is not None])
    true = np.array(series["true_mm"])
    assert np.linalg.norm(est, axis=1).max() > 7.0
    assert np.linalg.norm(true, axis=1).max() > 10.0


def test_servo_eval_runs_slip_with_the_fetch_record_format(tmp_path):
    from envs.evaluate import evaluate

    summary = evaluate(tmp_path / "run", 1, seed_start=2, task=SlipTask(scenario="pull"),
                       progress=False)  # fmt: skip
    assert summary["mission"] == "slip" and summary["successes"] == 1
    record = json.loads((tmp_path / "run" / "episodes.jsonl").read_text().splitlines()[0])
    assert record["task"] == "slip" and record["seed"] == 2 and record["scenario"] == "pull"
    assert record["task_config"]["scenario"] == "pull" and record["latency_s"] <= 0.2
