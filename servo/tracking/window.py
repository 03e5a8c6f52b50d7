"""Windows of attention: integer pixel boxes clipped to the image."""

from __future__ import annotations

import math
from dataclasses import dataclass

ATTENTION_MARGIN = 1.5  # window of attention = target size x this (plus the speed, tracking)


@dataclass(frozen=True)
class Window:
    """A box [u0, u1) x [v0, v1) in pixels, inside an image of width x height."""

    u0: int
    v0: int
    u1: int
    v1: int

    @classmethod
    def around(cls, centre, size, width: int, height: int) -> Window:
        """Box of ``size`` (w, h) [px] centred at ``centre`` (u, v), clipped to the image.

        An odd size centred on a pixel is symmetric about it: size 41 at u = 150
        spans columns 130..170.
        """
        # plain Python arithmetic: numpy's scalar clip costs ~20 us a call, and the tracker
        # places several windows per frame
        w = min(max(round(float(size[0])), 4), width)
        h = min(max(round(float(size[1])), 4), height)
        u0 = min(max(math.floor(float(centre[0]) - (w - 1) / 2 + 0.5), 0), width - 2)
        v0 = min(max(math.floor(float(centre[1]) - (h - 1) / 2 + 0.5), 0), height - 2)
        return cls(u0, v0, min(u0 + w, width), min(v0 + h, height))

    @property
    def slices(self) -> tuple[slice, slice]:
        return slice(self.v0, self.v1), slice(self.u0, self.u1)

    @property
    def shape(self) -> tuple[int, int]:
        return self.v1 - self.v0, self.u1 - self.u0
