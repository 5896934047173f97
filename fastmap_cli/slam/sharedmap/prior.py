"""The global (prior) map laid in under the root node (thesis 6.2, defs.h GLOBALMAPFULL/EMPTY).

A course's prior objects are rasterised on the SLAM grid. A full cell (on an object's
outline) counts as ``prior_full`` beams that stopped there, each having
travelled half a cell through it (d = prior_full * res / 2, h = prior_full); an empty cell
inside the world counts as ``prior_empty`` beams that crossed it (d = prior_empty * res,
h = 0). Cells inside closed objects (never observable) and outside the world stay unknown.
Observations add to these values, so enough of them erase an object that is not there or add
one that is.

The prior's walls can also be kept as lines within their cells (``prior_surfaces``, used when
``map.prior_surfaces`` is on): a reading's stop in such a cell is then expected where its line
crosses the wall, not at the middle of the line's piece of the cell (``scoring``), so a 5 cm
grid no longer rounds a known wall's place to its cell.
"""

from __future__ import annotations

import math

import numpy as np

from fastmap_cli.course import Course, rasterize, sample_segments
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


def lattice_origin(course: Course, geo: GridGeometry) -> tuple[float, float] | None:
    """The corner of ``geo``'s cell lattice at or below the course's world corner, or None when
    the world's corner is on the lattice (the grid is not shifted: ``map.align_prior`` off)."""
    res = geo.resolution
    out, shifted = [], False
    for w, g0 in zip(course.world[:2], (geo.x0, geo.y0)):
        k = (w - g0) / res
        on = abs(k - round(k)) < 1e-6
        shifted |= not on
        out.append(w if on else g0 + math.floor(k) * res)
    return (out[0], out[1]) if shifted else None


def mid_cell_offsets(course: Course, resolution: float, which: str = "prior", steps: int = 64) -> tuple[float, float]:
    """(ox, oy) m in [0, resolution): where to put the grid's lines (at ox + k res, oy + k res)
    so that the course's axis-parallel walls lie as near their cells' middles as they can.

    A stop is expected at the middle of a line's piece of a cell, so a wall on a cell's side
    is expected half a cell off; courses drawn on a lattice (walls at multiples of 5 cm) put
    every wall there when the grid's lines are on the same lattice. Each axis is chosen
    apart, from the walls across it, weighted by length (m)."""
    segs, _ = course.segments(which)
    out = []
    for axis in (0, 1):
        other = 1 - axis
        along = np.abs(segs[:, 2 + other] - segs[:, other])
        across = np.abs(segs[:, 2 + axis] - segs[:, axis])
        keep = (along > 1e-9) & (across < 1e-9 * np.maximum(along, 1.0))
        if not keep.any():
            out.append(0.0)
            continue
        c, w = segs[keep, axis], along[keep]
        cand = np.arange(steps) * resolution / steps
        frac = np.mod((c[None, :] - cand[:, None]) / resolution, 1.0)
        cost = (w[None, :] * np.abs(frac - 0.5)).sum(axis=1)
        out.append(float(cand[int(np.argmin(cost))]))
    return out[0], out[1]


def course_raster(course: Course, geo: GridGeometry, which: str):
    """The course drawn on ``geo``'s lattice (``course.rasterize``)."""
    return rasterize(course, geo.resolution, which, lattice_origin(course, geo))


def course_masks(course: Course, geo: GridGeometry, which: str) -> tuple[np.ndarray, np.ndarray]:
    """(full, free) masks (ny, nx) on the SLAM grid: outline cells, and world cells that are
    neither outline nor inside a closed object."""
    r = course_raster(course, geo, which)
    full = place_raster(r.occupied, r.origin, geo)
    free = place_raster(~(r.occupied | r.inside), r.origin, geo)
    return full, free


