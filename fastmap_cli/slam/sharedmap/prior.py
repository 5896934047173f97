"""The global (prior) map laid in under the root node (thesis 6.2, defs.h GLOBALMAPFULL/EMPTY).

A course's prior objects are rasterised on the SLAM grid. A full cell (on an object's
outline) counts as ``prior_full`` beams that stopped there, each having
travelled half a cell through it (d = prior_full * res / 2, h = prior_full); an empty cell
inside the world counts as ``prior_empty`` beams that crossed it (d = prior_empty * res,
h = 0). Cells inside closed objects (never observable) and outside the world stay unknown.
Observations add to these values, so enough of them erase an object that is not there or add
one that is.
"""

from __future__ import annotations

import numpy as np

from fastmap_cli.course import Course, rasterize
from fastmap_cli.slam.params import MapParams
from fastmap_cli.slam.sharedmap.dpmap import GridGeometry


def place_raster(mask: np.ndarray, raster_origin, geo: GridGeometry) -> np.ndarray:
    """A (ny, nx) bool array of ``geo`` with a raster's cells (same resolution) copied in."""
    out = np.zeros(geo.shape, bool)
    ox = int(round((raster_origin[0] - geo.x0) / geo.resolution))
    oy = int(round((raster_origin[1] - geo.y0) / geo.resolution))
    ry, rx = mask.shape
    x0, y0 = max(ox, 0), max(oy, 0)
    x1, y1 = min(ox + rx, geo.nx), min(oy + ry, geo.ny)
    if x1 > x0 and y1 > y0:
        out[y0:y1, x0:x1] = mask[y0 - oy:y1 - oy, x0 - ox:x1 - ox]
    return out


def course_masks(course: Course, geo: GridGeometry, which: str) -> tuple[np.ndarray, np.ndarray]:
    """(full, free) masks (ny, nx) on the SLAM grid: outline cells, and world cells that are
    neither outline nor inside a closed object."""
    r = rasterize(course, geo.resolution, which)
    full = place_raster(r.occupied, r.origin, geo)
    free = place_raster(~(r.occupied | r.inside), r.origin, geo)
    return full, free


def prior_arrays(course: Course, geo: GridGeometry, p: MapParams,
                 which: str = "prior") -> tuple[np.ndarray, np.ndarray]:
    """Prior evidence (d, h), float32 arrays (ny, nx), from a course's map given to the robot."""
    full, empty = course_masks(course, geo, which)
    res = geo.resolution
    d = np.zeros(geo.shape, np.float32)
    h = np.zeros(geo.shape, np.float32)
    d[empty] = p.prior_empty * res
    d[full] = p.prior_full * res / 2.0
    h[full] = p.prior_full
    return d, h
