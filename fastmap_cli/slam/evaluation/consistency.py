"""Scan consistency: how well a trajectory's scans agree with the map they make together.

Definition (the same for every trajectory, so SLAM and raw odometry are scored fairly):

1. The trajectory's map is built from ALL used laser readings at the trajectory's poses with
   the same DP-SLAM observation model, one particle and no motion noise (``trajectory_map``).
2. The score is the fraction of the used beam endpoints (all scans, projected from the same
   poses) that land within one cell (the 3 x 3 neighbourhood) of a cell whose final
   occupancy is above ``threshold``.

Scans that agree pile their stops into the same wall cells, which stay occupied. Scans from
a wrong pose put their endpoints where other scans saw free space (their beams passed
through), so those cells end up free and the endpoints do not count: doubled or smeared
walls and an unclosed loop lower the score. 1.0 = every endpoint on a wall of the map.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from fastmap_cli.slam.sharedmap import occupancy
from fastmap_cli.slam.sharedmap.dpmap import GridGeometry, SharedMap


def trajectory_map(poses: np.ndarray, beams_per_scan: list[np.ndarray], geo: GridGeometry,
                   model: np.ndarray) -> np.ndarray:
    """Occupancy (ny, nx) of the map written by one particle at poses (K, 3), scan k at poses[k]."""
    m = SharedMap(1, geo, model)
    m.write_path(np.asarray(poses, np.float64)[:, None, :], beams_per_scan)
    return occupancy.particle_occupancy(m, 0)


def endpoint_score(occ: np.ndarray, geo: GridGeometry, points: np.ndarray, threshold: float = 0.5) -> float:
    """Fraction of points (M, 2) m within one cell of an occupied cell (occ > threshold)."""
    if len(points) == 0:
        return float("nan")
    occupied = np.nan_to_num(np.asarray(occ, np.float64), nan=0.0) > threshold
    return float(_near(occupied, geo, points).mean())


def scan_consistency(poses: np.ndarray, beams_per_scan: list[np.ndarray], points: np.ndarray,
                     geo: GridGeometry, model: np.ndarray, threshold: float = 0.5) -> tuple[float, np.ndarray]:
    """(score, the trajectory's occupancy map): see the module docstring."""
    occ = trajectory_map(poses, beams_per_scan, geo, model)
    return endpoint_score(occ, geo, points, threshold), occ


def passes_over_start(k: int, tail: float = 0.08) -> tuple[np.ndarray, np.ndarray] | None:
    """Iteration indices of the first and the last pass of a run of k iterations that ends
    where it began (a loop, as loop5): the first and the last ``tail`` of the iterations
    (at least 10 each). The same indices for every trajectory of a log, so that SLAM and
    odometry are compared on the same scans. None for runs too short to have two passes.
    """
    n = max(10, int(round(tail * k)))
    if k < 3 * n:
        return None
    return np.arange(n), np.arange(k - n, k)


def loop_closure(poses: np.ndarray, beams_per_scan: list[np.ndarray], endpoints_of, geo: GridGeometry,
                 model: np.ndarray, threshold: float = 0.5, search_m: float = 1.0, search_deg: float = 10.0) -> dict:
    """How well a trajectory closes its loop: the last pass over the start against the first.

    The map written from the first pass's scans alone (at the trajectory's poses) is the
    reference; the last pass's endpoints (``endpoints_of(indices) -> (M, 2)`` m) are scored
    against it where it is known (``closure_score``, as ``endpoint_score``). Then the last
    pass is shifted rigidly (within ``search_m`` m and ``search_deg`` degrees, about its
    centroid) to where it fits the first pass best: ``closure_offset_m`` and
    ``closure_offset_deg`` are that shift, how far apart the estimate places the two passes
    (0 for a closed loop with single walls). ``closure_along_m`` and ``closure_across_m``
    split the shift along and across the last pass's mean heading: across a corridor it
    doubles the walls; along one it is often ambiguous (parallel walls fit at any shift,
    only doors and corners tell). Empty dict when the path has no such passes.
    """
    passes = passes_over_start(len(poses))
    if passes is None:
        return {}
    first, last = passes
    occ = trajectory_map(poses[first], [beams_per_scan[k] for k in first], geo, model)
    pts = endpoints_of(last)
    known = _near(np.isfinite(occ), geo, pts)
    pts = pts[known]
    if len(pts) == 0:
        return {}
    near = _near_mask(np.nan_to_num(occ, nan=0.0) > threshold)
    c = pts.mean(axis=0)
    rel = pts - c

    def search(best, xs, ys, ths):
        scores = shifted_scores(near, geo, c, rel, xs, ys, ths)
        for a, dth in enumerate(ths):
            for i, dx in enumerate(xs):
                for k, dy in enumerate(ys):
                    s = scores[a, i, k]
                    # ties keep the smaller shift
                    tie = abs(s - best[0]) <= 1e-12 and math.hypot(dx, dy) < math.hypot(best[1], best[2])
                    if s > best[0] + 1e-12 or tie:
                        best = (s, dx, dy, dth)
        return best

    zero = np.zeros(1)
    at_zero = shifted_scores(near, geo, c, rel, zero, zero, zero)[0, 0, 0]
    coarse = 2 * geo.resolution
    shifts = np.arange(-search_m, search_m + 1e-9, coarse)
    best = search((at_zero, 0.0, 0.0, 0.0), shifts, shifts,
                  np.radians(np.arange(-search_deg, search_deg + 1e-9, 1.0)))
    fine = np.arange(-coarse, coarse + 1e-9, geo.resolution / 2)
    best = search(best, best[1] + fine, best[2] + fine, best[3] + np.radians(np.arange(-1.0, 1.0 + 1e-9, 0.25)))
    h = math.atan2(np.sin(poses[last, 2]).mean(), np.cos(poses[last, 2]).mean())
    return {"closure_score": at_zero, "closure_best_score": best[0],
            "closure_offset_m": float(math.hypot(best[1], best[2])), "closure_offset_deg": float(math.degrees(best[3])),
            "closure_along_m": float(best[1] * math.cos(h) + best[2] * math.sin(h)),
            "closure_across_m": float(-best[1] * math.sin(h) + best[2] * math.cos(h)),
            "closure_first_pass": [int(first[0]), int(first[-1])], "closure_last_pass": [int(last[0]), int(last[-1])]}


def shifted_scores(near: np.ndarray, geo: GridGeometry, c: np.ndarray, rel: np.ndarray, xs: np.ndarray,
                   ys: np.ndarray, ths: np.ndarray) -> np.ndarray:
    """(T, X, Y) float64: the fraction of the points c + rel (rel (M, 2) m about c (2,) m),
    turned by ths[t] (rad) about c and moved by (xs[i], ys[k]) (m), that fall on a True cell
    of ``near`` ((ny + 2, nx + 2), ``_near_mask``). Every point's cell comes from the same
    float operations, in the same order, as ``_lookup`` of one shifted copy at a time.
    """
    xs, ys = np.asarray(xs, np.float64), np.asarray(ys, np.float64)
    counts = np.zeros((len(ths), len(xs), len(ys)), np.int64)
    for a, dth in enumerate(ths):
        cs_, sn = np.cos(dth), np.sin(dth)
        qx = (c[0] + xs)[:, None] + cs_ * rel[:, 0] - sn * rel[:, 1]
        qy = (c[1] + ys)[:, None] + sn * rel[:, 0] + cs_ * rel[:, 1]
        ix = np.floor((qx - geo.x0) / geo.resolution).astype(np.int64) + 1
        iy = np.floor((qy - geo.y0) / geo.resolution).astype(np.int64) + 1
        _count_hits(near, ix, iy, counts[a])
    return counts / len(rel)


@njit(cache=True, nogil=True)
def _count_hits(near, ix, iy, out):
    """out[i, k] = how many points j have near[iy[k, j], ix[i, j]] (cells outside near miss).
    near (H, W) bool; ix (X, M), iy (Y, M) int64 cells; out (X, Y) int64."""
    h, w = near.shape
    m = ix.shape[1]
    for i in range(ix.shape[0]):
        for k in range(iy.shape[0]):
            n = 0
            for j in range(m):
                x, y = ix[i, j], iy[k, j]
                if 0 <= x < w and 0 <= y < h and near[y, x]:
                    n += 1
            out[i, k] = n


def _near_mask(mask: np.ndarray) -> np.ndarray:
    ny, nx = mask.shape
    near = np.zeros((ny + 2, nx + 2), bool)
    for dy in (0, 1, 2):
        for dx in (0, 1, 2):
            near[dy:dy + ny, dx:dx + nx] |= mask
    return near


def _lookup(near: np.ndarray, geo: GridGeometry, points: np.ndarray) -> np.ndarray:
    ix = np.floor((points[:, 0] - geo.x0) / geo.resolution).astype(np.int64) + 1
    iy = np.floor((points[:, 1] - geo.y0) / geo.resolution).astype(np.int64) + 1
    inside = (ix >= 0) & (ix < geo.nx + 2) & (iy >= 0) & (iy < geo.ny + 2)
    hit = np.zeros(len(points), bool)
    hit[inside] = near[iy[inside], ix[inside]]
    return hit


def _near(mask: np.ndarray, geo: GridGeometry, points: np.ndarray) -> np.ndarray:
    """Points (M, 2) within one cell of a True cell of mask (ny, nx)."""
    return _lookup(_near_mask(mask), geo, points)
