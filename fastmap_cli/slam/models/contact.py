"""Where the robot touches the prior map: the cells a pinned robot's centre can be in.

A robot is pinned (its wheels turn, it stays put) only against something. With the global
map known, a particle can stall only where its rim is within ``stall_contact`` m of one of
the prior's outline cells (``motion.stall_contact``); everywhere else it drives freely.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ContactMap:
    """``mask`` (ny, nx) bool: robot centres that touch an outline cell, on a grid whose
    lower-left corner is ``(x0, y0)`` m with ``resolution`` m cells."""

    mask: np.ndarray
    x0: float
    y0: float
    resolution: float

    def touching(self, xy: np.ndarray) -> np.ndarray:
        """(M,) bool for centres ``xy`` (M, 2) m; False off the grid."""
        ix = np.floor((xy[:, 0] - self.x0) / self.resolution).astype(np.int64)
        iy = np.floor((xy[:, 1] - self.y0) / self.resolution).astype(np.int64)
        ny, nx = self.mask.shape
        inside = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
        out = np.zeros(len(xy), bool)
        out[inside] = self.mask[iy[inside], ix[inside]]
        return out


def contact_map(outline: np.ndarray, x0: float, y0: float, resolution: float, reach: float) -> ContactMap:
    """The cells whose centre lies within ``reach`` m (robot radius + contact margin) of the
    centre of an ``outline`` (ny, nx) bool cell: the outline dilated by a disc."""
    k = int(math.ceil(reach / resolution))
    mask = np.zeros_like(outline, bool)
    ny, nx = outline.shape
    for dy in range(-k, k + 1):
        for dx in range(-k, k + 1):
            if math.hypot(dx, dy) * resolution > reach:
                continue
            ys, yd = slice(max(dy, 0), ny + min(dy, 0)), slice(max(-dy, 0), ny + min(-dy, 0))
            xs, xd = slice(max(dx, 0), nx + min(dx, 0)), slice(max(-dx, 0), nx + min(-dx, 0))
            mask[yd, xd] |= outline[ys, xs]
    return ContactMap(mask, float(x0), float(y0), float(resolution))
