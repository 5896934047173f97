"""A particle's map as an occupancy array: float32 (ny, nx), 0 free .. 1 occupied, NaN unknown.

The occupancy of a cell is the probability that a beam stops within one cell width of it,
``1 - exp(-res / rho)`` with the cell's opacity ``rho = (tweak_d + d) / (tweak_h + h)``; the
display tweaks default to 0 (the plain DP-SLAM ratio d / h) so that free cells come out 0
and cells with only stops 1. Cells no beam and no prior touched are NaN.
"""

from __future__ import annotations

import numpy as np


def occupancy(d: np.ndarray, h: np.ndarray, resolution: float, shape, tweak_d: float = 0.0,
              tweak_h: float = 0.0) -> np.ndarray:
    """Occupancy (ny, nx) float32 of the counts ``d`` (m travelled) and ``h`` (stops) per cell."""
    d = np.asarray(d, np.float64).reshape(shape)
    h = np.asarray(h, np.float64).reshape(shape)
    unknown = (d <= 0) & (h <= 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        rate = np.where(d + tweak_d > 0, (h + tweak_h) / (d + tweak_d), np.inf)
        occ = -np.expm1(-resolution * rate)
    occ = np.where(unknown, np.nan, occ)
    return occ.astype(np.float32)


def particle_occupancy(dpmap, j: int, tweak_d: float = 0.0, tweak_h: float = 0.0) -> np.ndarray:
    """Occupancy (ny, nx) of particle j's map in a SharedMap / NaiveMap."""
    d, h = dpmap.cell_values(j)
    return occupancy(d, h, dpmap.geo.resolution, dpmap.geo.shape, tweak_d, tweak_h)
