"""Numba kernels: a short ring buffer of the true pose over time, for sensors sampled in the past.

``hist`` is a ``(H + 1, 4) float64`` array: row 0 holds ``[count, next_write_row, 0, 0]``,
rows 1..H hold ``[t, x, y, theta]`` (s, m, m, rad). The IR model samples the pose at each
25 Hz refresh (up to ~60 ms before a read), the sonar model at each firing.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from fastmap_cli.kinematics import wrap_angle_nb


def new_history(capacity: int = 128) -> np.ndarray:
    return np.zeros((capacity + 1, 4), dtype=np.float64)


@njit(cache=True)
def push(hist, t, x, y, th):
    cap = hist.shape[0] - 1
    w = int(hist[0, 1])
    hist[1 + w, 0] = t
    hist[1 + w, 1] = x
    hist[1 + w, 2] = y
    hist[1 + w, 3] = th
    hist[0, 1] = (w + 1) % cap
    if hist[0, 0] < cap:
        hist[0, 0] += 1


@njit(cache=True)
def pose_at(hist, t):
    """Pose at time ``t`` (linear interpolation; clamped to the buffer's time span)."""
    cap = hist.shape[0] - 1
    n = int(hist[0, 0])
    w = int(hist[0, 1])
    newest = 1 + (w - 1) % cap
    if n == 0:
        return 0.0, 0.0, 0.0
    if t >= hist[newest, 0] or n == 1:
        return hist[newest, 1], hist[newest, 2], hist[newest, 3]
    later = newest
    for j in range(1, n):
        r = 1 + (w - 1 - j) % cap
        if hist[r, 0] <= t:
            t0 = hist[r, 0]
            t1 = hist[later, 0]
            f = 0.0 if t1 <= t0 else (t - t0) / (t1 - t0)
            dth = wrap_angle_nb(hist[later, 3] - hist[r, 3])
            return (hist[r, 1] + f * (hist[later, 1] - hist[r, 1]),
                    hist[r, 2] + f * (hist[later, 2] - hist[r, 2]),
                    wrap_angle_nb(hist[r, 3] + f * dth))
        later = r
    return hist[later, 1], hist[later, 2], hist[later, 3]
