"""Training the per-prop SVM templates from images with ground-truth boxes [004 §3.1].

For each prop: positives are the windows that frame its well-visible views
(at the pyramid level and cell nearest to the true box); negatives are
random windows away from it, the windows framing every other prop (the
classifier must tell them apart, not only find "an object"), and, after a
first fit, the highest-scoring false windows of every training image (hard
negatives, mined in ``mining_rounds`` passes, as Dalal and Triggs). A linear
SVM (LinearSVC's problem, solved by Newton's method: linear_svm.py) separates
them; a ridge regression from the
window's features to the true box's offset and size, fitted on windows
jittered by one level and one cell around each positive, corrects the
detector's box. All props are trained together: the pyramid of each
training image is computed once per pass and serves every classifier. The
images of a pass can be shared out to worker processes, the props' fits to
threads, without changing the result.
"""

from __future__ import annotations

import multiprocessing
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from dataclasses import dataclass

import cv2
import numpy as np
from threadpoolctl import threadpool_limits

from servo.errors import ConfigError
from servo.recognition.detector import SvmDetector
from servo.recognition.features import PyramidLevel
from servo.recognition.linear_svm import balanced_costs, fit_linear_svm
from servo.recognition.scoring import iou
from servo.recognition.templates import (
    KernelSvm,
    PropTemplate,
    RecognitionConfig,
    template_shape,
    window_box,
    window_features,
)


@dataclass(frozen=True)
class TrainingConfig:
    """How the classifiers are fitted.

    Attributes:
        min_visible: visible share of a view to be a positive.
        ignore_visible: windows overlapping a view at least this visible are
            never negatives of that prop (partly hidden views are ignored).
        negatives_per_image: random negatives per image and prop.
        seed_share: share of the images the first fit (the one that mines)
            is made on.
        mining_rounds: passes of hard-negative mining; the first goes over
            all images, each later one over every ``remine_every``-th (the
            first pass's hard negatives teach the fit most of what the images
            hold: on the tuning scenes half the images gave the F1 of all);
            hard_per_image: per image, prop and pass.
        svm_c: the linear SVM's C (as LinearSVC's, class weights balanced).
        verifier, verifier_c: fit the RBF-kernel SVM that re-scores the linear
            SVM's proposals, and its C (gamma: scikit-learn's "scale");
            verifier_dims: principal components of the window features it sees.
        ridge_alpha: box regression regularisation.
    """

    min_visible: float = 0.7
    ignore_visible: float = 0.2
    negatives_per_image: int = 8
    seed_share: float = 0.2
    mining_rounds: int = 2
    remine_every: int = 2
    hard_per_image: int = 10
    svm_c: float = 0.05
    ridge_alpha: float = 10.0
    verifier: bool = True
    verifier_c: float = 2.0
    verifier_dims: int = 96


def locate(
    levels: list[PyramidLevel], config: RecognitionConfig, width_cells: int, box
) -> tuple[int, int, int]:
    """(level, row, col) of the window whose object box best frames ``box`` [px]."""
    sizes = np.array([lv.cell_px * config.height_cells for lv in levels])
    k = int(np.argmin(np.abs(np.log(sizes / max(box[3], 1e-6)))))
    cell = levels[k].cell_px
    rows, cols = template_shape(config, width_cells)
    row = int(round(box[1] / cell - config.margin_cells)) + config.border_cells
    col = int(round((box[0] + box[2] / 2) / cell - cols / 2)) + config.border_cells
    return k, row, col


def box_offsets(window, truth) -> np.ndarray:
    """Regression target (du, dv, log dw, log dh) from a window's object box to the truth."""
    u, v, w, h = window
    U, V, W, H = truth
    return np.array(
        [(U + W / 2 - u - w / 2) / h, (V + H / 2 - v - h / 2) / h, np.log(W / w), np.log(H / h)]
    )


class _Samples:
    def __init__(self) -> None:
        self.pos: list[np.ndarray] = []
        self.neg: list[np.ndarray] = []
        self.verify_pos: list[np.ndarray] = []  # windows framing the prop (IoU >= 0.6)
        self.verify_neg: list[np.ndarray] = []  # other props' windows and proposals that miss
        self.reg_x: list[np.ndarray] = []
        self.reg_y: list[np.ndarray] = []
        self.hard = 0  # hard negatives among ``neg``

    def extend(self, other: _Samples) -> None:
        for name in ("pos", "neg", "verify_pos", "verify_neg", "reg_x", "reg_y"):
            getattr(self, name).extend(getattr(other, name))
        self.hard += other.hard