def prior_arrays(course: Course, geo: GridGeometry, p: MapParams, which: str = "prior",
                 walls: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Prior evidence (d, h), float32 arrays (ny, nx), from a course's map given to the robot;
    ``walls`` (ny, nx) bool: more cells to count as outline (``prior_surfaces``' second result)."""
    full, empty = course_masks(course, geo, which)
    if walls is not None:
        full = full | walls
        empty = empty & ~walls
    res = geo.resolution
    d = np.zeros(geo.shape, np.float32)
    h = np.zeros(geo.shape, np.float32)
    d[empty] = p.prior_empty * res
    d[full] = p.prior_full * res / 2.0
    h[full] = p.prior_full
    return d, h


SURFACE_REACH = 0.25   # cells: a wall this close to a cell's side is a wall of the cell beyond it too


def prior_surfaces(course: Course, geo: GridGeometry, which: str = "prior", reach: float = SURFACE_REACH,
                   max_turn_deg: float = 30.0) -> tuple[np.ndarray, np.ndarray]:
    """The wall line of the prior's wall cells: ``(lines, walls)``, ``lines`` float64
    (ny * nx, 3) rows ``(na, nb, nc)`` with ``na * x + nb * y = nc`` (m, unit normal), NaN
    where a cell holds no wall or walls that turn by more than ``max_turn_deg`` inside it (a
    corner); ``walls`` (ny, nx) bool, the cells that hold a wall.

    The wall cells are the outline cells (``rasterize``'s: samples every res / 8 along each
    segment) and those within ``reach`` cells of a wall across a cell's side: a reading of a
    wall that lies on (or next to) the side between two cells ends in either, and a reading
    that ends in the far one must not write the near one as free space. A cell's wall is
    the segment with the most of the cell's samples."""
    lines = np.full((geo.n_cells, 3), np.nan)
    walls = np.zeros(geo.shape, bool)
    segs, _ = course.segments(which)
    dx, dy = segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1]
    length = np.hypot(dx, dy)
    keep = length > 1e-9
    segs, dx, dy, length = segs[keep], dx[keep], dy[keep], length[keep]
    if len(segs) == 0:
        return lines, walls
    res = geo.resolution
    r = course_raster(course, geo, which)
    ry, rx = r.occupied.shape
    na, nb = -dy / length, dx / length
    px, py = sample_segments(segs, res / 8.0)
    per_seg = np.maximum(2, np.ceil(length / (res / 8.0)).astype(np.int64) + 1)   # as sample_segments
    seg_of = np.repeat(np.arange(len(segs)), per_seg)
    # the outline's samples on the raster (as rasterize), moved onto the grid; then the samples
    # moved by +-reach across the wall, straight onto the grid
    ix = np.clip(np.floor((px - r.origin[0]) / res).astype(np.int64), 0, rx - 1)
    iy = np.clip(np.floor((py - r.origin[1]) / res).astype(np.int64), 0, ry - 1)
    ix = [ix + int(round((r.origin[0] - geo.x0) / res))]
    iy = [iy + int(round((r.origin[1] - geo.y0) / res))]
    for side in (-1.0, 1.0) if reach > 0 else ():
        ix.append(np.floor((px + side * reach * res * na[seg_of] - geo.x0) / res).astype(np.int64))
        iy.append(np.floor((py + side * reach * res * nb[seg_of] - geo.y0) / res).astype(np.int64))
    ix, iy = np.concatenate(ix), np.concatenate(iy)
    seg_of = np.tile(seg_of, len(ix) // len(seg_of))
    ok = (ix >= 0) & (iy >= 0) & (ix < geo.nx) & (iy < geo.ny)
    cell = iy[ok] * geo.nx + ix[ok]
    walls.ravel()[cell] = True
    pair, count = np.unique(cell * len(segs) + seg_of[ok], return_counts=True)
    pc, ps = pair // len(segs), pair % len(segs)
    # the dominant segment of each cell: pairs sorted by cell, then by count (largest first)
    order = np.lexsort((-count, pc))
    pc, ps = pc[order], ps[order]
    first = np.ones(len(pc), bool)
    first[1:] = pc[1:] != pc[:-1]
    dom = ps[first][np.cumsum(first) - 1]
    turn = np.abs(na[ps] * na[dom] + nb[ps] * nb[dom]) < math.cos(math.radians(max_turn_deg))
    corner = np.zeros(geo.n_cells, bool)
    corner[pc[turn]] = True
    cells, s = pc[first], ps[first]
    good = ~corner[cells]
    cells, s = cells[good], s[good]
    lines[cells, 0] = na[s]
    lines[cells, 1] = nb[s]
    lines[cells, 2] = na[s] * segs[s, 0] + nb[s] * segs[s, 1]
    return lines, walls
