"""Training data rendered by the simulator, and the trained models cached on disk.

``load_or_train_eigenspace(prop)`` returns the prop's eigenspace pose model
(servo.pose.eigenspace), rendering its training views and fitting it when
no valid cache file exists. Cache files live in ``$SERVO_CACHE`` (default
``~/.cache/servo-testbed``), named by kind, prop, grid and a key hashing the
configuration, the prop's model files (MJCF, mesh, texture) and the format
version: a changed model or configuration gives a new key, and the stale
file is removed. A file that cannot be read or whose stored key differs is
reported and rebuilt. Files are written atomically (concurrent evaluation
workers may train the same prop at once).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import time
import zipfile
from collections.abc import Callable
from importlib import resources
from pathlib import Path

import numpy as np

from envs.assets import prop_catalog
from servo.errors import ConfigError, ModelError
from servo.pose.eigenspace import EigenspaceConfig, EigenspacePoseModel

FORMAT_VERSION = 1


def default_workers() -> int:
    """Processes for training: the cores this process may run on, at most 8."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return max(1, min(8, cores or 1))


def cache_dir() -> Path:
    """Where trained models are kept ($SERVO_CACHE, else ~/.cache/servo-testbed)."""
    root = os.environ.get("SERVO_CACHE") or Path.home() / ".cache" / "servo-testbed"
    return Path(root)


def model_files_digest(prop: str) -> str:
    """SHA-256 over the prop's MJCF, mesh and texture files."""
    catalog = prop_catalog()
    if prop not in catalog:
        raise ModelError(f"unknown prop '{prop}'; props: {', '.join(catalog)}")
    folder = resources.files("models_mjcf").joinpath(f"props/{prop}")
    h = hashlib.sha256()
    for entry in sorted(folder.iterdir(), key=lambda e: e.name):
        if entry.name.endswith((".xml", ".obj", ".png")):
            h.update(entry.name.encode())
            h.update(entry.read_bytes())
    return h.hexdigest()


def cache_key(kind: str, prop: str, settings: dict) -> str:
    text = json.dumps(
        {"kind": kind, "prop": prop, "settings": settings, "version": FORMAT_VERSION},
        sort_keys=True,
    )
    return hashlib.sha256((text + model_files_digest(prop)).encode()).hexdigest()


