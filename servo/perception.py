"""The perception a mission runs on: its modules, the tuned vision defaults, plug-ins.

A mission sees the world through four modules, each behind its Protocol
(servo.interfaces): the object detector, the 2-D tracker, the pose initialiser
and the model tracker. :class:`Perception` holds one of each, checked against
its Protocol. Where each module comes from is a *source*:

* ``vision`` — the project's implementation of [004] with the settings the
  fetch mission is tuned with (:func:`vision_module`);
* ``oracle`` — ground truth, built by the simulation side (envs.oracles);
* a factory reference ``package.module:function`` or ``path/to/file.py:function``
  — your own module: a callable taking no arguments that returns an object with
  the Protocol's methods (:func:`plugin_module`).

``servo/`` trains nothing itself: the vision modules get their trained models
(recognition templates, eigenspace models) from the loaders in
:class:`ModelLoaders`, which the caller supplies (envs.training renders the
training views and caches what it trains).
"""

from __future__ import annotations

import functools
import importlib
import importlib.util
import inspect
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from servo.errors import ConfigError
from servo.interfaces import (
    HumanTracker,
    ModelTracker,
    ObjectDetector,
    PoseInitializer,
    Tracker2D,
)

MODULES = ("detector", "tracker", "pose_init", "model_tracker")
# The hand-over's: the fetch's and the tracker of the person it hands the object to.
HANDOVER_MODULES = (*MODULES, "human_tracker")
PROTOCOLS = {
    "detector": ObjectDetector,
    "tracker": Tracker2D,
    "pose_init": PoseInitializer,
    "model_tracker": ModelTracker,
    "human_tracker": HumanTracker,
}
SOURCES = ("oracle", "vision")
# Where no eigenspace hypothesis verifies, the pose initialiser searches about the
# interpolated one: turns about the object's z [deg], distance factors along the ray.
POSE_SEARCH = ((-10.0, 10.0, -20.0, 20.0), (0.85, 1.15))


@dataclass(frozen=True)
class ModelLoaders:
    """Where the vision modules get their trained models, on first use of a label.

    Attributes:
        recognition: label -> servo.recognition.PropTemplate (its SVM and templates).
        eigenspace: label -> servo.pose.EigenspacePoseModel (the mission's view grid).
    """

    recognition: Callable
    eigenspace: Callable


@dataclass(frozen=True)
class Perception:
    """A mission's four perception modules, each checked against its Protocol."""

    detector: ObjectDetector
    tracker: Tracker2D
    pose_init: PoseInitializer
    model_tracker: ModelTracker

    def __post_init__(self) -> None:
        for module in MODULES:
            check_module(module, getattr(self, module), "Perception")


def protocol_methods(protocol: type) -> dict[str, inspect.Signature]:
    """The methods a Protocol asks for, by name, with their signatures."""
    return {
        name: inspect.signature(member)
        for name, member in vars(protocol).items()
        if inspect.isfunction(member) and not name.startswith("_")
    }


def missing_methods(obj: object, protocol: type) -> list[str]:
    """The Protocol's methods ``obj`` lacks (or has as non-callables), as 'name(args)'."""
    missing = []
    for name, signature in protocol_methods(protocol).items():
        if not callable(getattr(obj, name, None)):
            args = ", ".join(p for p in signature.parameters if p != "self")
            missing.append(f"{name}({args})")
    return missing


def check_module(module: str, obj: object, origin: str) -> object:
    """``obj`` when it has every method of ``module``'s Protocol; a ConfigError naming
    ``origin``, the Protocol and the missing methods otherwise."""
    protocol = PROTOCOLS[module]
    missing = missing_methods(obj, protocol)
    if missing:
        raise ConfigError(
            f"{module} from '{origin}' ({type(obj).__name__}) is not a {protocol.__name__}: "
            f"it lacks {', '.join(missing)}"
        )
    return obj


def is_factory_reference(source: str) -> bool:
    """Whether a perception source names a factory ('module:function', 'file.py:function')."""
    return ":" in source


