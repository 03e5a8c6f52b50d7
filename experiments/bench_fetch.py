"""Wall time of fetch episodes on one core (oracle perception), printed as JSON.

    python -m experiments.bench_fetch [--episodes 5] [--seed 0]

Pins the process to one CPU and Mesa's rasteriser to one thread
(LP_NUM_THREADS=1), then runs the episodes one after another and reports the
wall time per episode (median, max), the simulated time, and the share of
wall time spent stepping physics and rendering the hand camera.
"""

from __future__ import annotations

import os

os.environ.setdefault("LP_NUM_THREADS", "1")  # before Mesa loads

import json  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from experiments.common import experiment_parser, report  # noqa: E402


def main() -> None:
    ap = experiment_parser(
        "bench_fetch", __doc__, "1 episode", seed_help="the first episode's seed",
        seed_aliases=("--seed-start",),
    )  # fmt: skip
    ap.add_argument("--episodes", type=int, default=5)
    args = ap.parse_args()
    if args.quick:
        args.episodes = 1
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})

    import envs.sim
    from envs.episode import run_episode
    from envs.tasks.fetch import FetchTaskConfig

    # Time the two floors of an episode: physics steps and hand-camera renders.
    spent = {"render_s": 0.0, "step_s": 0.0}

    def timed(fn, key):
        def wrapper(*a, **k):
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                spent[key] += time.perf_counter() - t0

        return wrapper

    envs.sim.Simulation.render = timed(envs.sim.Simulation.render, "render_s")
    envs.sim.Simulation.step = timed(envs.sim.Simulation.step, "step_s")
    walls, sims, successes = [], [], 0
    for seed in range(args.seed, args.seed + args.episodes):
        t0 = time.perf_counter()
        record = run_episode(FetchTaskConfig(), seed, "oracle")
        walls.append(time.perf_counter() - t0)
        sims.append(record["sim_time_s"])
        successes += record["success"]
    total = sum(walls)
    text = json.dumps(
        {
            "episodes": args.episodes,
            "successes": successes,
            "cpus": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
            "LP_NUM_THREADS": os.environ["LP_NUM_THREADS"],
            "wall_time_s": {
                "median": round(float(np.median(walls)), 2),
                "max": round(float(np.max(walls)), 2),
            },
            "sim_time_s_median": round(float(np.median(sims)), 2),
            "realtime_factor": round(sum(sims) / total, 2),
            "share_render_hand": round(spent["render_s"] / total, 3),
            "share_step_incl_render": round(spent["step_s"] / total, 3),
        },
        indent=2,
    )
    report(args.out, "bench_fetch.json", text)


if __name__ == "__main__":
    main()