def _fit_svm(
    samples: _Samples, config: TrainingConfig, start: tuple[np.ndarray, float] | None = None
) -> tuple[np.ndarray, float]:
    """The linear SVM (LinearSVC's problem, class weights balanced), from ``start``."""
    x = np.vstack(samples.pos + samples.neg)
    y = np.r_[np.ones(len(samples.pos)), -np.ones(len(samples.neg))]
    return fit_linear_svm(x, y, balanced_costs(y, config.svm_c), start)


def _fit_kernel_svm(samples: _Samples, config: TrainingConfig) -> KernelSvm:
    from sklearn.decomposition import PCA
    from sklearn.svm import SVC

    x = np.vstack(samples.verify_pos + samples.verify_neg)
    y = np.r_[np.ones(len(samples.verify_pos)), -np.ones(len(samples.verify_neg))]
    # exact principal axes from the covariance (D is ~1 000: faster than a
    # randomized SVD of the ~15 000 samples, and not an approximation)
    pca = PCA(n_components=min(config.verifier_dims, *x.shape), svd_solver="covariance_eigh")
    pca.fit(x)
    svc = SVC(kernel="rbf", C=config.verifier_c, gamma="scale", class_weight="balanced")
    svc.fit(pca.transform(x), y)
    return KernelSvm(
        pca.mean_.astype(np.float32),
        pca.components_.astype(np.float32),
        svc.support_vectors_.astype(np.float32),
        svc.dual_coef_[0].astype(np.float32),
        float(svc.intercept_[0]),
        float(svc._gamma),
    )


def train_templates(
    images: np.ndarray,
    boxes: list[dict],
    visible: list[dict],
    labels: list[str],
    config: RecognitionConfig | None = None,
    training: TrainingConfig | None = None,
    seed: int = 0,
    log: Callable[[str], None] | None = None,
    workers: int = 1,
) -> dict[str, PropTemplate]:
    """Fit one PropTemplate per label from images (N, H, W, 3) uint8 and, per image,
    label -> box (u0, v0, w, h) [px] and label -> visible share.

    ``workers`` > 1 processes share the images of each pass (features, the
    current fit's best windows) and threads share the props' fits; the
    templates are the same as with one (the random negatives are drawn in
    the main process, in the images' order, and every sample is gathered
    in that order). The workers are started by multiprocessing's fork
    server (spawn where there is none), so a script calling this with
    workers > 1 must guard its entry point (``if __name__ == "__main__":``).
    """
    from sklearn.linear_model import Ridge

    config = config or RecognitionConfig()
    training = training or TrainingConfig()
    images = np.asarray(images)
    if not (len(images) == len(boxes) == len(visible)) or len(images) == 0:
        raise ConfigError(
            f"train_templates: need as many box and visibility dicts as images, got "
            f"{len(images)}, {len(boxes)}, {len(visible)}"
        )
    if images.ndim != 4 or images.shape[3] != 3:
        raise ConfigError(f"train_templates: images must be (N, H, W, 3), got {images.shape}")
    if workers < 1:
        raise ConfigError(f"train_templates: workers must be >= 1, got {workers}")
    if training.remine_every < 1:
        raise ConfigError(
            f"train_templates: remine_every must be >= 1, got {training.remine_every}"
        )
    t0 = time.perf_counter()
    rng = np.random.default_rng([seed, 0x5F])
    widths = {}
    for label in labels:
        aspects = [
            b[2] / b[3]
            for bs, vs in zip(boxes, visible, strict=True)
            for name, b in bs.items()
            if name == label and vs[name] >= training.min_visible
        ]
        if len(aspects) < 5:
            raise ConfigError(
                f"train_templates: only {len(aspects)} well-visible views of '{label}'; "
                "render more training scenes"
            )
        widths[label] = max(2, int(round(config.height_cells * float(np.median(aspects)))))
    detector = SvmDetector(config=config)
    level_shapes = [lv.features.shape[:2] for lv in detector.pyramid(images[0])]
    job = _Job(images, boxes, visible, labels, widths, config, training)
    samples = {label: _Samples() for label in labels}

    def gather(results) -> int:
        added = 0
        for per_label in results:  # in the images' order
            for label, part in per_label.items():
                samples[label].extend(part)
                added += part.hard
        return added

    def fit(models: dict, pool) -> dict:
        # each refit starts from the fit before (the same minimum, fewer steps)
        def refit(label: str) -> tuple[np.ndarray, float]:
            before = models.get(label)
            start = None if before is None else (before.weights.reshape(-1), before.bias)
            return _fit_svm(samples[label], training, start)

        fits = pool.map(refit, labels)
        for label, (w, b) in zip(labels, fits, strict=True):
            shape = template_shape(config, widths[label])
            models[label] = PropTemplate(
                label, widths[label], w.reshape(*shape, -1), b, np.zeros((4, w.size)), np.zeros(4)
            )
        return models

    def draws(indices) -> list[dict]:
        return [
            {
                label: _random_windows(level_shapes, job.shape(label), rng, training)
                for label in labels
            }
            for _ in indices
        ]

    # A first fit on a share of the images; then one pass over all of them
    # collects the rest and mines each image's hard negatives with it, and
    # each further pass mines every remine_every-th image with the fit before
    # (one feature pyramid per image and pass: the pyramid and the scoring of
    # its windows dominate).
    n_seed = max(1, int(round(training.seed_share * len(images))))
    # BLAS on one thread: the threads fitting several props at once share the
    # cores (two threads each running multi-threaded BLAS fit 1.5 times
    # slower), and the fits' rounding does not depend on the worker count
    with (
        threadpool_limits(1),
        _Pool(job, workers) as images_pool,
        ThreadPoolExecutor(workers) as props_pool,
    ):
        seed_images = range(n_seed)
        gather(images_pool.map(seed_images, draws(seed_images), None))
        models = fit({}, props_pool)
        for round_ in range(training.mining_rounds):
            todo = range(0, len(images), 1 if round_ == 0 else training.remine_every)
            fresh = range(n_seed, len(images)) if round_ == 0 else range(0)
            negs = ([None] * n_seed + draws(fresh)) if round_ == 0 else [None] * len(todo)
            added = gather(images_pool.map(todo, negs, models))
            models = fit(models, props_pool)
            if log:
                log(f"recognition: mining round {round_ + 1} added {added} hard negatives")

        def finish(label: str) -> None:
            s = samples[label]
            if training.verifier:
                models[label].verifier = _fit_kernel_svm(s, training)
            ridge = Ridge(alpha=training.ridge_alpha).fit(np.vstack(s.reg_x), np.vstack(s.reg_y))
            models[label].box_coef = ridge.coef_.astype(np.float32)
            models[label].box_intercept = ridge.intercept_.astype(np.float32)

        list(props_pool.map(finish, labels))
    seconds = (time.perf_counter() - t0) / len(labels)
    for m in models.values():
        m.train_seconds = seconds
    return models


