"""The ``servo`` command line: scenes, render, demo, eval, train.

servo scenes
servo render --scene living_room --camera hand --seed 0 --out hand.png
servo demo --seed 0 --out demo.mp4
servo eval fetch --episodes 20 --out runs/fetch [--baseline runs/base/summary.json]
servo train recognition|eigenspace [--object rice_package] [--grid mission|dense|baseline]

A bad input is one line naming it and what was expected, exit status 2, before
anything is built: the options are checked by their argparse types and by
:func:`check_args` (envs/cli_args.py holds the types).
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
from envs.cli_args import (
    COUNT,
    HEIGHT,
    IMAGE_SUFFIXES,
    MAX_IMAGE_SIZE,
    SEED,
    WIDTH,
    Parser,
    baseline_summary,
    check_args,
    image_path,
    rerun_path,
    robot_start,
    run_folder,
    target_prop,
    video_path,
)
from envs.conditions import CONDITIONS
from envs.config import Randomization, SceneConfig
from envs.scorecard import SCORECARD_SEED_START
from servo.errors import ServoError

CAMERAS = ("hand", "standalone", "external")
RENDER_RANDOMIZATION = Randomization(
    prop_xy=0.03, prop_yaw=0.3, light=0.2, texture_hue=0.0, camera_noise=0.0
)
INTERRUPTED = 130  # the shell's status of a process ended by SIGINT (128 + 2)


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
    look = CONDITIONS[args.conditions or "clean"]
    return SceneConfig(
        scene=args.scene, shadows=args.shadows, randomization=rnd, conditions=look, **extra
    )


def _cmd_render(args: argparse.Namespace) -> int:
    import cv2

    from envs.sim import Simulation

    if args.camera not in CAMERAS:
        raise ServoError(f"unknown camera '{args.camera}'; cameras: {', '.join(CAMERAS)}")
    extra = {} if args.robot_start is None else {"robot_start": args.robot_start}
    sim = Simulation(_make_config(args, **extra), observe_cameras=())
    sim.reset(args.seed)
    img = sim.render(args.camera, args.width, args.height)
    out = args.out
    out.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(out), cv2.cvtColor(img, cv2.COLOR_RGB2BGR)):
        raise ServoError(f"could not write the image '{out}'")
    print(
        f"wrote {out} ({img.shape[1]}x{img.shape[0]}, camera {args.camera}, "
        f"scene {args.scene}, seed {args.seed})"
    )
    return 0


def _task(args: argparse.Namespace):
    from envs.tasks.base import task_for

    mission = getattr(args, "mission", "fetch")
    return task_for(mission, args.target, args.conditions, getattr(args, "scenario", None))


def _cmd_demo(args: argparse.Namespace) -> int:
    from envs.episode import run_episode

    task = _task(args)
    training_s = task.prepare(
        args.perception, progress=True, report=lambda line: print(line, file=sys.stderr)
    )
    print(
        f"servo demo: running seed {args.seed} ({args.perception}) -> {args.out}", file=sys.stderr
    )
    t0 = time.perf_counter()
    if args.mission != "fetch" and args.rerun is not None:
        raise ServoError(f"servo demo --mission {args.mission}: --rerun records fetch only")
    record = run_episode(
        task,
        args.seed,
        args.perception,
        servo=args.servo,
        video=str(args.out),
        progress=True,
        rerun=None if args.rerun is None else str(args.rerun),
    )
    if args.rerun is not None:
        record["rerun"] = str(args.rerun)
    record["video"] = str(args.out)
    record["wall_time_s"] = round(time.perf_counter() - t0, 2)
    record["training_wall_time_s"] = round(training_s, 2)
    print(json.dumps(record, indent=2))
    return 0 if record["success"] else 1


def _cmd_eval(args: argparse.Namespace) -> int:
    from envs.evaluate import (
        RECORDS,
        SUMMARY,
        Interrupted,
        baseline_gate,
        evaluate,
        format_summary,
        read_records,
    )

    try:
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
            report=lambda line: print(line, file=sys.stderr, flush=True),
        )
    except KeyboardInterrupt as stop:  # also before the first episode (while starting)
        if isinstance(stop, Interrupted):
            saved = stop.saved
        else:
            seeds = range(args.seed_start, args.seed_start + args.episodes)
            saved = sum(1 for r in read_records(args.out / RECORDS) if r["seed"] in seeds)
        print(
            f"servo eval: interrupted; {saved} of {args.episodes} episodes are saved in "
            f"{args.out / RECORDS}; rerun the same command to resume",
            file=sys.stderr,
        )
        return INTERRUPTED
    print(format_summary(summary))
    print(f"records: {args.out / RECORDS}; summary: {args.out / SUMMARY}")
    if args.baseline:
        passed, message = baseline_gate(summary, args.baseline)
        print(message)
        return 0 if passed else 1
    return 0


def _cmd_scorecard(args: argparse.Namespace) -> int:
    from envs.evaluate import Interrupted
    from envs.scorecard import scorecard

    try:
        scorecard(
            args.out,
            args.episodes,
            args.seed_start,
            args.workers,
            args.backend,
            args.ray_address,
            progress=not args.no_progress,
            report=lambda line: print(line, file=sys.stderr, flush=True),
        )
    except Interrupted as stop:
        print(
            f"servo scorecard: interrupted; {stop.saved} episodes of the current row are saved "
            f"in {stop.records}; rerun the same command to resume",
            file=sys.stderr,
        )
        return INTERRUPTED
    print((args.out / "scorecard.md").read_text())
    print(f"wrote {args.out / 'scorecard.md'} and {args.out / 'scorecard.png'}")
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
    parser = Parser(
        prog="servo", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = parser.add_subparsers(dest="command", required=True)
    sc = sub.add_parser("scenes", help="list scenes, cameras and props")
    sc.set_defaults(func=_cmd_scenes, parser=sc)

    def conditions_arg(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "--conditions",
            default=None,
            choices=tuple(CONDITIONS),
            help="appearance conditions drawn from the seed: clean (default: as rendered), "
            "paper (shadows, sensor noise, exposure and white-balance drift, motion blur, a "
            "light dimming) or hard; fetch and render only",
        )

    def scene_args(p: argparse.ArgumentParser) -> None:
        p.add_argument("--seed", type=SEED, default=0, help="an integer >= 0")
        p.add_argument("--shadows", action="store_true", help="lights cast shadows (slow)")
        conditions_arg(p)
        p.add_argument(
            "--randomize",
            action="store_true",
            help="randomise prop poses and lighting from the seed",
        )

    r = sub.add_parser("render", help="write one camera's image (PNG, JPEG, ...)")
    r.add_argument("--scene", default="living_room")
    r.add_argument("--camera", default="hand")
    r.add_argument(
        "--out", required=True, type=image_path, help=f"image file: {', '.join(IMAGE_SUFFIXES)}"
    )
    w, h = MAX_IMAGE_SIZE
    r.add_argument("--width", type=WIDTH, default=None, help=f"pixels, 1 to {w}")
    r.add_argument("--height", type=HEIGHT, default=None, help=f"pixels, 1 to {h}")
    r.add_argument(
        "--robot-start",
        type=robot_start,
        default=None,
        metavar="X,Y,YAW",
        help="mobile base pose in the living room [m, m, rad]",
    )
    scene_args(r)
    r.set_defaults(func=_cmd_render, parser=r)

    def run_args(
        p: argparse.ArgumentParser, episodes: int, seed_start: int, seed_help: str, out_help: str
    ) -> None:
        """The options of a resumable run of many episodes (eval, scorecard)."""
        p.add_argument("--episodes", type=COUNT, default=episodes, help="an integer >= 1")
        p.add_argument("--seed-start", type=SEED, default=seed_start, help=seed_help)
        p.add_argument(
            "--workers", type=COUNT, default=max(1, (os.cpu_count() or 1)), help="processes, >= 1"
        )
        p.add_argument("--backend", choices=("local", "ray"), default="local")
        p.add_argument(
            "--ray-address", default=None, help="an existing Ray cluster (with --backend ray)"
        )
        p.add_argument("--out", type=run_folder, required=True, help=out_help)

    def scenario_arg(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "--scenario",
            default=None,
            choices=("stable", "pull", "heavy"),
            help="slip only: a firm grasp (default), a person pulling the object out, or a "
            "heavy object held too weakly",
        )

    def mission_args(p: argparse.ArgumentParser) -> None:
        conditions_arg(p)
        p.add_argument(
            "--target",
            type=target_prop,
            default="rice_package",
            help="the prop to fetch or track: a target prop (servo scenes lists them; the "
            "distractor is refused)",
        )
        p.add_argument(
            "--perception",
            default="vision",
            help="vision (default: the project's modules on rendered pixels), oracle (ground "
            "truth), or MODULE=SOURCE items over detector, tracker, pose_init, model_tracker "
            "(and window_refiner, slip_monitor, human_tracker where the mission has them), "
            "a source being vision, oracle or your factory 'package.module:function' / "
            "'file.py:function'; a bare vision or oracle item sets the unnamed modules "
            "(default oracle), e.g. vision,tracker=examples/csrt_tracker.py:make_tracker",
        )
        p.add_argument(
            "--servo",
            default=None,
            choices=("pbvs", "ibvs"),
            help="fetch only: the alignment law, position-based [004 §5.4.1] (default) or "
            "image-based on model points [004 §5.4.2]",
        )

    d = sub.add_parser("demo", help="one fetch episode with video (hand camera | external view)")
    d.add_argument("--out", type=video_path, default=Path("demo.mp4"), help="an .mp4 file (H.264)")
    d.add_argument("--seed", type=SEED, default=0, help="the seed servo eval ran (>= 0)")
    d.add_argument(
        "--rerun",
        type=rerun_path,
        default=None,
        help="also record the episode for the Rerun viewer into this .rrd file (images, "
        "windows, detections, true and estimated poses, gripper path, phase)",
    )
    d.add_argument(
        "--mission",
        choices=("fetch", "handover", "align_track", "slip"),
        default="fetch",
        help="fetch (default); handover: fetch and hand the object to the person in the room "
        "(the video shows a room view with the tracked joints); align_track or slip on the "
        "pedestal (the video is the tripod camera's)",
    )
    scenario_arg(d)
    mission_args(d)
    d.set_defaults(func=_cmd_demo, parser=d)

    e = sub.add_parser("eval", help="many seeded episodes: records, summary, regression gate")
    e.add_argument(
        "mission",
        help="fetch, handover (fetch, then give it to the person in the room), align_track "
        "(pedestal, moving object) or slip (pedestal, carry and place)",
    )
    scenario_arg(e)
    resumes = "run folder; rerunning the same command resumes it (Ctrl-C keeps what finished)"
    run_args(e, 20, 0, "the first seed, >= 0", resumes)
    e.add_argument(
        "--baseline",
        type=baseline_summary,
        default=None,
        help="an earlier run's summary.json (of the same mission): fail if significantly worse",
    )
    e.add_argument("--no-progress", action="store_true")
    mission_args(e)
    e.set_defaults(func=_cmd_eval, parser=e)

    c = sub.add_parser(
        "scorecard",
        help="fetch success for all-oracle, all-vision and each module alone in vision, "
        "and each module's figures",
    )
    unseen = f"the first seed, >= 0 (default {SCORECARD_SEED_START}: no setting was chosen on it)"
    run_args(c, 100, SCORECARD_SEED_START, unseen, "folder of the rows' runs; rerunning resumes")
    c.add_argument("--no-progress", action="store_true")
    c.set_defaults(func=_cmd_scorecard, parser=c)

    t = sub.add_parser("train", help="render training views and train (cached on disk)")
    t.add_argument(
        "model",
        choices=("recognition", "eigenspace"),
        help="recognition: SVM detectors [004 §3.1]; eigenspace: initial pose [004 §5.2]",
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
        type=COUNT,
        default=None,
        help="processes for recognition training (default: one per core, at most 8; "
        "the models are the same for any number)",
    )
    t.set_defaults(func=_cmd_train, parser=t)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        problem = check_args(args)
    except ServoError as exc:
        problem = str(exc)
    if problem is not None:
        args.parser.error(problem)
    try:
        return int(args.func(args) or 0)
    except ServoError as exc:
        print(f"servo: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"servo {args.command}: interrupted", file=sys.stderr)
        return INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
