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

import numpy as np

from fastmap_cli.slam import occupancy
from fastmap_cli.slam.dpmap import GridGeometry, SharedMap


def trajectory_map(poses: np.ndarray, beams_per_scan: list[np.ndarray], geo: GridGeometry,
                   model: np.ndarray) -> np.ndarray:
    """Occupancy (ny, nx) of the map written by one particle at poses (K, 3), scan k at poses[k]."""
    m = SharedMap(1, geo, model)
    idx = np.zeros(1, np.int64)
    for k, beams in enumerate(beams_per_scan):
        slots = np.asarray(poses[k], np.float64).reshape(1, 1, 3)
        _, best, inlier = m.evaluate(slots, beams)
        m.commit(idx, slots, beams, best, inlier)
    return occupancy.particle_occupancy(m, 0)


def endpoint_score(occ: np.ndarray, geo: GridGeometry, points: np.ndarray, threshold: float = 0.5) -> float:
    """Fraction of points (M, 2) m within one cell of an occupied cell (occ > threshold)."""
    if len(points) == 0:
        return float("nan")
    occupied = np.nan_to_num(np.asarray(occ, np.float64), nan=0.0) > threshold
    near = np.zeros((geo.ny + 2, geo.nx + 2), bool)
    for dy in (0, 1, 2):
        for dx in (0, 1, 2):
            near[dy:dy + geo.ny, dx:dx + geo.nx] |= occupied
    ix = np.floor((points[:, 0] - geo.x0) / geo.resolution).astype(np.int64) + 1
    iy = np.floor((points[:, 1] - geo.y0) / geo.resolution).astype(np.int64) + 1
    inside = (ix >= 0) & (ix < geo.nx + 2) & (iy >= 0) & (iy < geo.ny + 2)
    hit = np.zeros(len(points), bool)
    hit[inside] = near[iy[inside], ix[inside]]
    return float(hit.mean())


def scan_consistency(poses: np.ndarray, beams_per_scan: list[np.ndarray], points: np.ndarray,
                     geo: GridGeometry, model: np.ndarray, threshold: float = 0.5) -> tuple[float, np.ndarray]:
    """(score, the trajectory's occupancy map): see the module docstring."""
    occ = trajectory_map(poses, beams_per_scan, geo, model)
    return endpoint_score(occ, geo, points, threshold), occ
