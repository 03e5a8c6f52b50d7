"""Contact physics: props rest on the table; the gripper holds them by friction."""

import numpy as np
import pytest

from envs.assets import prop_catalog
from envs.config import PropPlacement, SceneConfig
from envs.sim import Simulation
from servo.geometry.se3 import invert, se3_log, transform
from servo.interfaces import Command, TwistFrame


def test_props_settle_on_the_table_and_stay():
    sim = Simulation(SceneConfig(scene="living_room"), observe_cameras=())
    start = {n: sim.T_world_prop(n)[:3, 3].copy() for n in sim.prop_names}
    for _ in range(int(5.0 / sim.config.control_period)):
        sim.step(Command())
    for name in sim.prop_names:
        drift = np.linalg.norm(sim.T_world_prop(name)[:3, 3] - start[name])
        assert drift < 1e-3, (name, drift)
        # Upright, resting on its bottom face at the table height.
        T = sim.T_world_prop(name)
        assert T[2, 2] > 0.9999
        half = sim.scene.props[name].half_height
        assert T[2, 3] - half == pytest.approx(sim._table_top_z, abs=1.5e-3)


def servo_tcp(sim, T_world_target, closure, max_steps=250):
    """Proportional Cartesian servo of the tool centre point (ground truth target)."""
    for _ in range(max_steps):
        e = se3_log(invert(sim.T_world_tcp()) @ T_world_target)
        if np.linalg.norm(e[:3]) < 1e-3 and np.linalg.norm(e[3:]) < np.deg2rad(0.5):
            return True
        twist = 2.0 * e
        twist[:3] = np.clip(twist[:3], -0.15, 0.15)
        twist[3:] = np.clip(twist[3:], -0.6, 0.6)
        sim.step(Command(arm_twist=twist, arm_frame=TwistFrame.EE, gripper_closure=closure))
    return False


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(prop_catalog()))
def test_gripper_lifts_a_prop_by_friction_and_drops_it_when_opened(name):
    sim = Simulation(
        SceneConfig(scene="pedestal", props=(PropPlacement(name, -0.05, 0, 0),)), observe_cameras=()
    )
    m = sim.model
    assert m.neq == 1 and m.eq_type[0] == 2  # only the finger coupling: no weld, ever
    T_obj = sim.T_world_prop(name)
    # Side grasp: approach along world +x, fingers closing along world y.
    R = np.column_stack([[0, -1, 0], [0, 0, -1], [1, 0, 0]]).astype(float)
    grasp = transform(R, T_obj[:3, 3])
    pre = grasp.copy()
    pre[0, 3] -= 0.12
    assert servo_tcp(sim, pre, 0.0) and servo_tcp(sim, grasp, 0.0)
    for _ in range(25):
        obs = sim.step(Command(gripper_closure=1.0, grip_force=30.0))
    width = prop_catalog()[name]["size_m"][1 if prop_catalog()[name]["shape"] == "box" else 0]
    if prop_catalog()[name]["shape"] == "cylinder":
        width *= 2
    assert obs.gripper_opening == pytest.approx(width, abs=3e-3)  # stopped on the object
    assert obs.gripper_force == pytest.approx(30.0, rel=0.05)  # bounded grip force
    lift = grasp.copy()
    lift[2, 3] += 0.15
    servo_tcp(sim, lift, 1.0, max_steps=60)
    T_tcp_obj = invert(sim.T_world_tcp()) @ sim.T_world_prop(name)
    for _ in range(50):  # hold for 2 s
        sim.step(Command(gripper_closure=1.0))
    slip = np.linalg.norm(
        (invert(sim.T_world_tcp()) @ sim.T_world_prop(name))[:3, 3] - T_tcp_obj[:3, 3]
    )
    assert sim.T_world_prop(name)[2, 3] > T_obj[2, 3] + 0.12
    assert slip < 1e-3
    finger_contacts = [
        c for c in sim.contacts() if name in c.geom1 + c.geom2 and "finger" in c.geom1 + c.geom2
    ]
    assert finger_contacts and all(c.normal_force > 0 for c in finger_contacts)
    for _ in range(25):
        sim.step(Command(gripper_closure=0.0))
    assert sim.T_world_prop(name)[2, 3] < T_obj[2, 3] + 0.12  # released: it falls
