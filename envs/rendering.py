"""Offscreen renderers, one per image size, shared by all cameras of a scene."""

from __future__ import annotations

import mujoco
import numpy as np

from envs._gl import INSTALL_HINT
from servo.errors import RenderError


class RendererPool:
    """Lazily created ``mujoco.Renderer`` objects keyed by (width, height).

    Only the cameras a step asks for are rendered; each image size gets its
    own GL framebuffer once.
    """

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self._renderers: dict[tuple[int, int], mujoco.Renderer] = {}

    def get(self, width: int, height: int) -> mujoco.Renderer:
        key = (width, height)
        if key not in self._renderers:
            try:
                self._renderers[key] = mujoco.Renderer(self.model, height, width)
            except Exception as exc:
                import os

                backend = os.environ.get("MUJOCO_GL", "<unset>")
                raise RenderError(
                    f"could not create an offscreen renderer (MUJOCO_GL={backend}): {exc}. "
                    + INSTALL_HINT
                ) from exc
        return self._renderers[key]

    def render(
        self,
        data: mujoco.MjData,
        cam_id: int,
        width: int,
        height: int,
        segmentation: bool = False,
        depth: bool = False,
    ) -> np.ndarray:
        """RGB (H, W, 3) uint8, or the segmentation (H, W, 2) ids, or the depth (H, W) [m]
        along the optical axis."""
        r = self.get(width, height)
        if segmentation:
            r.enable_segmentation_rendering()
        if depth:
            r.enable_depth_rendering()
        try:
            r.update_scene(data, camera=cam_id)
            return r.render()
        finally:
            if segmentation:
                r.disable_segmentation_rendering()
            if depth:
                r.disable_depth_rendering()

    def upload_texture(self, tex_id: int) -> None:
        """Send a changed texture (model.tex_data) to every GL context."""
        for r in self._renderers.values():
            # mujoco.Renderer keeps its context private; uploading needs it current.
            r._gl_context.make_current()
            mujoco.mjr_uploadTexture(self.model, r._mjr_context, tex_id)

    def close(self) -> None:
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()
