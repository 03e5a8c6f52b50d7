"""The valid-pose SVM of [002 §6.2] on the real motion clips: its [002 Tables 1–2].

    python -m experiments.valid_pose_svm --out runs/valid_pose_svm
        [--fps 20] [--negatives 6000] [--negative-hinges joint-ranges|full-turn]
        [--mocap DIR]

Positives: every pose of every clip in the motion library (CMU ASF/AMC,
through envs.motion at --fps frames per second); negatives: poses with
every hinge uniform in its joint range (or, --negative-hinges full-turn,
over [-pi, pi]) and the root turned at random
(servo.human.pose_prior.random_poses, negative_ranges). Features: the torso's orientation
to the world (heading removed) and the relative orientations of head, upper
arms and forearms (pose_features). Leave-one-clip-out, as the paper: train
on all clips but one (and 80 % of the negatives), then count the left-out
clip's poses called invalid (its error) and the held-out negatives called
valid; "error" is the misclassification rate over both, averaged over the
folds. [002 Table 1]: against the error cost C at sigma = 1 rad; [002 Table 2]: against
the kernel width sigma at C = 100. Also the support-vector count of the
SVM trained on everything.

Writes summary.md, svm.csv, svm.png.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from experiments.common import (
    experiment_parser,
    markdown_table,
    pyplot,
    report,
    required_data,
    save_figure,
    write_csv,
)

C_VALUES = (1.0, 10.0, 100.0, 1000.0)
SIGMA_VALUES = (0.25, 0.5, 1.0, 2.0, 4.0)


def evaluate(
    features: dict, negatives: np.ndarray, C: float, sigma: float, rng, in_range: np.ndarray
) -> dict:
    """Leave-one-clip-out errors of one (C, sigma), and the full model's support vectors;
    in_range: features of random poses within the joint ranges (a body can take them: how
    many the SVM calls valid says how tight it is when the negatives are drawn wider)."""
    from servo.human.constrained.pose_prior import ValidPoseSvm

    order = rng.permutation(len(negatives))
    cut = int(0.8 * len(negatives))
    neg_train, neg_test = negatives[order[:cut]], negatives[order[cut:]]
    missed, accepted, errors, body = [], [], [], []
    for name in features:
        train = np.vstack([f for n, f in features.items() if n != name])
        svm = ValidPoseSvm(C=C, sigma=sigma).fit(train, neg_train)
        miss = float(np.mean(svm.decision(features[name]) < 0))
        false = float(np.mean(svm.decision(neg_test) >= 0))
        body.append(float(np.mean(svm.decision(in_range) >= 0)))
        n_pos, n_neg = len(features[name]), len(neg_test)
        missed.append(miss)
        accepted.append(false)
        errors.append((miss * n_pos + false * n_neg) / (n_pos + n_neg))
    t = time.perf_counter()
    full = ValidPoseSvm(C=C, sigma=sigma).fit(np.vstack(list(features.values())), negatives)
    return {
        "C": C,
        "sigma_rad": sigma,
        "error": round(float(np.mean(errors)), 5),
        "left_out_clip_called_invalid": round(float(np.mean(missed)), 4),
        "worst_clip": list(features)[int(np.argmax(missed))],
        "worst_clip_called_invalid": round(float(np.max(missed)), 3),
        "negatives_called_valid": round(float(np.mean(accepted)), 4),
        "joint_range_poses_called_valid": round(float(np.mean(body)), 4),
        "support_vectors": full.n_support,
        "train_s": round(time.perf_counter() - t, 2),
    }


def main() -> None:
    from servo.human.constrained.pose_prior import NEGATIVE_HINGES

    ap = experiment_parser(
        "valid_pose_svm", __doc__, "2 fps, 500 negatives, C = 100 and sigma = 1 rad only",
        seed_help="the random negatives and their split",
    )  # fmt: skip
    ap.add_argument("--fps", type=float, default=20.0)
    ap.add_argument("--negatives", type=int, default=6000)
    ap.add_argument(
        "--negative-hinges", choices=NEGATIVE_HINGES, default="joint-ranges",
        help="the random negatives' hinges: uniform in the joint ranges, or over a full turn",
    )  # fmt: skip
    ap.add_argument("--mocap", type=Path, default=None, help="motion clips (default: cmu_mocap)")
    args = ap.parse_args()
    c_values, sigma_values = C_VALUES, SIGMA_VALUES
    if args.quick:
        args.fps, args.negatives, c_values, sigma_values = 2.0, 500, (100.0,), (1.0,)
    mocap = required_data(args.mocap, "cmu_mocap")
    clips = sorted(mocap.glob("*.amc"))
    if not clips:
        raise SystemExit(f"no motion clips (.amc) in {mocap}")
    from envs.capture import CaptureStudio
    from envs.motion import load_clip
    from servo.human.constrained.pose_prior import negative_ranges, pose_features, random_poses

    studio = CaptureStudio()
    model = studio.body_model()
    joint_ranges = np.array([studio.model.joint(n).range for n in model.joint_names])
    ranges = negative_ranges(joint_ranges, args.negative_hinges)
    features = {}
    for path in clips:
        q = load_clip(path, studio.physics, fps=args.fps).qpos
        features[path.stem] = pose_features(model, q)
    studio.close()
    rng = np.random.default_rng(args.seed)
    negatives = pose_features(model, random_poses(model, ranges, args.negatives, rng))
    in_range = pose_features(model, random_poses(model, joint_ranges, 2000, rng))
    args.out.mkdir(parents=True, exist_ok=True)
    table1 = [evaluate(features, negatives, C, 1.0, np.random.default_rng(args.seed), in_range)
              for C in c_values]  # fmt: skip
    table2 = [evaluate(features, negatives, 100.0, s, np.random.default_rng(args.seed), in_range)
              for s in sigma_values]  # fmt: skip
    rows = [{"table": 1, **r} for r in table1] + [{"table": 2, **r} for r in table2]
    write_csv(args.out / "svm.csv", rows)
    keys = [k for k in rows[0] if k != "table"]
    n_pos = sum(len(f) for f in features.values())

    def table(rs):
        return markdown_table(rs, keys)

    md = [
        "# Valid-pose SVM ([002 §6.2]), leave one clip out",
        "",
        f"{n_pos} poses from {len(features)} clips at {args.fps:g} fps, {args.negatives} random "
        f"negatives (hinges over {args.negative_hinges}); 18 features (torso to world, head, "
        "upper arms, forearms); joint_range_poses_called_valid: of 2 000 random poses within "
        "the joint ranges",
        "",
        "## Table 1: against the error cost C (sigma = 1 rad)",
        "",
        *table(table1),
        "",
        "## Table 2: against the kernel width sigma (C = 100)",
        "",
        *table(table2),
        "",
    ]
    report(args.out, "summary.md", "\n".join(md))
    plot(table1, table2, args.out)


def plot(table1, table2, out: Path) -> None:
    plt = pyplot()

    fig, axes = plt.subplots(1, 2, figsize=(8, 3.2))
    panels = (
        (axes[0], table1, "C", "error cost C (sigma = 1 rad)"),
        (axes[1], table2, "sigma_rad", "kernel width sigma [rad] (C = 100)"),
    )
    for ax, rows, key, label in panels:
        x = [r[key] for r in rows]
        ax.semilogx(x, [100 * r["error"] for r in rows], "o-", label="error [%]")
        ax.set_xlabel(label)
        ax.set_ylabel("leave-one-clip-out error [%]")
        twin = ax.twinx()
        twin.semilogx(x, [r["support_vectors"] for r in rows], "s--", color="tab:orange")
        twin.set_ylabel("support vectors", color="tab:orange")
    save_figure(fig, out / "svm.png", dpi=110)


if __name__ == "__main__":
    main()
