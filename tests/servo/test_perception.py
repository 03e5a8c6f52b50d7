"""The perception composition: sources, plug-in factories and their Protocol checks."""

import numpy as np
import pytest

from servo.errors import ConfigError
from servo.interfaces import Track2D, Tracker2D, TrackStatus
from servo.perception import (
    DERIVED,
    MODULES,
    Perception,
    check_module,
    load_factory,
    missing_methods,
    parse_perception,
    plugin_module,
)


class HalfTracker:
    """Has start but not update: not a Tracker2D."""

    def start(self, frame, detection):
        return Track2D(np.zeros(2), np.zeros(2), (0, 0, 1, 1), TrackStatus.OK)


class FullTracker(HalfTracker):
    def update(self, frame):
        return Track2D(np.zeros(2), np.zeros(2), (0, 0, 1, 1), TrackStatus.LOST)


def test_a_spec_names_each_module_source_and_a_bare_item_sets_the_rest():
    assert parse_perception("vision") == dict.fromkeys(MODULES, "vision")
    assert parse_perception("oracle") == dict.fromkeys(MODULES, "oracle")
    spec = parse_perception("tracker=vision")
    assert spec["tracker"] == "vision" and spec["detector"] == spec["pose_init"] == "oracle"
    spec = parse_perception("vision, tracker=my_pkg.trackers:make")
    assert spec["tracker"] == "my_pkg.trackers:make"
    assert {spec[m] for m in MODULES if m != "tracker"} == {"vision"}
    for bad, words in [
        ("eyes=vision", "unknown perception module 'eyes'"),
        ("tracker=ground_truth", "unknown perception source 'ground_truth'"),
        ("oracle,vision", "at most one bare"),
        ("tracker", "MODULE=SOURCE"),
    ]:
        with pytest.raises(ConfigError, match=words):
            parse_perception(bad)


def test_the_refining_modules_are_vision_unless_named():
    from servo.perception import FETCH_MODULES, HANDOVER_MODULES

    spec = parse_perception("oracle", HANDOVER_MODULES)
    assert spec["window_refiner"] == spec["slip_monitor"] == "vision"
    assert {spec[m] for m in HANDOVER_MODULES if m not in DERIVED} == {"oracle"}
    spec = parse_perception("vision,window_refiner=oracle", FETCH_MODULES)
    assert spec["window_refiner"] == "oracle" and spec["detector"] == "vision"
    with pytest.raises(ConfigError, match="unknown perception module 'slip_monitor'"):
        parse_perception("slip_monitor=oracle", FETCH_MODULES)


def test_a_module_missing_a_protocol_method_is_named_with_the_protocol():
    assert missing_methods(FullTracker(), Tracker2D) == []
    assert missing_methods(HalfTracker(), Tracker2D) == ["update(frame)"]
    with pytest.raises(ConfigError, match=r"\(HalfTracker\) is not a Tracker2D: it lacks update"):
        check_module("tracker", HalfTracker(), "mine:make")
    tracker = FullTracker()
    assert check_module("tracker", tracker, "mine:make") is tracker


def test_factories_load_from_a_module_or_a_file_and_bad_ones_are_named(tmp_path):
    assert load_factory("numpy:zeros") is np.zeros
    plugin = tmp_path / "my_tracker.py"
    plugin.write_text(
        "class T:\n    def start(self, frame, detection): ...\n"
        "    def update(self, frame): ...\n"
        "def make():\n    return T()\n"
        "def wrong():\n    return 42\n"
        "def broken():\n    raise RuntimeError('no camera')\n"
    )
    assert type(plugin_module("tracker", f"{plugin}:make")).__name__ == "T"
    for reference, words in [
        (f"{plugin}:wrong", r"\(int\) is not a Tracker2D: it lacks start"),
        (f"{plugin}:broken", "raised RuntimeError"),
        (f"{plugin}:missing", "has no callable 'missing'"),
        (f"{tmp_path}/none.py:make", "no file"),
        ("no_such_package_xyz:make", "cannot import 'no_such_package_xyz'"),
        (":make", "expected 'package.module:function'"),
    ]:
        with pytest.raises(ConfigError, match=words):
            plugin_module("tracker", reference)


def test_the_composition_refuses_a_module_of_the_wrong_kind():
    class Detector:
        def detect(self, frame, label): ...

    class Initializer:
        def initialize(self, frame, detection): ...

    class ModelTracker:
        def start(self, frame, label, T_cam_obj): ...

        def update(self, frame): ...

    Perception(Detector(), FullTracker(), Initializer(), ModelTracker())
    with pytest.raises(ConfigError, match=r"pose_init from 'Perception' \(Detector\) is not"):
        Perception(Detector(), FullTracker(), Detector(), ModelTracker())