@functools.cache
def load_factory(reference: str) -> Callable[[], object]:
    """The callable named by ``package.module:function`` or ``path/to/file.py:function``
    (imported once per process; each episode calls it for a new module)."""
    target, _, name = reference.rpartition(":")
    if not target or not name.isidentifier():
        raise ConfigError(
            f"factory '{reference}': expected 'package.module:function' or 'file.py:function'"
        )
    if target.endswith(".py"):
        path = Path(target)
        if not path.is_file():
            raise ConfigError(f"factory '{reference}': no file '{target}'")
        spec = importlib.util.spec_from_file_location(f"servo_plugin_{path.stem}", path)
        code = importlib.util.module_from_spec(spec)
        try:
            spec.loader.exec_module(code)
        except Exception as exc:
            raise ConfigError(f"factory '{reference}': {target} raised {exc!r}") from exc
    else:
        try:
            code = importlib.import_module(target)
        except ImportError as exc:
            raise ConfigError(f"factory '{reference}': cannot import '{target}' ({exc})") from exc
    factory = getattr(code, name, None)
    if not callable(factory):
        raise ConfigError(f"factory '{reference}': '{target}' has no callable '{name}'")
    return factory


def plugin_module(module: str, reference: str) -> object:
    """A new instance of ``module`` from the factory ``reference``, checked against its
    Protocol (a ConfigError names the missing methods)."""
    factory = load_factory(reference)
    try:
        obj = factory()
    except Exception as exc:
        raise ConfigError(f"factory '{reference}' raised {exc!r}") from exc
    return check_module(module, obj, reference)


def vision_module(module: str, loaders: ModelLoaders) -> object:
    """The project's vision implementation of ``module`` with the fetch mission's settings."""
    if module == "detector":
        from servo.recognition import SvmDetector

        # One SVM per prop; every known prop's classifier competes for each window.
        return SvmDetector(loader=loaders.recognition)
    if module == "tracker":
        from servo.tracking import CueTracker

        # Response fusion of the paper's four cues, texture-based weights [004 §4.3]. Not
        # the correlation-filter cue: on seeds 10000-10099 it fetched with the tracker alone
        # in vision 100 of 100 (the paper's cues 96), but with every module in vision 82
        # (its size from its scale filter, which keeps the vision detector's loose first
        # box: the transport reads the distance from the window's height) or 90
        # (``size_from="colour"``) against the paper's cues' 97.
        return CueTracker("RF", "texture", correlation=False)
    if module == "pose_init":
        from servo.pose.initializer import EigenspaceInitializer, edge_verifier

        # The best of several eigenspace hypotheses, each refined on the image's edges
        # [004 Fig. 11].
        return EigenspaceInitializer(
            loader=loaders.eigenspace, verifier=edge_verifier(), search=POSE_SEARCH
        )
    if module == "model_tracker":
        from servo.pose import EdgeModelTracker, EdgeTrackerConfig, PoseFilterConfig

        # The props rest on the table while the hand camera moves: the filter runs in
        # the base frame (the arm's motion is known), with a small acceleration and a
        # velocity that decays to rest.
        motion = PoseFilterConfig(
            acceleration_m_s2=0.3, angular_acceleration_rad_s2=1.5, velocity_time_constant_s=0.25
        )
        return EdgeModelTracker(EdgeTrackerConfig(filter=motion))
    raise ConfigError(f"unknown perception module '{module}'; modules: {', '.join(MODULES)}")


def parse_perception(spec: str, modules: tuple[str, ...] = MODULES) -> dict[str, str]:
    """``oracle``, ``vision`` or a comma list -> module -> source.

    The list's items are ``MODULE=SOURCE``, a source ``oracle``, ``vision`` or a factory
    reference; one bare ``oracle`` or ``vision`` item gives the source of the modules the
    list does not name (``oracle`` without it): ``vision,tracker=my_pkg.trackers:make``
    is the tuned vision pipeline with your own 2-D tracker. Factories are not imported here.
    """
    items = [item.strip() for item in spec.split(",")]
    bare = [item for item in items if "=" not in item]
    if len(bare) > 1 or any(item not in SOURCES for item in bare):
        raise ConfigError(
            f"perception '{spec}': expected 'oracle', 'vision' or MODULE=SOURCE items over "
            f"{', '.join(modules)} (with at most one bare 'oracle' or 'vision')"
        )
    out = dict.fromkeys(modules, bare[0] if bare else "oracle")
    for item in items:
        if item in bare:
            continue
        module, _, source = (s.strip() for s in item.partition("="))
        if module not in modules:
            raise ConfigError(
                f"unknown perception module '{module}'; modules: {', '.join(modules)}"
            )
        if source not in SOURCES and not is_factory_reference(source):
            raise ConfigError(
                f"unknown perception source '{source}' for {module}; sources: "
                f"{', '.join(SOURCES)} or a factory 'package.module:function'"
            )
        out[module] = source
    return out