@dataclass(frozen=True)
class _Job:
    """What every image of the training needs (held by each worker process)."""

    images: np.ndarray
    boxes: list[dict]
    visible: list[dict]
    labels: list[str]
    widths: dict[str, int]
    config: RecognitionConfig
    training: TrainingConfig

    def shape(self, label: str) -> tuple[int, int]:
        return template_shape(self.config, self.widths[label])


_JOB: _Job | None = None  # the job of this worker process (set by _start_worker)


def _start_worker(job: _Job) -> None:
    global _JOB
    _JOB = job
    threadpool_limits(1)  # the processes share the cores, not each BLAS call
    cv2.setNumThreads(1)


def _image_samples(job: _Job, i: int, negatives: dict | None, models: dict | None) -> dict:
    """Label -> the samples of image i: collected (with the random windows of
    ``negatives``) when given, and the hard negatives of ``models`` when given."""
    detector = SvmDetector(config=job.config)
    levels = detector.pyramid(job.images[i])
    out = {label: _Samples() for label in job.labels}
    if negatives is not None:
        for label in job.labels:
            _collect(
                levels,
                job.boxes[i],
                job.visible[i],
                label,
                job.widths[label],
                job.config,
                job.training,
                negatives[label],
                out[label],
            )
    if models is not None:
        templates = [models[label] for label in job.labels]
        props = detector.proposals_many(levels, templates, job.training.hard_per_image)
        for label in job.labels:
            truth, seen = job.boxes[i], job.visible[i]
            hard = _hard_negatives(
                detector, levels, models[label], props[label], truth, seen, job.training
            )
            out[label].neg.extend(hard)
            out[label].verify_neg.extend(hard)
            out[label].hard += len(hard)
    return out


def _worker_image(task) -> dict:
    return _image_samples(_JOB, *task)


