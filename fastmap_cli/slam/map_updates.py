"""The best particle's map, iteration by iteration, as the cells that changed (/slam/map_update).

Turning a whole particle map into occupancy costs about 17 ms per iteration on loop5's
710 x 676 grid (painting the ancestry 2 ms, the rest numpy over every cell), more than a
third of a filter iteration. :class:`MapTracker` paints the map (``SharedMap.observed``)
and compares the stored values (d, h) with the previous iteration's: only cells whose
stored values differ can have a different occupancy, so only those go through
``sharedmap.dpmap.totals`` and ``occupancy.occupancy``. With fading (``map.fade`` < 1) every
cell's value changes with its age, and the whole map is computed as before.

Without fading a cell's occupancy is a function of its stored (d, h) and the prior alone,
computed cell by cell, so the tracked map after an update is the particle's occupancy
bit for bit: a whole map asked for (``/slam/map``) is a copy of it, not computed again.
"""

from __future__ import annotations

import numpy as np

from fastmap_cli.log import foxglove as fx
from fastmap_cli.slam.sharedmap import dpmap as dm
from fastmap_cli.slam.sharedmap import occupancy as oc


class MapTracker:
    """The map as the updates written so far describe it: float32 (ny, nx), NaN unknown."""

    def __init__(self, shape):
        self.shown = np.full(shape, np.nan, np.float32)
        self.stored = None  # (d, h, s) painted at the previous update

    def update(self, dpmap, j: int, whole: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Bring the map up to particle j's: (changed flat indices, their occupancy, the whole
        occupancy (ny, nx) when ``whole`` or when it had to be computed anyway, else None)."""
        fading = not np.all(dpmap.fade_pow == 1.0)
        d, h, s = dpmap.observed(j)
        if fading or self.stored is None:
            occ = oc.occupancy(*dm.totals(d, h, s, dpmap.prior, dpmap.fade_pow, dpmap.now),
                               dpmap.geo.resolution, dpmap.geo.shape)
            idx = fx.changed_cells(self.shown, occ)
        else:
            d0, h0 = self.stored[:2]
            idx = np.flatnonzero((d != d0) | (h != h0))  # without fading the stamps do not matter
            prior = (dpmap.prior[0][idx], dpmap.prior[1][idx])
            sub = oc.occupancy(*dm.totals(d[idx], h[idx], s[idx], prior, dpmap.fade_pow, dpmap.now),
                               dpmap.geo.resolution, (len(idx),))
            # cells whose stored values changed but whose occupancy did not are left out
            keep = fx.changed_cells(self.shown.reshape(-1)[idx], sub)
            idx, occ = idx[keep], None
        self.stored = (d, h, s)
        flat = self.shown.reshape(-1)
        values = (occ.reshape(-1)[idx] if occ is not None else sub[keep]).astype(np.float32)
        flat[idx] = values
        if whole and occ is None:
            occ = self.shown.copy()
        return idx, values, occ
