"""Course geometry: point/segment helpers, :func:`sample_segments`, :func:`changes_between`,
and :func:`rasterize` with its result :class:`Raster`.

Plain array code on outline segments ``(M, 4) [x0, y0, x1, y1]`` and polygons ``(P, 2)``;
it imports nothing from the model at run time (the model's methods call into it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from fastmap_cli.errors import UserError

if TYPE_CHECKING:
    from fastmap_cli.course.model import Course, CourseObject


@dataclass
class Raster:
    """A course drawn on a grid: index ``[iy, ix]``, row 0 at the bottom (y up).

    ``occupied``: cells crossed by an object's outline (the surfaces sensors can hit).
    ``inside``: cells whose centre is inside a closed object and that are not ``occupied``
    (never observable). ``origin`` = (x0, y0) of cell (0, 0)'s lower-left corner (m).
    """

    occupied: np.ndarray
    inside: np.ndarray
    origin: tuple[float, float]
    resolution: float

    @property
    def shape(self) -> tuple[int, int]:
        return self.occupied.shape


def _owner_of_segment(objects: list[CourseObject], k: int) -> CourseObject:
    n = 0
    for o in objects:
        n += len(o.segments())
        if k < n:
            return o
    raise IndexError(k)


def _point_segment_distance(p: np.ndarray, segs: np.ndarray) -> np.ndarray:
    """Distances (M,) from point p (2,) to segments (M, 4)."""
    a, b = segs[:, :2], segs[:, 2:]
    ab = b - a
    denom = np.maximum((ab * ab).sum(axis=1), 1e-300)
    t = np.clip(((p - a) * ab).sum(axis=1) / denom, 0.0, 1.0)
    q = a + t[:, None] * ab
    return np.hypot(*(p - q).T)


def _points_in_polygon(xy: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Even-odd rule: mask (N,) of points (N, 2) inside polygon (P, 2) (vectorised over points)."""
    x, y = xy[:, 0][:, None], xy[:, 1][:, None]
    x0, y0 = poly[:, 0][None, :], poly[:, 1][None, :]
    x1, y1 = np.roll(poly[:, 0], -1)[None, :], np.roll(poly[:, 1], -1)[None, :]
    crosses = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return (crosses & (x < xc)).sum(axis=1) % 2 == 1


def rasterize(course: Course, resolution: float, which: str = "truth", origin=None) -> Raster:
    """Draw the course's objects on a grid covering ``course.world`` (see :class:`Raster`);
    ``origin`` (x, y) m: the grid's lower-left corner, at or below the world's (default: the world's)."""
    if not resolution > 0:
        raise UserError("--resolution", f"must be > 0 (got {resolution})")
    x0, y0, x1, y1 = course.world
    if origin is not None:
        x0, y0 = float(origin[0]), float(origin[1])
    nx = int(math.ceil((x1 - x0) / resolution - 1e-9))
    ny = int(math.ceil((y1 - y0) / resolution - 1e-9))
    occupied = np.zeros((ny, nx), dtype=bool)
    inside = np.zeros((ny, nx), dtype=bool)
    objects = course.objects_of(which)
    segs, _ = course.segments(which)
    if len(segs):
        # Sample every segment densely (step res/8) and mark the cells the samples fall in.
        px, py = sample_segments(segs, resolution / 8.0)
        ix = np.clip(np.floor((px - x0) / resolution).astype(np.int64), 0, nx - 1)
        iy = np.clip(np.floor((py - y0) / resolution).astype(np.int64), 0, ny - 1)
        occupied[iy, ix] = True
    cx = x0 + (np.arange(nx) + 0.5) * resolution
    cy = y0 + (np.arange(ny) + 0.5) * resolution
    for obj in objects:
        if not obj.is_closed or obj.id == "world_border":
            continue
        v = obj.vertices()
        # Only test the cells of the object's bounding box.
        jx = np.nonzero((cx >= v[:, 0].min()) & (cx <= v[:, 0].max()))[0]
        jy = np.nonzero((cy >= v[:, 1].min()) & (cy <= v[:, 1].max()))[0]
        if len(jx) == 0 or len(jy) == 0:
            continue
        gx, gy = np.meshgrid(cx[jx], cy[jy])
        mask = _points_in_polygon(np.stack([gx.ravel(), gy.ravel()], axis=1), v).reshape(len(jy), len(jx))
        inside[np.ix_(jy, jx)] |= mask
    inside &= ~occupied
    return Raster(occupied=occupied, inside=inside, origin=(x0, y0), resolution=float(resolution))


def changes_between(truth_objects, prior_objects) -> list[tuple[str, str, CourseObject | None, CourseObject | None]]:
    """``[(id, "moved"|"removed"|"added", truth_obj, prior_obj)]`` of a prior against the truth."""
    truth = {o.id: o for o in truth_objects}
    prior = {o.id: o for o in prior_objects}
    out = []
    for oid, t in truth.items():
        p = prior.get(oid)
        if p is None:
            out.append((oid, "removed", t, None))
        elif p != t:
            out.append((oid, "moved", t, p))
    for oid, p in prior.items():
        if oid not in truth:
            out.append((oid, "added", None, p))
    return out


def sample_segments(segs: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Points along segments (M, 4) [x0, y0, x1, y1] at most ``step`` m apart, both ends included.

    Returns (px, py), each of shape (P,), segment by segment.
    """
    length = np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1])
    n = np.maximum(2, np.ceil(length / step).astype(np.int64) + 1)
    idx = np.repeat(np.arange(len(segs)), n)
    starts = np.concatenate([[0], np.cumsum(n)[:-1]])
    t = (np.arange(n.sum()) - np.repeat(starts, n)) / np.repeat(n - 1, n)
    px = segs[idx, 0] + t * (segs[idx, 2] - segs[idx, 0])
    py = segs[idx, 1] + t * (segs[idx, 3] - segs[idx, 1])
    return px, py
