"""Numba kernels of the Devantech SRF04 sonar model (thesis 2.3; parameters in params.SimSonarParams).

``p`` is the packed parameter array (:func:`fastmap_cli.devices.sim.params.pack_sonar`),
``mtab`` the per-material table (see ir_model). Distances in metres, times in seconds.
"""

from __future__ import annotations

import math

from numba import njit

from fastmap_cli.devices.sim import params as P
from fastmap_cli.devices.sim.geometry import (
    faces_point,
    incidence_cos,
    point_segment_distance,
    ray_cast_groups,
    reflect,
)
from fastmap_cli.devices.sim.rng import normal, uniform


@njit(cache=True)
def cone_reach(alpha, p):
    """Reach (m) of the cone at off-axis angle ``alpha`` (rad): max_range cos(pi/2 a/A)^q."""
    a = abs(alpha)
    A = p[P.US_HALF_ANGLE]
    if a >= A:
        return 0.0
    return p[P.US_MAX_RANGE] * math.cos(0.5 * math.pi * a / A) ** p[P.US_CONE_EXP]


@njit(cache=True)
def _clip(t0, t1, f0, f1):
    """Clip [t0, t1] to where the linear function f (f(0)=f0, f(1)=f1) is >= 0."""
    if f0 >= 0.0 and f1 >= 0.0:
        return t0, t1
    if f0 < 0.0 and f1 < 0.0:
        return 1.0, 0.0
    tc = f0 / (f0 - f1)
    if f0 < 0.0:
        return max(t0, tc), t1
    return t0, min(t1, tc)


@njit(cache=True)
def _side_min(d_perp, alpha_f, side, b_from, b_to, inc_lim, best, p):
    """Nearest valid point marching along a line from angle ``b_from`` to ``b_to``.

    Points of the line are indexed by beta, the angle between the ray to them and the
    line's normal (so beta is also their incidence angle): distance ``d_perp / cos(beta)``,
    off-axis angle ``alpha_f + side * beta``. |beta| grows from ``b_from`` to ``b_to``, so
    distance and incidence only grow: the first valid point is the nearest one.
    """
    step = p[P.US_ANGLE_STEP]
    R0 = p[P.US_MAX_RANGE]
    span = abs(b_to - b_from)
    n = int(span / step) + 1
    direction = 1.0 if b_to >= b_from else -1.0
    b_prev = b_from
    for j in range(n + 1):
        b = b_from + direction * min(j * step, span)
        if abs(b) > inc_lim:
            return best
        d = d_perp / math.cos(b)
        if d >= best or d > R0:
            return best
        if d <= cone_reach(alpha_f + side * b, p):
            if j > 0:
                # Refine the boundary between the last invalid sample and this valid one.
                lo = b_prev
                hi = b
                for _ in range(8):
                    mid = 0.5 * (lo + hi)
                    if d_perp / math.cos(mid) <= cone_reach(alpha_f + side * mid, p):
                        hi = mid
                    else:
                        lo = mid
                d = d_perp / math.cos(hi)
            return min(d, best)
        b_prev = b
    return best


@njit(cache=True)
def direct_echo(sx, sy, phi, segs, groups, mats, mtab, p):
    """Distance (m) of the nearest surface point in the cone that echoes back, ``inf`` if none.

    A point counts when it is within the cone's reach at its off-axis angle and (with
    ``specular``) its incidence is below its material's ``sonar_specular_max_incidence``.
    Each segment is clipped to the cone's wedge; from the foot of the perpendicular outward
    (distance and incidence grow monotonically) the first valid point, sampled every
    ``angle_step`` as seen from the sensor, is the segment's echo.
    """
    A = p[P.US_HALF_ANGLE]
    R0 = p[P.US_MAX_RANGE]
    if p[P.US_CONE] <= 0.0:
        s, k = ray_cast_groups(sx, sy, math.cos(phi), math.sin(phi), segs, groups, R0, -1)
        if k < 0:
            return math.inf
        if p[P.US_SPECULAR] > 0.0 and incidence_cos(math.cos(phi), math.sin(phi), segs, k) < math.cos(mtab[mats[k], 3]):
            return math.inf
        return s
    ax = math.cos(phi)
    ay = math.sin(phi)
    rx = math.cos(phi - A)
    ry = math.sin(phi - A)
    lx = math.cos(phi + A)
    ly = math.sin(phi + A)
    best = math.inf
    for g in range(groups.shape[0]):
        # Skip objects beyond reach or outside the wedge.
        gx = groups[g, 2] - sx
        gy = groups[g, 3] - sy
        gr = groups[g, 4]
        gd = math.hypot(gx, gy)
        if gd - gr >= min(best, R0):
            continue
        if gd > gr:
            ga = abs(math.atan2(ax * gy - ay * gx, ax * gx + ay * gy))
            if ga - math.asin(gr / gd) > A:
                continue
        best = _group_min(sx, sy, ax, ay, rx, ry, lx, ly, segs, groups, g, mats, mtab, p, best)
    return best


