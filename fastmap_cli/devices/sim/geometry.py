"""Numba kernels: rays and discs against line segments.

Segments are rows ``[x0, y0, x1, y1]`` of a ``(M, 4) float64`` array (metres), as given by
:meth:`fastmap_cli.course.Course.segments`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_EPS = 1e-12


@njit(cache=True)
def ray_cast(ox, oy, dx, dy, segs, max_d, skip):
    """Nearest hit of the ray ``o + s d`` (``d`` a unit vector), ``0 < s <= max_d``.

    Returns ``(s, k)``: distance and segment index, or ``(inf, -1)`` when nothing is hit.
    Segment ``skip`` is ignored (the one a reflected ray starts from; -1 for none).
    """
    best = math.inf
    best_k = -1
    for k in range(segs.shape[0]):
        if k == skip:
            continue
        ax = segs[k, 0]
        ay = segs[k, 1]
        ex = segs[k, 2] - ax
        ey = segs[k, 3] - ay
        den = dx * ey - dy * ex
        if abs(den) < _EPS:
            continue
        wx = ax - ox
        wy = ay - oy
        s = (wx * ey - wy * ex) / den
        if s <= 1e-9 or s > max_d or s >= best:
            continue
        u = (wx * dy - wy * dx) / den
        if u < 0.0 or u > 1.0:
            continue
        best = s
        best_k = k
    return best, best_k


@njit(cache=True)
def incidence_cos(dx, dy, segs, k):
    """|cos| of the angle between unit direction ``d`` and the normal of segment ``k``."""
    ex = segs[k, 2] - segs[k, 0]
    ey = segs[k, 3] - segs[k, 1]
    n = math.hypot(ex, ey)
    if n < _EPS:
        return 1.0
    # normal = (-ey, ex) / n
    return abs(-dx * ey + dy * ex) / n


@njit(cache=True)
def reflect(dx, dy, segs, k):
    """Mirror direction ``d`` in segment ``k`` (unit in, unit out)."""
    ex = segs[k, 2] - segs[k, 0]
    ey = segs[k, 3] - segs[k, 1]
    n = math.hypot(ex, ey)
    nx = -ey / n
    ny = ex / n
    dot = dx * nx + dy * ny
    return dx - 2.0 * dot * nx, dy - 2.0 * dot * ny


@njit(cache=True)
def point_segment_distance(px, py, segs, k):
    ax = segs[k, 0]
    ay = segs[k, 1]
    ex = segs[k, 2] - ax
    ey = segs[k, 3] - ay
    l2 = ex * ex + ey * ey
    t = 0.0
    if l2 > _EPS:
        t = ((px - ax) * ex + (py - ay) * ey) / l2
        if t < 0.0:
            t = 0.0
        elif t > 1.0:
            t = 1.0
    qx = ax + t * ex - px
    qy = ay + t * ey - py
    return math.sqrt(qx * qx + qy * qy)


@njit(cache=True)
def disc_hits(px, py, radius, segs):
    """True when the disc of ``radius`` at ``(px, py)`` overlaps any segment."""
    for k in range(segs.shape[0]):
        # Cheap bounding-box rejection first.
        if min(segs[k, 0], segs[k, 2]) - radius > px or max(segs[k, 0], segs[k, 2]) + radius < px:
            continue
        if min(segs[k, 1], segs[k, 3]) - radius > py or max(segs[k, 1], segs[k, 3]) + radius < py:
            continue
        if point_segment_distance(px, py, segs, k) < radius:
            return True
    return False


# ---------------------------------------------------------------------------- object groups
# ``groups`` (G, 6) float64: per object [first_segment, end_segment, cx, cy, r, orientation]:
# the segments first..end-1 form the object, the disc (cx, cy, r) bounds it and orientation
# is +1 / -1 for a closed counter-clockwise / clockwise outline (its back faces can be skipped:
# the robot is never inside an object) and 0 for an open one.


def build_groups(objects) -> np.ndarray:
    """The groups array for course objects in ``Course.segments`` order."""
    rows = []
    start = 0
    for obj in objects:
        v = obj.vertices()
        n = len(obj.segments())
        c = (v.min(axis=0) + v.max(axis=0)) / 2.0
        r = float(np.hypot(*(v - c).T).max())
        orient = 0.0
        if obj.is_closed and obj.id != "world_border":
            x, y = v[:, 0], v[:, 1]
            area2 = float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
            orient = 1.0 if area2 > 0 else -1.0
        rows.append([start, start + n, c[0], c[1], r + 1e-9, orient])
        start += n
    return np.array(rows, dtype=np.float64).reshape(-1, 6)


@njit(cache=True)
def faces_point(segs, k, orient, px, py):
    """True if segment ``k`` of a closed outline (orientation ``orient``) faces point p."""
    if orient == 0.0:
        return True
    ex = segs[k, 2] - segs[k, 0]
    ey = segs[k, 3] - segs[k, 1]
    # outward normal of a counter-clockwise outline: (ey, -ex)
    return orient * (ey * (px - segs[k, 0]) - ex * (py - segs[k, 1])) > 0.0


@njit(cache=True)
def ray_cast_groups(ox, oy, dx, dy, segs, groups, max_d, skip):
    """:func:`ray_cast` that skips objects whose bounding disc the ray misses, and back faces."""
    best = max_d
    best_k = -1
    for g in range(groups.shape[0]):
        cx = groups[g, 2] - ox
        cy = groups[g, 3] - oy
        r = groups[g, 4]
        along = cx * dx + cy * dy
        if along < -r or along - r > best:
            continue
        if abs(cx * dy - cy * dx) > r:
            continue
        orient = groups[g, 5]
        for k in range(int(groups[g, 0]), int(groups[g, 1])):
            if k == skip or not faces_point(segs, k, orient, ox, oy):
                continue
            ax = segs[k, 0]
            ay = segs[k, 1]
            ex = segs[k, 2] - ax
            ey = segs[k, 3] - ay
            den = dx * ey - dy * ex
            if abs(den) < _EPS:
                continue
            wx = ax - ox
            wy = ay - oy
            s = (wx * ey - wy * ex) / den
            if s <= 1e-9 or s > best:
                continue
            u = (wx * dy - wy * dx) / den
            if u < 0.0 or u > 1.0:
                continue
            best = s
            best_k = k
    if best_k < 0:
        return math.inf, -1
    return best, best_k
