"""Pictures of one hand-over [004 Fig. 16]: the take, close up, and a room camera's view.

    python -m experiments.handover_views [--out runs/handover_views] [--seed 3]
                                         [--perception oracle]

Runs one hand-over episode (envs.tasks.handover_episode) and, at the moment the person
grips the object, writes ``handover.png``: a close view of the hand-over beside the
room camera nearest the person with the human tracker's joints drawn (palm in red).
Prints the episode's outcome.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from experiments.common import experiment_parser


def _close_view(sim, target: str) -> np.ndarray:
    """A view from beside the robot-person line, at the object, 480 x 360."""
    from servo.geometry.se3 import look_at

    obj = sim.T_world_prop(target)[:3, 3]
    base = sim.T_world_base()[:2, 3]
    line = obj[:2] - base
    side = np.array([-line[1], line[0]]) / np.linalg.norm(line)
    eye = np.array([*(obj[:2] + 0.9 * side - 0.3 * line / np.linalg.norm(line)), obj[2] + 0.25])
    sim.place_camera("external", look_at(eye, obj), fovy_deg=60)
    return sim.render("external")


def main(argv: list[str] | None = None) -> int:
    import cv2

    from envs.episode import run_episode
    from envs.tasks.handover import HandoverTask, Take
    from envs.tasks.handover_episode import room_view

    parser = experiment_parser(
        "handover_views",
        __doc__,
        "the same episode (one is all it runs)",
        seed=3,
        seed_help="the hand-over episode's seed",
    )
    parser.add_argument("--perception", default="oracle")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    task = HandoverTask()
    saved = {}

    def on_step(episode, obs):
        if episode.script.state is Take.GRIPPING and "picture" not in saved:
            sim = episode.sim
            saved["picture"] = np.hstack(
                [_close_view(sim, task.target), room_view(sim, episode.mission.person, 480, 360)]
            )

    record = run_episode(task, args.seed, args.perception, on_step=on_step)
    if "picture" in saved:
        path = out / "handover.png"
        cv2.imwrite(str(path), cv2.cvtColor(saved["picture"], cv2.COLOR_RGB2BGR))
        print(f"wrote {path}")
    print(f"seed {args.seed}: success {record['success']}, failure {record['failure']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
