"""Simulation speed in the living room, printed as JSON.

    python -m experiments.bench_sim [--seconds 3] [--shadows] [--conditions clean|paper|hard]

Figures: physics steps/s (2 ms steps, robot and 8 props), hand-camera
renders/s at the configured resolution, env steps/s (one 40 ms control step
with the hand camera rendered) with the arm idle and with a camera twist
commanded (the Cartesian controller runs every physics step).
"""

from __future__ import annotations

import json
import os
import platform
import time

import mujoco
import numpy as np

import envs
from envs.conditions import CONDITIONS
from experiments.common import experiment_parser, report
from servo.interfaces import Command, TwistFrame


def rate(fn, seconds: float) -> float:
    """Calls per second of fn() over about ``seconds`` of wall time."""
    fn()
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        fn()
        n += 1
    return n / (time.perf_counter() - t0)


def main() -> None:
    ap = experiment_parser(
        "bench_sim", __doc__, "0.2 s per figure", seed_help="the scene's reset seed"
    )
    ap.add_argument("--seconds", type=float, default=3.0, help="wall time per figure")
    ap.add_argument("--shadows", action="store_true")
    ap.add_argument(
        "--conditions", choices=tuple(CONDITIONS), default="clean",
        help="appearance conditions (envs.conditions): paper and hard cast shadows",
    )  # fmt: skip
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=240)
    args = ap.parse_args()
    if args.quick:
        args.seconds = 0.2
    cfg = envs.SceneConfig(
        shadows=args.shadows,
        camera_width=args.width,
        camera_height=args.height,
        conditions=CONDITIONS[args.conditions],
    )
    sim = envs.Simulation(cfg)
    sim.reset(args.seed)
    m, d = sim.model, sim.data
    physics = rate(lambda: mujoco.mj_step(m, d), args.seconds)
    sim.reset(args.seed)
    render = rate(lambda: sim.render("hand"), args.seconds)
    idle = Command()
    sim.reset(args.seed)
    env_idle = rate(lambda: sim.step(idle), args.seconds)
    moving = Command(
        arm_twist=np.array([0.0, 0.0, 0.0, 0.0, 0.05, 0.0]), arm_frame=TwistFrame.CAMERA
    )
    sim.reset(args.seed)
    env_twist = rate(lambda: sim.step(moving), args.seconds)
    text = json.dumps(
        {
            "scene": "living_room",
            "resolution": f"{args.width}x{args.height}",
            "shadows": args.shadows,
            "conditions": args.conditions,
            "mujoco_gl": os.environ.get("MUJOCO_GL"),
            "mujoco": mujoco.__version__,
            "cpu": platform.processor() or platform.machine(),
            "physics_steps_per_s": round(physics, 1),
            "hand_renders_per_s": round(render, 1),
            "env_steps_per_s_idle_arm": round(env_idle, 1),
            "env_steps_per_s_camera_twist": round(env_twist, 1),
            "realtime_factor_camera_twist": round(env_twist * cfg.control_period, 2),
        },
        indent=2,
    )
    report(args.out, "bench_sim.json", text)


if __name__ == "__main__":
    main()
