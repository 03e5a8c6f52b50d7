"""Appearance conditions: how the room looks to the cameras, drawn per episode from its seed.

A :class:`Conditions` names what the image formation adds to the rendered
scene: cast shadows (the renderer's), sensor noise, a slow drift of the exposure
and of the white balance, motion blur from the camera's own motion during the
exposure, and lights that dim for a while during the episode. ``CONDITIONS``
holds the presets ``clean`` (none: the room as rendered), ``paper`` (what a
camera in a living room sees on an ordinary day) and ``hard``.

:class:`ConditionsState` is one episode's draw (from ``numpy.random.Generator``,
so a seed gives the same images) and applies it to each rendered image:

    gain(t) = 2 ** (exposure_stops * s_e(t)) * (1 + white_balance * s_c(t))   per channel
    image   = blur_L,θ(image) * gain(t) + N(0, sensor_noise²)

with s(t) in [-1, 1] a sum of two sinusoids of random phase over
``drift_period_s``, and the blur a line kernel of length L = f · |ω⊥| · exposure
+ f · |v⊥| / Z · exposure [px] along the image motion of the camera's angular
(ω) and linear (v) velocity [rad/s, m/s] at a nominal depth Z = ``BLUR_DEPTH_M``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from servo.errors import ConfigError

BLUR_DEPTH_M = 0.8  # the depth at which the camera's translation is turned into image motion
MAX_BLUR_PX = 25  # the blur kernel's longest line [px]


@dataclass(frozen=True)
class Conditions:
    """What the image formation adds, per episode (0 / False disables each).

    Attributes:
        name: the preset's name (records and summaries carry it).
        shadows: the lights cast shadows (the renderer's; several times slower).
        sensor_noise: standard deviation of the per-pixel noise [grey levels, 0-255].
        exposure_stops: the exposure's drift, up to +/- this many stops (log2 gain).
        white_balance: each channel's gain drifts by up to +/- this share.
        drift_period_s: the drifts' time scale [s].
        exposure_s: the exposure time that smears the camera's motion [s] (0: no blur).
        light_events: how many times during an episode the lights dim.
        light_event_scale: the lights' intensity during an event (share of normal).
        light_event_s: (min, max) duration of an event [s].
        light_event_window_s: (min, max) time an event may start [s].
    """

    name: str = "clean"
    shadows: bool = False
    sensor_noise: float = 0.0
    exposure_stops: float = 0.0
    white_balance: float = 0.0
    drift_period_s: float = 8.0
    exposure_s: float = 0.0
    light_events: int = 0
    light_event_scale: float = 0.4
    light_event_s: tuple[float, float] = (2.0, 5.0)
    light_event_window_s: tuple[float, float] = (3.0, 40.0)

    def __post_init__(self) -> None:
        checks = {
            "sensor_noise": 0 <= self.sensor_noise <= 50,
            "exposure_stops": 0 <= self.exposure_stops <= 3,
            "white_balance": 0 <= self.white_balance < 1,
            "drift_period_s": self.drift_period_s > 0,
            "exposure_s": 0 <= self.exposure_s <= 0.1,
            "light_events": 0 <= self.light_events <= 10,
            "light_event_scale": 0 <= self.light_event_scale <= 1,
            "light_event_s": 0 < self.light_event_s[0] <= self.light_event_s[1],
            "light_event_window_s": 0
            <= self.light_event_window_s[0]
            <= self.light_event_window_s[1],
        }
        bad = [k for k, ok in checks.items() if not ok]
        if bad:
            raise ConfigError(f"Conditions {self.name!r}: out of range: {', '.join(bad)}")

    @property
    def touches_images(self) -> bool:
        """Whether any per-image effect is on (else images pass unchanged)."""
        return bool(
            self.sensor_noise or self.exposure_stops or self.white_balance or self.exposure_s
        )


CONDITIONS = {
    "clean": Conditions(),
    "paper": Conditions(
        name="paper", shadows=True, sensor_noise=2.0, exposure_stops=0.3, white_balance=0.04,
        exposure_s=0.01, light_events=1, light_event_scale=0.5,
    ),
    "hard": Conditions(
        name="hard", shadows=True, sensor_noise=5.0, exposure_stops=0.7, white_balance=0.1,
        exposure_s=0.025, light_events=2, light_event_scale=0.3,
    ),
}  # fmt: skip


def conditions(name: str) -> Conditions:
    """The preset ``name``; a ConfigError listing the presets otherwise."""
    if name not in CONDITIONS:
        raise ConfigError(f"unknown conditions '{name}'; conditions: {', '.join(CONDITIONS)}")
    return CONDITIONS[name]


def _drift(rng: np.random.Generator, channels: int) -> np.ndarray:
    """(channels, 2, 2) frequency factors and phases of s(t) = mean of two sinusoids."""
    freq = rng.uniform(0.5, 1.5, (channels, 2))
    phase = rng.uniform(0.0, 2 * math.pi, (channels, 2))
    return np.stack([freq, phase], axis=-1)


def _signal(drift: np.ndarray, t: float, period_s: float) -> np.ndarray:
    """s(t) in [-1, 1] per channel."""
    freq, phase = drift[..., 0], drift[..., 1]
    return np.sin(2 * math.pi * freq * t / period_s + phase).mean(axis=-1)


def blur_kernel(length_px: float, angle_rad: float) -> np.ndarray | None:
    """A normalised line kernel ``length_px`` long at ``angle_rad``; None under 1 px."""
    length = min(float(length_px), MAX_BLUR_PX)
    if length < 1.0:
        return None
    size = int(math.ceil(length)) | 1
    kernel = np.zeros((size, size), np.float32)
    c = size // 2
    dx, dy = 0.5 * length * math.cos(angle_rad), 0.5 * length * math.sin(angle_rad)
    cv2.line(kernel, (round(c - dx), round(c - dy)), (round(c + dx), round(c + dy)), 1.0, 1)
    return kernel / kernel.sum()


class ConditionsState:
    """One episode's draw of ``conditions`` from ``rng`` and its effect on the images."""

    def __init__(self, conditions: Conditions, rng: np.random.Generator) -> None:
        self.conditions = c = conditions
        self.exposure = _drift(rng, 1)
        self.balance = _drift(rng, 3)
        self.noise_rng = np.random.default_rng(rng.integers(2**63))
        lo, hi = c.light_event_window_s
        starts = np.sort(rng.uniform(lo, hi, c.light_events))
        durations = rng.uniform(*c.light_event_s, c.light_events)
        self.light_events = [
            (float(s), float(s + d)) for s, d in zip(starts, durations, strict=True)
        ]

    def light_factor(self, t: float) -> float:
        """The lights' intensity factor at time ``t`` [s] (1 outside the events)."""
        dim = any(start <= t < end for start, end in self.light_events)
        return self.conditions.light_event_scale if dim else 1.0

    def gain(self, t: float) -> np.ndarray:
        """(3,) the per-channel gain at time ``t`` [s]."""
        c = self.conditions
        stops = c.exposure_stops * _signal(self.exposure, t, c.drift_period_s)[0]
        balance = 1.0 + c.white_balance * _signal(self.balance, t, c.drift_period_s)
        return (2.0**stops) * balance

    def apply(
        self, image: np.ndarray, t: float, focal_px: float, camera_velocity: np.ndarray | None
    ) -> np.ndarray:
        """The image (H, W, 3) uint8 as the camera delivers it at time ``t`` [s];
        ``camera_velocity`` (6,) = (ω, v) in the OpenCV camera frame [rad/s, m/s]."""
        c = self.conditions
        if not c.touches_images:
            return image
        out = image.astype(np.float32)
        if c.exposure_s > 0 and camera_velocity is not None:
            w, v = np.asarray(camera_velocity[:3]), np.asarray(camera_velocity[3:])
            # image motion [px/s] of the centre: rotation about x moves it along v (down),
            # about y along -u; translation across the optical axis at depth Z
            du = focal_px * (-w[1] + v[0] / BLUR_DEPTH_M)
            dv = focal_px * (w[0] + v[1] / BLUR_DEPTH_M)
            kernel = blur_kernel(math.hypot(du, dv) * c.exposure_s, math.atan2(dv, du))
            if kernel is not None:
                out = cv2.filter2D(out, -1, kernel, borderType=cv2.BORDER_REPLICATE)
        out *= self.gain(t)[None, None, :].astype(np.float32)
        if c.sensor_noise > 0:
            out += self.noise_rng.normal(0.0, c.sensor_noise, out.shape).astype(np.float32)
        return np.clip(np.rint(out), 0, 255).astype(np.uint8)  # rounded, not floored
