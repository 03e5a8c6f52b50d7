"""The testbed's exceptions: one root, a few families.

A lost track is never an exception: it is ``TrackStatus.LOST`` (docs/design.md).
"""

from __future__ import annotations


class ServoError(Exception):
    """Root of every error the testbed raises on purpose."""


class ConfigError(ServoError, ValueError):
    """An invalid configuration value: names the field, the value and what is valid."""


class ModelError(ServoError):
    """A model (MJCF, mesh, texture, object model) is missing or malformed."""


class RenderError(ServoError, RuntimeError):
    """No working OpenGL backend for offscreen rendering."""
