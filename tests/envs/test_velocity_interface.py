"""Cartesian velocity interface: twists integrate to screw motions; limits hold."""

import numpy as np
import pytest

from envs.config import SceneConfig
from envs.robot import ARM_MAX_VELOCITY
from envs.sim import Simulation
from servo.geometry.se3 import invert, se3_exp, se3_log
from servo.interfaces import Command, TwistFrame


@pytest.fixture(scope="module")
def sims():
    return {
        s: Simulation(SceneConfig(scene=s), observe_cameras=()) for s in ("living_room", "pedestal")
    }


def random_twist(rng) -> np.ndarray:
    v = rng.normal(size=3)
    w = rng.normal(size=3)
    return np.concatenate([0.06 * v / np.linalg.norm(v), 0.25 * w / np.linalg.norm(w)])


@pytest.mark.parametrize("scene", ["living_room", "pedestal"])
@pytest.mark.parametrize("frame", [TwistFrame.CAMERA, TwistFrame.EE])
def test_constant_twist_moves_the_frame_by_its_integral(sims, scene, frame, rng):
    sim = sims[scene]
    pose = (lambda: sim.T_world_camera("hand")) if frame is TwistFrame.CAMERA else sim.T_world_tcp
    m, d = sim.model, sim.data
    if frame is TwistFrame.CAMERA:
        cam = sim.camera_ids["hand"]
        point, body = d.cam_xpos[cam], m.cam_bodyid[cam]
    else:
        site = sim.robot.tcp_site
        point, body = d.site_xpos[site], m.site_bodyid[site]
    for trial in range(3):
        sim.reset(trial)
        xi = random_twist(rng)
        T0 = pose()
        # Away from singularities and within the joint speed limits: scale the
        # twist so that no joint needs more than 60 % of its limit.
        J = sim.arm.frame_jacobian(point, body)
        assert np.linalg.svd(J, compute_uv=False)[-1] > 0.03
        R = T0[:3, :3]
        qd = np.linalg.solve(J, np.concatenate([R @ xi[:3], R @ xi[3:]]))
        xi *= min(1.0, 0.6 / np.max(np.abs(qd) / ARM_MAX_VELOCITY))
        steps = int(round(0.5 / sim.config.control_period))
        for _ in range(steps):
            sim.step(Command(arm_twist=xi, arm_frame=frame))
        # The torque-limited joints lag the reference by a few milliradians
        # while accelerating; the displacement is measured once they are at rest.
        for _ in range(10):
            sim.step(Command(arm_frame=frame))
        T_expected = T0 @ se3_exp(steps * sim.config.control_period * xi)
        moved = T_expected[:3, 3] - T0[:3, 3]
        angle = np.linalg.norm(se3_log(invert(T0) @ T_expected)[3:])
        err = se3_log(invert(T_expected) @ pose())
        assert np.linalg.norm(pose()[:3, 3] - T_expected[:3, 3]) <= 0.05 * np.linalg.norm(moved)
        assert np.linalg.norm(err[3:]) <= 0.05 * angle


def test_zero_command_holds_the_arm_still(sims):
    sim = sims["living_room"]
    sim.reset(0)
    T0 = sim.T_world_camera("hand")
    for _ in range(50):
        sim.step(Command())
    assert np.linalg.norm(sim.T_world_camera("hand")[:3, 3] - T0[:3, 3]) < 2e-4


def test_joint_velocity_limits_are_respected(sims):
    sim = sims["pedestal"]
    sim.reset(0)
    fast = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 5.0])  # 5 rad/s about the optical axis
    peak = np.zeros(6)
    for _ in range(10):
        sim.step(Command(arm_twist=fast))
        peak = np.maximum(peak, np.abs(sim.data.qvel[sim.arm.dof_adr]))
    assert np.all(peak <= ARM_MAX_VELOCITY * 1.05)
    assert peak.max() > 0.5 * ARM_MAX_VELOCITY.max()  # it did move, at the limit


# joint_2 and joint_3 have position limits; joint_2's upper one lies inside the
# pedestal, so it is not commanded into.
@pytest.mark.parametrize(("joint", "direction"), [(1, -1.0), (2, -1.0), (2, 1.0)])
def test_commanding_into_a_joint_limit_never_exceeds_it(joint, direction):
    import mujoco

    sim = Simulation(SceneConfig(scene="pedestal", props=()), observe_cameras=())
    m, d = sim.model, sim.data
    jid = m.joint(sim.scene.robot.names.arm_joints[joint]).id
    lo, hi = m.jnt_range[jid]
    # Start 0.3 rad short of the limit, clear of any contact.
    d.qpos[sim.arm.qpos_adr[joint]] = (hi - 0.3) if direction > 0 else (lo + 0.3)
    mujoco.mj_forward(m, d)
    sim.arm.reset()
    assert d.ncon == 0
    cam = sim.camera_ids["hand"]
    worst = -np.inf
    for _ in range(50):  # 2 s: the limit is reached after about 0.6 s
        # The camera twist that this joint alone would produce, at full speed.
        J = sim.arm.frame_jacobian(d.cam_xpos[cam], m.cam_bodyid[cam])
        R = sim.T_world_camera("hand")[:3, :3]
        xi_world = J[:, joint] * direction
        sim.step(Command(arm_twist=np.concatenate([R.T @ xi_world[:3], R.T @ xi_world[3:]])))
        q = d.qpos[sim.arm.qpos_adr[joint]]
        worst = max(worst, lo - q, q - hi)
    assert worst <= 0.0
    assert min(q - lo, hi - q) < 0.05  # it was driven up to the limit


def test_base_twist_moves_the_base_in_its_own_frame():
    sim = Simulation(SceneConfig(robot_start=(0.0, 0.0, np.pi / 2)), observe_cameras=())
    for _ in range(25):  # 1 s
        sim.step(Command(base_twist=np.array([0.2, 0.0, 0.0])))
    T = sim.T_world_base()
    # Facing +y, driving forward at 0.2 m/s for 1 s (minus the velocity servo's rise).
    assert T[1, 3] == pytest.approx(0.2, abs=0.01) and abs(T[0, 3]) < 2e-3
    obs = sim.observe()
    # Odometry starts at the start pose: forward is the odometry frame's +x.
    np.testing.assert_allclose(obs.T_odom_base[:3, 3], [T[1, 3], 0.0, 0.0], atol=1e-3)
