"""The three-line initialisation of [002 §7] on rendered stereo views.

    python -m experiments.line_init [--out runs/line_init] [--trials 12] [--seed 0]
        [--views cam0]

The studio's person stands in the canonical pose (its rest pose: upright,
arms stretched) at a random place within 0.5 m of the centre, turned to
face the stereo head within ±60° ([002]: the user faces the cameras),
each shoulder raised or lowered by up to 15°. servo.human.initial_pose
fits the torso and arm lines to the depth-background-subtracted points and
poses the upper-body model; the error of its 8 landmarks against the
studio's is printed per trial and summarised (median, worst). Writes
trials.csv and summary.md.
"""

from __future__ import annotations

import numpy as np

from experiments.common import experiment_parser, write_csv


def main() -> None:
    ap = experiment_parser(
        "line_init", __doc__, "2 trials", seed_help="the person's placements and the depth noise"
    )
    ap.add_argument("--trials", type=int, default=12)
    ap.add_argument("--views", default="cam0")
    args = ap.parse_args()
    if args.quick:
        args.trials = 2
    from envs.capture import CaptureStudio, StudioConfig
    from servo.human.common.depth import DepthBackground, person_points
    from servo.human.constrained.limb_icp import LANDMARKS, UpperBody
    from servo.human.constrained.line_init import initial_pose

    studio = CaptureStudio(StudioConfig(seed=args.seed))
    model, q0 = studio.body_model(), studio.model.qpos0.copy()
    body, R0, p0 = UpperBody.of_body(model, q0)
    views = args.views.split(",")
    backgrounds = {n: DepthBackground(studio.empty_depth(n)) for n in views}
    rng = np.random.default_rng(args.seed)
    ids = [model.body(b) for b in LANDMARKS]
    rows = []
    for trial in range(args.trials):
        q = q0.copy()
        q[:2] += rng.uniform(-0.5, 0.5, 2)
        cam = studio.T_world_cam(views[0])[:3, 3]
        toward = cam[:2] - q[:2]
        facing = np.arctan2(toward[1], toward[0])  # the rest pose faces -y: turn it onto this
        heading = facing + np.pi / 2 + rng.uniform(-np.pi / 3, np.pi / 3)
        c, s = np.cos(heading / 2), np.sin(heading / 2)
        w, x, y, z = q[3:7]
        q[3:7] = [c * w - s * z, c * x - s * y, c * y + s * x, c * z + s * w]
        for joint in ("lhumerusrz", "rhumerusrz"):
            q[model.joint_qadr[model.joint(joint)]] += np.radians(rng.uniform(-15, 15))
        studio.set_pose(q)
        frames = studio.frames(cameras=tuple(views), depth=True)
        pts = person_points(frames, backgrounds)
        toward_3d = np.r_[toward / np.linalg.norm(toward), 0.0]
        R, p = initial_pose(body, R0, p0, pts, toward_camera=toward_3d)
        err = np.linalg.norm(body.landmarks(R, p) - model.forward(q)[0][ids], axis=1)
        off_deg = np.degrees(heading - facing - np.pi / 2)
        rows.append({
            "trial": trial, "points": len(pts), "heading_off_deg": off_deg,
            "mean_mm": 1000 * err.mean(), "max_mm": 1000 * err.max(),
            **{f"err_{b}_mm": 1000 * e for b, e in zip(LANDMARKS, err, strict=True)},
        })  # fmt: skip
        print(f"trial {trial}: mean {1000 * err.mean():.0f} mm, worst {1000 * err.max():.0f} mm",
              flush=True)  # fmt: skip
    studio.close()
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(args.out / "trials.csv", rows)
    mean = np.array([r["mean_mm"] for r in rows])
    worst = np.array([r["max_mm"] for r in rows])
    text = (
        f"# Three-line initialisation [002 §7], {len(rows)} trials, views {args.views}\n\n"
        f"landmark error: median of the trial means {np.median(mean):.0f} mm, "
        f"worst trial mean {mean.max():.0f} mm; worst landmark {worst.max():.0f} mm; "
        f"trials with every landmark within 10 cm: {np.mean(worst <= 100):.0%}\n"
    )
    (args.out / "summary.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
