"""A scripted episode for ``servo demo``: the robot drives up to the dinner table.

Open-loop on purpose (the closed-loop fetch mission replaces it): the base
turns towards the table and drives to a stand-off point, then the hand camera
tilts down onto the props. The video shows the hand camera beside the
external view, with phase and time.
"""

from __future__ import annotations

import math
import time

import numpy as np

from envs.config import SceneConfig
from envs.sim import Simulation
from envs.video import Mp4Writer, label, side_by_side
from servo.interfaces import Command, TwistFrame

STANDOFF_M = 1.05  # base centre to table centre at the end of the approach [m]


def scripted_approach(
    config: SceneConfig, seed: int, out: str, duration: float = 12.0, fps_divisor: int = 1
) -> dict:
    """Run the scripted approach and write the MP4 ``out``; return figures."""
    sim = Simulation(config, observe_cameras=("hand",))
    obs = sim.reset(seed)
    table_xy = sim.physics.named.data.site_xpos["table_top"][:2].copy()
    render_s = 0.0
    steps = int(round(duration / config.control_period))
    phase = "approach"
    with Mp4Writer(out, fps=1.0 / config.control_period / fps_divisor) as video:
        for k in range(steps):
            T = obs.T_odom_base
            T_world_base = sim._T_world_odom @ T
            x, y = T_world_base[0, 3], T_world_base[1, 3]
            yaw = math.atan2(T_world_base[1, 0], T_world_base[0, 0])
            dx, dy = table_xy[0] - x, table_xy[1] - y
            dist = math.hypot(dx, dy)
            heading_err = math.atan2(dy, dx) - yaw
            heading_err = math.atan2(math.sin(heading_err), math.cos(heading_err))
            base = np.zeros(3)
            arm = np.zeros(6)
            if dist > STANDOFF_M + 0.01:
                base = np.array([min(0.35, 0.8 * (dist - STANDOFF_M)), 0.0, 1.5 * heading_err])
            else:
                phase = "look down"
                if sim.time < duration - 2.0:
                    arm[3] = -0.12  # pitch the camera down about its x axis [rad/s]
            obs = sim.step(Command(base_twist=base, arm_twist=arm, arm_frame=TwistFrame.CAMERA))
            if k % fps_divisor == 0:
                t0 = time.perf_counter()
                external = sim.render("external")
                render_s += time.perf_counter() - t0
                hand = label(obs.frames["hand"].image, ["hand camera", f"t = {obs.t:5.2f} s"])
                ext = label(external, [f"phase: {phase}", f"distance to table {dist:4.2f} m"])
                video.write(side_by_side(hand, ext))
        frames = video.frames
    return {
        "seed": seed,
        "video": str(out),
        "frames": frames,
        "sim_time_s": round(sim.time, 3),
        "final_distance_to_table_m": round(dist, 3),
        "phase": phase,
        "external_render_s": round(render_s, 2),
    }
