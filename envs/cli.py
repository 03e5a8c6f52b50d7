"""The ``servo`` command line: scenes, render, demo, eval, train.

servo scenes
servo render --scene living_room --camera hand --seed 0 --out hand.png
servo demo --seed 0 --out demo.mp4
servo train recognition|eigenspace [--object rice_package] [--grid mission|dense|baseline]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from envs import _gl  # noqa: F401  (chooses the GL backend before mujoco loads)
from envs.assets import prop_catalog
from envs.config import SCENES, Randomization, SceneConfig
from servo.errors import ServoError

CAMERAS = ("hand", "standalone", "external")
RENDER_RANDOMIZATION = Randomization(
    prop_xy=0.03, prop_yaw=0.3, light=0.2, texture_hue=0.0, camera_noise=0.0
)


def _cmd_scenes(args: argparse.Namespace) -> int:
    print("scenes:")
    print("  living_room  mobile manipulator (eye-in-hand) in a living room with a dinner table")
    print("  pedestal     the arm on a fixed pedestal beside a table, stand-alone camera")
    print(f"cameras: {', '.join(CAMERAS)}")
    print("props:")
    for name, spec in prop_catalog().items():
        size = " x ".join(f"{s * 100:.1f}" for s in spec["size_m"])
        dims = "w x d x h" if spec["shape"] == "box" else "r x h"
        print(
            f"  {name:15s} {spec['shape']:8s} {size:>18s} cm ({dims})  "
            f"{spec['mass_kg']:.2f} kg  {spec['role']}"
        )
    return 0


def _make_config(args: argparse.Namespace, **extra) -> SceneConfig:
    rnd = RENDER_RANDOMIZATION if getattr(args, "randomize", False) else Randomization()
    return SceneConfig(scene=args.scene, shadows=args.shadows, randomization=rnd, **extra)


def _cmd_render(args: argparse.Namespace) -> int:
    import cv2

    from envs.sim import Simulation

    if args.camera not in CAMERAS:
        raise ServoError(f"unknown camera '{args.camera}'; cameras: {', '.join(CAMERAS)}")
    extra = {}
    if args.robot_start is not None:
        try:
            extra["robot_start"] = tuple(float(v) for v in args.robot_start.split(","))
        except ValueError as exc:
            raise ServoError(
                f"--robot-start must be 'x,y,yaw' in metres and radians, got '{args.robot_start}'"
            ) from exc
    sim = Simulation(_make_config(args, **extra), observe_cameras=())
    sim.reset(args.seed)
    img = sim.render(args.camera, args.width, args.height)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(out), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    print(
        f"wrote {out} ({img.shape[1]}x{img.shape[0]}, camera {args.camera}, "
        f"scene {args.scene}, seed {args.seed})"
    )
    return 0


def _task(args: argparse.Namespace):
    from envs.tasks.fetch import FetchTaskConfig

    if getattr(args, "mission", "fetch") == "align_track":
        from envs.tasks.align_track import AlignTrackTask

        return AlignTrackTask(prop=args.target)
    if getattr(args, "mission", "fetch") == "slip":
        from envs.tasks.slip import SlipTask

        return SlipTask(prop=args.target, scenario=args.scenario)
    return FetchTaskConfig(target=args.target)


def _cmd_demo(args: argparse.Namespace) -> int:
    from envs.episode import run_episode

    t0 = time.perf_counter()
    record = run_episode(_task(args), args.seed, args.perception, video=args.out, servo=args.servo)
    record["video"] = args.out
    record["wall_time_s"] = round(time.perf_counter() - t0, 2)
    print(json.dumps(record, indent=2))
    return 0 if record["success"] else 1


def _cmd_eval(args: argparse.Namespace) -> int:
    from envs.evaluate import MISSIONS, baseline_gate, evaluate, format_summary

    if args.mission not in MISSIONS:
        raise ServoError(f"unknown mission '{args.mission}'; missions: {', '.join(MISSIONS)}")
    summary = evaluate(
        args.out,
        args.episodes,
        args.seed_start,
        args.workers,
        args.backend,
        args.perception,
        _task(args),
        args.ray_address,
        progress=not args.no_progress,
        servo=args.servo,
    )
    print(format_summary(summary))
    print(
        f"records: {Path(args.out) / 'episodes.jsonl'}; summary: {Path(args.out) / 'summary.json'}"
    )
    if args.baseline:
        passed, message = baseline_gate(summary, args.baseline)
        print(message)
        return 0 if passed else 1
    return 0


def _cmd_train(args: argparse.Namespace) -> int:
    from envs.tasks.views import GRIDS
    from envs.training import (
        cache_dir,
        default_workers,
        load_or_train_eigenspace,
        load_or_train_recognition,
    )

    catalog = prop_catalog()
    if args.object is not None and args.object not in catalog:
        raise ServoError(f"unknown object '{args.object}'; objects: {', '.join(catalog)}")
    if args.model == "recognition":
        # Every prop is a classifier (the distractor too): each one's negatives
        # are the others, so they are trained together on one set of scenes.
        print(f"cache: {cache_dir()}")
        t0 = time.perf_counter()
        load_or_train_recognition(
            [args.object] if args.object else None,
            rebuild=args.rebuild,
            workers=default_workers() if args.workers is None else args.workers,
        )
        print(f"recognition: ready in {time.perf_counter() - t0:.1f} s")
        return 0
    names = (
        [args.object] if args.object else [n for n, s in catalog.items() if s["role"] == "target"]
    )
    if args.grid not in GRIDS:
        raise ServoError(f"unknown grid '{args.grid}'; grids: {', '.join(GRIDS)}")
    print(f"cache: {cache_dir()}")
    for name in names:
        t0 = time.perf_counter()
        load_or_train_eigenspace(name, args.grid, rebuild=args.rebuild)
        print(f"{name}: ready in {time.perf_counter() - t0:.1f} s")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="servo", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("scenes", help="list scenes, cameras and props").set_defaults(func=_cmd_scenes)

    def scene_args(p: argparse.ArgumentParser) -> None:
        p.add_argument("--seed", type=int, default=0)
        p.add_argument("--shadows", action="store_true", help="lights cast shadows (slow)")
        p.add_argument(
            "--randomize",
            action="store_true",
            help="randomise prop poses and lighting from the seed",
        )

    r = sub.add_parser("render", help="write one camera's image as a PNG")
    r.add_argument("--scene", default="living_room")
    r.add_argument("--camera", default="hand")
    r.add_argument("--out", required=True)
    r.add_argument("--width", type=int, default=None)
    r.add_argument("--height", type=int, default=None)
    r.add_argument(
        "--robot-start",
        default=None,
        metavar="X,Y,YAW",
        help="mobile base pose in the living room [m, m, rad]",
    )
    scene_args(r)
    r.set_defaults(func=_cmd_render)

    def mission_args(p: argparse.ArgumentParser) -> None:
        p.add_argument("--target", default="rice_package", help="prop to fetch")
        p.add_argument(
            "--perception",
            default="oracle",
            help="oracle, vision, or e.g. tracker=vision,pose_init=oracle over "
            "detector, tracker, pose_init, model_tracker",
        )
        p.add_argument(
            "--servo",
            default="pbvs",
            choices=("pbvs", "ibvs"),
            help="alignment law: position-based (004 §5.4.1) or image-based on model points "
            "(§5.4.2)",
        )

    d = sub.add_parser("demo", help="one fetch episode with video (hand camera | external view)")
    d.add_argument("--out", default="demo.mp4")
    d.add_argument("--seed", type=int, default=0, help="the seed servo eval ran")
    mission_args(d)
    d.set_defaults(func=_cmd_demo)

    e = sub.add_parser("eval", help="many seeded episodes: records, summary, regression gate")
    e.add_argument(
        "mission",
        help="fetch, align_track (pedestal, moving object) or slip (pedestal, carry and place)",
    )
    e.add_argument(
        "--scenario",
        default="stable",
        choices=("stable", "pull", "heavy"),
        help="slip only: a firm grasp, a person pulling the object out, or a heavy object "
        "held too weakly",
    )
    e.add_argument("--episodes", type=int, default=20)
    e.add_argument("--seed-start", type=int, default=0)
    e.add_argument("--workers", type=int, default=max(1, (os.cpu_count() or 1)))
    e.add_argument("--backend", choices=("local", "ray"), default="local")
    e.add_argument("--ray-address", default=None, help="an existing Ray cluster")
    e.add_argument("--out", required=True, help="run folder (resumable)")
    e.add_argument("--baseline", default=None, help="earlier summary.json: fail if worse")
    e.add_argument("--no-progress", action="store_true")
    mission_args(e)
    e.set_defaults(func=_cmd_eval)

    t = sub.add_parser("train", help="render training views and train (cached on disk)")
    t.add_argument(
        "model",
        choices=("recognition", "eigenspace"),
        help="recognition: SVM detectors (004 §3.1); eigenspace: initial pose (004 §5.2)",
    )
    t.add_argument(
        "--object",
        default=None,
        help="one prop (default: every prop for recognition, every target prop for eigenspace)",
    )
    t.add_argument(
        "--grid",
        default="mission",
        help="training views: mission (1008, the fetch mission's), dense (576) or baseline (96)",
    )
    t.add_argument("--rebuild", action="store_true", help="ignore the cache")
    t.add_argument(
        "--workers",
        type=int,
        default=None,
        help="processes for recognition training (default: one per core, at most 8; "
        "the models are the same for any number)",
    )
    t.set_defaults(func=_cmd_train)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "scene", None) is not None and args.scene not in SCENES:
        parser.error(f"unknown scene '{args.scene}'; valid scenes: {', '.join(SCENES)}")
    try:
        return int(args.func(args) or 0)
    except ServoError as exc:
        print(f"servo: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
