"""OpenCV's CSRT as the testbed's 2-D tracker: an example of a plug-in perception module.

Any object with the methods of a module's Protocol (servo.interfaces) can stand in
for the project's own. This one wraps ``cv2.TrackerCSRT`` as a ``Tracker2D``::

    servo eval fetch --episodes 5 --out runs/csrt \\
        --perception vision,tracker=examples/csrt_tracker.py:make_tracker

``vision,`` keeps the other modules on the project's vision; without it they are
oracles. A factory is any callable taking no arguments; with the package installed,
``tracker=my_pkg.trackers:make_tracker`` works the same way.
"""

from __future__ import annotations

import cv2
import numpy as np

from servo.interfaces import CameraFrame, Detection, Track2D, TrackStatus

MIN_SIZE_PX = 4  # CSRT needs a window at least this wide and high [px]


def _csrt():
    make = getattr(cv2, "TrackerCSRT_create", None)
    if make is None:  # OpenCV builds that keep CSRT in the legacy module
        make = cv2.legacy.TrackerCSRT_create
    return make()


class CsrtTracker:
    """``Tracker2D`` on OpenCV's discriminative correlation filter (CSRT).

    The position is the window's centre [px]; the velocity the centre's change
    since the last frame [px/frame]; the status LOST when CSRT reports a failure.
    """

    def __init__(self) -> None:
        self._tracker = None
        self._centre = np.zeros(2)
        self._window = (0.0, 0.0, 0.0, 0.0)

    def _track(self, window, status: TrackStatus) -> Track2D:
        u0, v0, w, h = (float(x) for x in window)
        centre = np.array([u0 + w / 2, v0 + h / 2])
        velocity = centre - self._centre
        self._centre, self._window = centre, (u0, v0, w, h)
        return Track2D(centre, velocity, self._window, status)

    def start(self, frame: CameraFrame, detection: Detection) -> Track2D:
        """Initialise on the detection's window."""
        u0, v0, w, h = detection.window
        box = (int(round(u0)), int(round(v0)), max(MIN_SIZE_PX, int(round(w))),
               max(MIN_SIZE_PX, int(round(h))))  # fmt: skip
        self._tracker = _csrt()
        self._tracker.init(cv2.cvtColor(frame.image, cv2.COLOR_RGB2BGR), box)
        self._centre = np.array([u0 + w / 2, v0 + h / 2])
        return self._track(box, TrackStatus.OK)

    def update(self, frame: CameraFrame) -> Track2D:
        """Track into the frame; LOST (the last window kept) when CSRT fails."""
        if self._tracker is None:
            return Track2D(self._centre, np.zeros(2), self._window, TrackStatus.LOST)
        found, box = self._tracker.update(cv2.cvtColor(frame.image, cv2.COLOR_RGB2BGR))
        if not found:
            return Track2D(self._centre, np.zeros(2), self._window, TrackStatus.LOST)
        return self._track(box, TrackStatus.OK)


def make_tracker() -> CsrtTracker:
    """The factory ``--perception tracker=examples/csrt_tracker.py:make_tracker`` calls."""
    return CsrtTracker()