@njit(cache=True)
def _group_min(sx, sy, ax, ay, rx, ry, lx, ly, segs, groups, g, mats, mtab, p, best):
    R0 = p[P.US_MAX_RANGE]
    orient = groups[g, 5]
    for k in range(int(groups[g, 0]), int(groups[g, 1])):
        if not faces_point(segs, k, orient, sx, sy):
            continue
        if point_segment_distance(sx, sy, segs, k) >= min(best, R0):
            continue
        px = segs[k, 0] - sx
        py = segs[k, 1] - sy
        ex = segs[k, 2] - segs[k, 0]
        ey = segs[k, 3] - segs[k, 1]
        # Inside the wedge: cross(right, v) >= 0 and cross(v, left) >= 0, linear in t.
        t0, t1 = _clip(0.0, 1.0, rx * py - ry * px, rx * (py + ey) - ry * (px + ex))
        if t0 > t1:
            continue
        t0, t1 = _clip(t0, t1, px * ly - py * lx, (px + ex) * ly - (py + ey) * lx)
        if t0 > t1:
            continue
        el = math.hypot(ex, ey)
        if el < 1e-12:
            continue
        ux = ex / el
        uy = ey / el
        inc_lim = 0.5 * math.pi
        if p[P.US_SPECULAR] > 0.0:
            inc_lim = mtab[mats[k], 3]
        tf = -(px * ux + py * uy) / el
        fx = px + tf * ex  # foot of the perpendicular, relative to the sensor
        fy = py + tf * ey
        d_perp = math.hypot(fx, fy)
        if d_perp < 1e-9:
            continue  # the sensor lies on the segment's line: seen edge-on
        alpha_f = math.atan2(ax * fy - ay * fx, ax * fx + ay * fy)
        side = 1.0 if fx * uy - fy * ux > 0.0 else -1.0
        b0 = math.atan2((t0 - tf) * el, d_perp)
        b1 = math.atan2((t1 - tf) * el, d_perp)
        if b0 <= 0.0 <= b1:
            best = _side_min(d_perp, alpha_f, side, 0.0, b1, inc_lim, best, p)
            best = _side_min(d_perp, alpha_f, side, 0.0, b0, inc_lim, best, p)
        elif b0 > 0.0:
            best = _side_min(d_perp, alpha_f, side, b0, b1, inc_lim, best, p)
        else:
            best = _side_min(d_perp, alpha_f, side, b1, b0, inc_lim, best, p)
    return best


@njit(cache=True)
def multipath_echo(sx, sy, phi, segs, groups, mats, mtab, p):
    """Range (path / 2, m) of an echo that bounced off a specular surface on its way, ``inf`` if none.

    Rays at 0 and +-A/3 off axis: where the first surface hit (within reach) reflects the
    burst away, the mirrored ray is followed to the next surface, which returns it along the
    same path: range = d1 + d2 (<= max_range).
    """
    A = p[P.US_HALF_ANGLE]
    R0 = p[P.US_MAX_RANGE]
    best = math.inf
    for j in range(3):
        alpha = (j - 1) * A / 3.0
        if p[P.US_CONE] <= 0.0 and j != 1:
            continue
        reach = cone_reach(alpha, p) if p[P.US_CONE] > 0.0 else R0
        dx = math.cos(phi + alpha)
        dy = math.sin(phi + alpha)
        s1, k1 = ray_cast_groups(sx, sy, dx, dy, segs, groups, reach, -1)
        if k1 < 0:
            continue
        if incidence_cos(dx, dy, segs, k1) >= math.cos(mtab[mats[k1], 3]):
            continue  # this surface echoes directly
        rx, ry = reflect(dx, dy, segs, k1)
        hx = sx + s1 * dx
        hy = sy + s1 * dy
        s2, k2 = ray_cast_groups(hx, hy, rx, ry, segs, groups, R0 - s1, k1)
        if k2 < 0:
            continue
        if s1 + s2 < best:
            best = s1 + s2
    return best


@njit(cache=True)
def fire(sx, sy, phi, segs, groups, mats, mtab, p, rng, since_neighbour):
    """One sonar firing: ``(ticks, echo_time_s)``; ticks 0 = time-out.

    ``since_neighbour``: how long ago (s) the previously fired sonar fired. Within
    ``crosstalk_window`` its burst is still echoing off distant surfaces: with
    ``crosstalk_prob`` this sonar hears one of those echoes, at a time uniform in
    ``(0, crosstalk_window - since_neighbour)``, if it comes before its own echo.
    """
    c = p[P.US_SOUND]
    d = direct_echo(sx, sy, phi, segs, groups, mats, mtab, p)
    if p[P.US_SPECULAR] > 0.0 and p[P.US_MULTIPATH] > 0.0:
        u = uniform(rng)
        if u < p[P.US_MULTIPATH_PROB]:
            m = multipath_echo(sx, sy, phi, segs, groups, mats, mtab, p)
            if m < d:
                d = m
    if d < math.inf:
        if p[P.US_RANGE_NOISE] > 0.0:
            d = d + p[P.US_RANGE_SIGMA] * normal(rng)
        if d < p[P.US_MIN_RANGE]:
            d = p[P.US_MIN_RANGE]
        if d > p[P.US_MAX_RANGE]:
            d = math.inf
    t_echo = 0.0 if d == math.inf else 2.0 * d / c
    window = p[P.US_CROSSTALK_WINDOW]
    if p[P.US_CROSSTALK] > 0.0 and since_neighbour < window - 1e-9:
        u = uniform(rng)
        heard = uniform(rng) * (window - since_neighbour)
        if u < p[P.US_CROSSTALK_PROB] and heard > 0.0 and (t_echo == 0.0 or heard < t_echo):
            t_echo = heard
    if p[P.US_OUTLIERS] > 0.0:
        u = uniform(rng)
        if u < p[P.US_OUTLIER_RATE]:
            r = p[P.US_MIN_RANGE] + uniform(rng) * (p[P.US_MAX_RANGE] - p[P.US_MIN_RANGE])
            t_echo = 2.0 * r / c
    if t_echo == 0.0:
        return 0, 0.0
    ticks = int(math.floor(t_echo / p[P.US_TICK] + p[P.US_TICK_PHASE] + 1e-9))
    if ticks * p[P.US_TICK] >= p[P.US_TIMEOUT] - 1e-9:
        return 0, 0.0       # no echo before the line was high for the whole time-out: the firmware reports 0
    return ticks, t_echo
