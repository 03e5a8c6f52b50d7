"""The perception a mission runs on: its modules, the tuned vision defaults, plug-ins.

A mission sees the world through modules, each behind its Protocol
(servo.interfaces): the object detector, the 2-D tracker, the pose initialiser
and the model tracker; the window refiner, which tightens a window on part of the
object onto the whole of it before the pose is initialised from it; the slip
monitor, which watches the hand-object transform the model tracker estimates once
the object is held; and, for the hand-over, the human tracker. :class:`Perception`
holds them, each checked against its Protocol, and the missions take it
(``FetchMission.from_perception`` and its kin). Which modules a task runs is its
entry in :data:`TASK_MODULES`. Where each module comes from is a *source*:

* ``vision`` — the project's implementation of [004] with the settings each
  task is tuned with (:func:`vision_module`);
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
    SlipMonitor,
    Tracker2D,
    WindowRefiner,
)

# The modules every mission holds.
MODULES = ("detector", "tracker", "pose_init", "model_tracker")
# The fetch's: and the window refinement, which tightens a window on part of the object
# (close up) onto the whole object before the pose is initialised from it.
FETCH_MODULES = (*MODULES, "window_refiner")
# The hand-over's: the fetch's, the slip monitor that feels the person's pull, and the
# tracker of the person it hands the object to.
HANDOVER_MODULES = (*FETCH_MODULES, "slip_monitor", "human_tracker")
# The modules each task runs, by mission name.
TASK_MODULES = {
    "fetch": FETCH_MODULES,
    "align_track": MODULES,
    "slip": (*MODULES, "slip_monitor"),
    "handover": HANDOVER_MODULES,
}
PROTOCOLS = {
    "detector": ObjectDetector,
    "tracker": Tracker2D,
    "pose_init": PoseInitializer,
    "model_tracker": ModelTracker,
    "window_refiner": WindowRefiner,
    "slip_monitor": SlipMonitor,
    "human_tracker": HumanTracker,
}
SOURCES = ("oracle", "vision")
# Modules that refine another module's output: a bare source in a spec does not set them
# (``vision`` unless named), so ``oracle`` and ``MODULE=vision`` ablations mean what they
# did before these were modules. The vision window refiner tightens the detector's or the
# 2-D track's window by colour segmentation of the frame; ``window_refiner=oracle``
# gives the object's true box. The vision slip monitor thresholds the change of the
# hand-object transform the model tracker estimates, so with the oracle model tracker it
# watches the truth through it; ``slip_monitor=oracle`` thresholds the true transform.
DERIVED = ("window_refiner", "slip_monitor")
VISION_SETTINGS = ("fetch", "align_track", "slip")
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
    """A mission's perception modules, each checked against its Protocol.

    The four of :data:`MODULES` are always there; ``window_refiner``,
    ``slip_monitor`` and ``human_tracker`` where the task runs them (None otherwise).
    """

    detector: ObjectDetector
    tracker: Tracker2D
    pose_init: PoseInitializer
    model_tracker: ModelTracker
    window_refiner: WindowRefiner | None = None
    slip_monitor: SlipMonitor | None = None
    human_tracker: HumanTracker | None = None

    def __post_init__(self) -> None:
        for module in PROTOCOLS:
            obj = getattr(self, module)
            if obj is not None or module in MODULES:
                check_module(module, obj, "Perception")

    @property
    def modules(self) -> tuple[str, ...]:
        """The names of the modules it holds."""
        return tuple(m for m in PROTOCOLS if getattr(self, m) is not None)

    def wrapped(self, wrap: Callable[[str, object], object]) -> Perception:
        """The same modules, each replaced by ``wrap(name, module)`` (e.g. timed)."""
        return Perception(**{m: wrap(m, getattr(self, m)) for m in self.modules})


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


def vision_module(module: str, loaders: ModelLoaders, setting: str = "fetch") -> object:
    """The project's vision implementation of ``module`` with a task's settings:
    ``fetch`` (the living room's missions, the hand-over too), ``align_track`` or
    ``slip`` (the pedestal's: the model tracker starts on an exact pose)."""
    if setting not in VISION_SETTINGS:
        raise ConfigError(
            f"unknown vision setting '{setting}'; settings: {', '.join(VISION_SETTINGS)}"
        )
    if module == "model_tracker" and setting != "fetch":
        return _pedestal_model_tracker(setting)
    if module == "window_refiner":
        from servo.mission.fetch_config import FetchConfig
        from servo.recognition.segmentation import SegmentationRefiner

        # GrabCut about the window, grown as far as the fetch mission searches.
        return SegmentationRefiner(FetchConfig().tighten_window_grow)
    if module == "slip_monitor":
        from servo.grasp.slip import VisualSlipMonitor

        # Thresholds on the filtered change of the estimated hand-object transform
        # since the grasp [004 §6.2].
        return VisualSlipMonitor()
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
        # OK only within the health figures of correct tracks at grasping range (chosen
        # on seeds 40000-40049): a box sliding along the checkered cloth's lines drifts
        # out of them before the drift rule's 15 degrees (docs/model_tracking.md).
        return EdgeModelTracker(
            EdgeTrackerConfig(filter=motion, ok_projection_error_deg=9.0, ok_match_share=0.6)
        )
    raise ConfigError(
        f"unknown perception module '{module}' in vision; modules: "
        f"{', '.join(m for m in PROTOCOLS if m != 'human_tracker')}"
    )


def _pedestal_model_tracker(setting: str):
    """The edge tracker of the pedestal tasks: no coarse pyramid level at the start (the
    initial pose is exact there: the oracle initialiser's, which a coarse level can pull
    onto the table's grain), and a pose filter for the task's motion."""
    from servo.pose import EdgeModelTracker, EdgeTrackerConfig, PoseFilterConfig

    if setting == "align_track":
        # The object rests, then moves at up to 5 cm/s and 15 deg/s: a velocity that
        # decays (tau 0.5 s) follows the motion and does not carry the pose away while
        # the object rests.
        motion = PoseFilterConfig(
            acceleration_m_s2=0.5, angular_acceleration_rad_s2=2.0, velocity_time_constant_s=0.5
        )
    else:
        # slip: the object rests, then rides in a hand that starts and stops within a
        # control period or two, and a slipping object accelerates at metres per second
        # squared: white acceleration of 3 m/s^2 and 10 rad/s^2 follows both (the
        # align-and-track filter's 0.5 m/s^2 lags the hand by 8 mm when the lift
        # starts, a false slip).
        motion = PoseFilterConfig(
            acceleration_m_s2=3.0, angular_acceleration_rad_s2=10.0, velocity_time_constant_s=0.5
        )
    return EdgeModelTracker(EdgeTrackerConfig(start_levels=0, filter=motion))


def parse_perception(spec: str, modules: tuple[str, ...] = MODULES) -> dict[str, str]:
    """``oracle``, ``vision`` or a comma list -> module -> source.

    The list's items are ``MODULE=SOURCE``, a source ``oracle``, ``vision`` or a factory
    reference; one bare ``oracle`` or ``vision`` item gives the source of the modules the
    list does not name (``oracle`` without it): ``vision,tracker=my_pkg.trackers:make``
    is the tuned vision pipeline with your own 2-D tracker. The :data:`DERIVED` modules
    are ``vision`` unless named. Factories are not imported here.
    """
    items = [item.strip() for item in spec.split(",")]
    bare = [item for item in items if "=" not in item]
    if len(bare) > 1 or any(item not in SOURCES for item in bare):
        raise ConfigError(
            f"perception '{spec}': expected 'oracle', 'vision' or MODULE=SOURCE items over "
            f"{', '.join(modules)} (with at most one bare 'oracle' or 'vision')"
        )
    out = {m: "vision" if m in DERIVED else (bare[0] if bare else "oracle") for m in modules}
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