def _read(path: Path, key: str) -> dict | None:
    """The arrays of a cache file, or None (with the reason) when unusable."""
    try:
        with np.load(path, allow_pickle=False) as f:
            arrays = {k: f[k] for k in f.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        return {"_error": f"unreadable ({type(exc).__name__}: {exc})"}
    if str(arrays.get("key", "")) != key:
        return {"_error": "its key does not match (stale)"}
    return arrays


def _write(path: Path, arrays: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp.npz")
    np.savez(tmp, **arrays)
    os.replace(tmp, path)


def load_or_train_eigenspace(
    prop: str,
    grid: str = "dense",
    config: EigenspaceConfig | None = None,
    rebuild: bool = False,
    log: Callable[[str], None] = print,
    progress: bool = False,
) -> EigenspacePoseModel:
    """The eigenspace pose model of ``prop`` from the cache, trained when needed."""
    from envs.tasks.views import grid_spec, grid_views

    config = config or EigenspaceConfig()
    # the grid's views themselves, so that a changed grid is trained again
    settings = {"grid": grid, "views": grid_spec(grid), "config": dataclasses.asdict(config)}
    key = cache_key("eigenspace", prop, settings)
    folder = cache_dir()
    path = folder / f"eigenspace-{prop}-{grid}-{key[:16]}.npz"
    if path.exists() and not rebuild:
        arrays = _read(path, key)
        if "_error" not in arrays:
            return EigenspacePoseModel.from_arrays(arrays, config)
        log(f"eigenspace cache {path} is {arrays['_error']}: rebuilding")
    for old in folder.glob(f"eigenspace-{prop}-{grid}-*.npz"):
        if old != path:
            log(f"removing stale eigenspace cache {old.name}")
            old.unlink(missing_ok=True)
    t0 = time.perf_counter()
    views = grid_views(prop, grid, progress=progress)
    t_render = time.perf_counter() - t0
    model = EigenspacePoseModel(config).fit(
        views.images, views.T_cam_obj, views.windows, views.camera
    )
    _write(path, {**model.to_arrays(), "key": np.array(key)})
    log(
        f"eigenspace {prop} ({grid}, {len(views.images)} views): rendered in {t_render:.1f} s, "
        f"trained in {model.train_seconds:.2f} s -> {path}"
    )
    return model


@dataclasses.dataclass(frozen=True)
class RecognitionTraining:
    """What the recognition classifiers are trained on: ``scenes`` rendered scenes
    (envs.tasks.recognition, seed ``seed``) at ``distance_m`` [m]."""

    scenes: int = 600
    seed: int = 1
    distance_m: tuple[float, float] = (0.4, 3.0)


def _recognition_settings(data: RecognitionTraining, config, training) -> dict:
    # Every prop appears in every classifier's training scenes (as a negative
    # at least): the key covers all the props' model files.
    scene_digest = hashlib.sha256(
        "".join(model_files_digest(p) for p in sorted(prop_catalog())).encode()
    ).hexdigest()
    from servo.recognition import features

    return {
        "data": dataclasses.asdict(data),
        "config": dataclasses.asdict(config),
        "training": dataclasses.asdict(training),
        "scenes": scene_digest,
        # the feature layout is code, not configuration: a change must not
        # reuse classifiers trained on the old one
        "features": [features.N_ORIENTATIONS, features.N_HUES, features.N_CHANNELS],
    }


def load_or_train_recognition(
    props: list[str] | None = None,
    config=None,
    training=None,
    data: RecognitionTraining | None = None,
    rebuild: bool = False,
    log: Callable[[str], None] = print,
    workers: int = 1,
    progress: bool = False,
) -> dict:
    """Each prop's recognition template (servo.recognition) from the cache, the
    missing ones trained together on one set of rendered scenes (``workers``
    processes share the training's images; the result does not depend on it)."""
    from servo.recognition import PropTemplate, RecognitionConfig, TrainingConfig

    if workers < 1:
        raise ConfigError(f"recognition training: workers must be >= 1, got {workers}")
    names = list(props or prop_catalog())
    config = config or RecognitionConfig()
    training = training or TrainingConfig()
    data = data or RecognitionTraining()
    settings = _recognition_settings(data, config, training)
    folder = cache_dir()
    out, paths, keys = {}, {}, {}
    for prop in names:
        keys[prop] = key = cache_key("recognition", prop, settings)
        paths[prop] = path = folder / f"recognition-{prop}-{key[:16]}.npz"
        if path.exists() and not rebuild:
            arrays = _read(path, key)
            if "_error" not in arrays:
                try:
                    out[prop] = PropTemplate.from_arrays(arrays)
                    continue
                except (KeyError, ValueError, ModelError) as exc:
                    arrays = {"_error": f"malformed ({exc})"}
            log(f"recognition cache {path} is {arrays['_error']}: rebuilding")
    missing = [p for p in names if p not in out]
    if not missing:
        return out
    for prop in missing:
        for old in folder.glob(f"recognition-{prop}-*.npz"):
            if old != paths[prop]:
                log(f"removing stale recognition cache {old.name}")
                old.unlink(missing_ok=True)
    from envs.tasks.recognition import render_recognition_scenes
    from servo.recognition import train_templates

    t0 = time.perf_counter()
    scenes = render_recognition_scenes(data.scenes, data.seed, data.distance_m, progress=progress)
    t_render = time.perf_counter() - t0
    trained = train_templates(
        scenes.images,
        scenes.boxes,
        scenes.visible,
        missing,
        config,
        training,
        log=log,
        workers=workers,
    )
    for prop, template in trained.items():
        _write(paths[prop], {**template.to_arrays(), "key": np.array(keys[prop])})
        log(
            f"recognition {prop}: {data.scenes} scenes rendered in {t_render:.1f} s (shared), "
            f"trained in {template.train_seconds:.1f} s ({workers} worker"
            f"{'s' if workers > 1 else ''}) -> {paths[prop]}"
        )
    out.update(trained)
    return out


def prepare_vision(
    target: str,
    modules,
    log: Callable[[str], None] = print,
    progress: bool = True,
    workers: int | None = None,
) -> float:
    """Load, or train once and cache, the models the vision ``modules`` will ask for in
    a mission on ``target`` (the recognition templates for ``detector``, the mission
    grid's eigenspace model for ``pose_init``), ahead of the episodes, so that no
    episode's wall time includes training. Returns the wall time spent [s]."""
    t0 = time.perf_counter()
    modules = set(modules)
    if "detector" in modules:
        load_or_train_recognition(log=log, progress=progress, workers=workers or default_workers())
    if "pose_init" in modules:
        load_or_train_eigenspace(target, "mission", log=log, progress=progress)
    return time.perf_counter() - t0
