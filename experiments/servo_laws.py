"""PBVS against IBVS on a large motion [004 §5.4], [004 Fig. 15], on a kinematic camera.

    python -m experiments.servo_laws --out runs/servo_laws [--rotation-deg 90]

A camera (60° fovy, 320 x 240) looks at a box model (the rice package's 8
corners) and must reach a goal 0.45 m in front of it, centred, from a start
0.8 m away where the object sits --offset-m beside the optical axis, turned
by --rotation-deg about the optical axis and --tilt-deg about the camera's
vertical axis. Each
law integrates its camera twist at 100 Hz with exact model poses (the model
tracker's output without noise): PBVS ([004 eqs. 30–37], ``servo.control.pbvs``,
gain 1.2) and IBVS on the model's points ([004 eqs. 38–39],
``servo.control.ibvs``, gain 1.0) with the Jacobian's depths current,
desired or the mean of both. Both laws are saturated at 0.12 m/s and
0.6 rad/s. Writes to --out:

- summary.md / summary.csv: per law the time to converge (1 mm, 0.5°),
  the camera path length over the straight-line distance, the same for the
  features' image paths (mean over the points), how far the camera moved
  back along its axis, and the largest excursion of a feature outside the
  image [px] (a real camera would lose it, the model-based features survive
  it);
- trajectories.png: image trajectories of the features (left) and the 3-D
  camera trajectories (right), PBVS beside IBVS.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from experiments.common import (
    experiment_parser,
    pyplot,
    report,
    save_figure,
    summary_text,
    write_csv,
)
from servo.control.ibvs import IbvsGains, ibvs_twist, model_features
from servo.control.law import Convergence
from servo.control.pbvs import PbvsGains, pbvs_error, pbvs_twist
from servo.geometry.camera import CameraModel
from servo.geometry.se3 import invert, se3_exp, so3_exp
from servo.objects import object_model

LAWS = ("pbvs", "ibvs-current", "ibvs-desired", "ibvs-mean")
CAMERA = CameraModel.from_fovy(math.radians(60.0), 320, 240)
DT = 0.01


def _pose(t, rotvec) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = so3_exp(np.asarray(rotvec, float))
    T[:3, 3] = t
    return T


def run(
    law: str, rotation_deg: float, tilt_deg: float, offset_m: float, seconds: float = 25.0
) -> dict:
    """Servo a kinematic camera with ``law`` (pbvs, ibvs-current/desired/mean)."""
    points = object_model("rice_package").outline_points()
    T_world_obj = _pose([0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    # goal: object 0.45 m ahead on the axis; start: 0.8 m, turned about the axis
    T_obj_goal = invert(_pose([0.0, 0.0, 0.45], [0.0, 0.0, 0.0]))
    T_world_goal = T_world_obj @ T_obj_goal
    turn = so3_exp([0.0, 0.0, math.radians(rotation_deg)]) @ so3_exp(
        [0.0, math.radians(tilt_deg), 0.0]
    )
    T_start = np.eye(4)
    T_start[:3, :3] = turn
    T_start[:3, 3] = [offset_m, -0.03, 0.8]
    T_world_cam = T_world_obj @ invert(T_start)
    f_goal, z_goal = model_features(invert(T_world_goal) @ T_world_obj, points)
    gains_i = IbvsGains(depth=law.split("-")[1]) if law.startswith("ibvs") else None
    converged = Convergence(1e-3, math.radians(0.5))
    path, image, t_conv = [], [], math.nan
    for k in range(int(seconds / DT)):
        T_cam_obj = invert(T_world_cam) @ T_world_obj
        f, z = model_features(T_cam_obj, points)
        path.append(T_world_cam[:3, 3].copy())
        image.append(CAMERA.project(np.column_stack([f, np.ones(len(f))])))
        e = pbvs_error(T_world_cam, T_world_goal)
        if converged.reached(e):
            t_conv = k * DT
            break
        if gains_i is None:
            twist, _ = pbvs_twist(T_world_cam, T_world_goal, PbvsGains())
        else:
            twist, _ = ibvs_twist(f, z, f_goal, z_goal, gains_i)
        T_world_cam = T_world_cam @ se3_exp(twist * DT)
    path, image = np.array(path), np.array(image)
    straight = float(np.linalg.norm(path[-1] - path[0]))
    length = float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))
    axis0 = (T_world_obj[:3, 3] - path[0]) / np.linalg.norm(T_world_obj[:3, 3] - path[0])
    retreat = float(max(0.0, -np.min((path - path[0]) @ axis0)))
    u, v = image[..., 0], image[..., 1]
    outside = np.maximum.reduce(
        [np.zeros_like(u), -u, u - CAMERA.width, -v, v - CAMERA.height]
    ).max()
    img_length = np.linalg.norm(np.diff(image, axis=0), axis=2).sum(axis=0)
    img_straight = np.linalg.norm(image[-1] - image[0], axis=1)
    return {
        "law": law,
        "converged_s": round(t_conv, 2),
        "path_over_straight": round(length / max(straight, 1e-9), 3),
        "image_path_over_straight": round(
            float(np.mean(img_length / np.maximum(img_straight, 1e-9))), 3
        ),
        "retreat_mm": round(1000 * retreat, 1),
        "max_feature_outside_px": round(float(outside), 1),
        "_path": path,
        "_image": image,
        "_goal_px": CAMERA.project(np.column_stack([f_goal, np.ones(len(f_goal))])),
    }


def plot(results: list[dict], out: Path) -> None:
    plt = pyplot()

    shown = [r for r in results if r["law"] in ("pbvs", "ibvs-mean", "ibvs-current")]
    fig = plt.figure(figsize=(4.2 * len(shown), 7.5))
    for i, r in enumerate(shown):
        ax = fig.add_subplot(2, len(shown), i + 1)
        for p in range(r["_image"].shape[1]):
            ax.plot(r["_image"][:, p, 0], r["_image"][:, p, 1], lw=1)
        ax.plot(*r["_image"][0].T, "ko", ms=3, label="start")
        ax.plot(*r["_goal_px"].T, "r+", ms=8, label="goal")
        ax.add_patch(plt.Rectangle((0, 0), CAMERA.width, CAMERA.height, fill=False, ls="--"))
        ax.set_xlim(-80, CAMERA.width + 80)
        ax.set_ylim(CAMERA.height + 80, -80)
        ax.set_aspect("equal")
        ax.set_title(f"{r['law']}: image trajectories")
        if i == 0:
            ax.legend(fontsize=7)
        ax3 = fig.add_subplot(2, len(shown), len(shown) + i + 1, projection="3d")
        path = r["_path"]
        ax3.plot(path[:, 0], path[:, 1], path[:, 2])
        ax3.plot(*path[0], "ko")
        ax3.plot(*path[-1], "r+")
        ax3.plot(0, 0, 0, "gs")
        ax3.set_title(f"{r['law']}: camera path [m]")
    save_figure(fig, out / "trajectories.png", dpi=110)


def main() -> None:
    ap = experiment_parser(
        "servo_laws", __doc__, "PBVS and IBVS (current depths) only",
        seed_help="unused: the servoing is deterministic (exact poses, no noise)",
    )  # fmt: skip
    ap.add_argument("--rotation-deg", type=float, default=90.0, help="about the optical axis")
    ap.add_argument(
        "--tilt-deg", type=float, default=40.0, help="the object turned about the camera's y too"
    )
    ap.add_argument(
        "--offset-m", type=float, default=0.2, help="the object's start beside the optical axis"
    )
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    laws = ("pbvs", "ibvs-current") if args.quick else LAWS
    results = [run(law, args.rotation_deg, args.tilt_deg, args.offset_m) for law in laws]
    keys = [k for k in results[0] if not k.startswith("_")]
    write_csv(args.out / "summary.csv", [{k: r[k] for k in keys} for r in results])
    title = (
        f"PBVS and IBVS: {args.rotation_deg:.0f}° about the optical axis, "
        f"{args.tilt_deg:.0f}° about the vertical, {args.offset_m} m off the axis, approach "
        "0.8 -> 0.45 m"
    )
    report(args.out, "summary.md", summary_text(title, results, keys=keys))
    plot(results, args.out)


if __name__ == "__main__":
    main()