class _Pool:
    """The images of a pass, processed in this process (workers = 1) or shared out
    to worker processes; results come back in the images' order."""

    def __init__(self, job: _Job, workers: int) -> None:
        self.job, self.workers, self.executor = job, workers, None

    def __enter__(self) -> _Pool:
        if self.workers > 1:
            # not "fork": a process with threads (BLAS, a renderer, ray) may be
            # forked while one holds a lock, and the worker then waits forever
            # (a CI run hung so); the fork server's workers start clean
            methods = multiprocessing.get_all_start_methods()
            context = multiprocessing.get_context(
                "forkserver" if "forkserver" in methods else "spawn"
            )
            self.executor = ProcessPoolExecutor(
                self.workers, mp_context=context, initializer=_start_worker, initargs=(self.job,)
            )
        return self

    def __exit__(self, *exc) -> None:
        if self.executor is not None:
            self.executor.shutdown()

    def map(self, indices, negatives: list, models: dict | None):
        tasks = [(i, n, models) for i, n in zip(indices, negatives, strict=True)]
        if self.executor is None:
            return (_image_samples(self.job, *t) for t in tasks)
        chunk = max(1, len(tasks) // (4 * self.workers))
        return self.executor.map(_worker_image, tasks, chunksize=chunk)


def _random_windows(level_shapes, shape, rng, training) -> list[tuple[int, int, int]]:
    """``training.negatives_per_image`` random windows (level, row, col) of a window
    ``shape`` (rows, cols) [cells] over levels of ``level_shapes``; levels too small
    for the window draw nothing."""
    out = []
    for _ in range(training.negatives_per_image):
        k = int(rng.integers(len(level_shapes)))
        fh, fw = level_shapes[k]
        if fh < shape[0] or fw < shape[1]:
            continue
        out.append((k, int(rng.integers(fh - shape[0] + 1)), int(rng.integers(fw - shape[1] + 1))))
    return out


def _collect(levels, boxes, visible, label, width, config, training, windows, out) -> None:
    """Positives, box-regression samples and first negatives of one image for ``label``;
    ``windows``: the random negatives' (level, row, col) (_random_windows)."""
    shape = template_shape(config, width)
    truth = boxes.get(label)
    lo, hi = config.min_object_px, config.max_object_px
    if truth is not None and visible[label] >= training.min_visible and lo <= truth[3] <= hi:
        k0, r0, c0 = locate(levels, config, width, truth)
        for dk in (-1, 0, 1):
            k = k0 + dk
            if not 0 <= k < len(levels):
                continue
            scale = levels[k0].cell_px / levels[k].cell_px
            for dr in (-1, 0, 1):
                for dc in (-1, 0, 1):
                    r, c = int(round(r0 * scale)) + dr, int(round(c0 * scale)) + dc
                    f = window_features(levels[k], r, c, shape)
                    if f is None:
                        continue
                    box = window_box(config, width, levels[k].cell_px, r, c)
                    out.reg_x.append(f)
                    out.reg_y.append(box_offsets(box, truth))
                    if dk == dr == dc == 0:
                        out.pos.append(f)
                    if abs(dr) + abs(dc) <= 1 and iou(box, truth) >= 0.6:
                        out.verify_pos.append(f)
    keep_out = truth if truth is not None and visible[label] >= training.ignore_visible else None
    for other, box in boxes.items():
        if other == label or visible[other] < training.min_visible:
            continue
        k, r, c = locate(levels, config, width, box)
        f = window_features(levels[k], r, c, shape)
        wb = window_box(config, width, levels[k].cell_px, r, c)
        if f is not None and (keep_out is None or iou(wb, keep_out) < 0.3):
            out.neg.append(f)
            out.verify_neg.append(f)
    for k, r, c in windows:
        wb = window_box(config, width, levels[k].cell_px, r, c)
        if keep_out is not None and iou(wb, keep_out) >= 0.3:
            continue
        out.neg.append(window_features(levels[k], r, c, shape))


def _hard_negatives(detector, levels, template, props, boxes, visible, training) -> list:
    """The linear SVM's best windows (``props``) in an image that are not the prop."""
    truth = boxes.get(template.label)
    keep_out = (
        truth if truth is not None and visible[template.label] >= training.ignore_visible else None
    )
    out = []
    for _score, k, r, c in props:
        wb = window_box(detector.config, template.width_cells, levels[k].cell_px, r, c)
        if keep_out is None or iou(wb, keep_out) < 0.3:
            out.append(window_features(levels[k], r, c, template.shape))
    return out
