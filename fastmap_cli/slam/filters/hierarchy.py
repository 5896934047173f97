"""DP-SLAM 2.0's two levels (Eliazar & Parr 2004): segments mapped low, drift corrected high.

The low level is the particle filter of ``particle``: it maps one segment of ``segment``
iterations from scratch (a fresh shared map, the prior if any), starting at the high
level's best pose. Its surviving lineages are the segment's candidate paths. The high level
is a second particle filter over whole segments with its own shared map: one high-level
step proposes, for each candidate, one of those paths (relative to the segment's start),
turned and shifted as a whole by a small random error (``sigma_xy``, ``sigma_theta``: the
drift that builds up between segments), and scores ALL the segment's readings at the path's
poses in the high-level particle's map. Where the robot comes back to mapped ground, the
paths that fit the old map win: the loop closes at the high level.

``SegmentMotion`` is the high level's motion model; ``relative`` and ``compose`` move paths
between frames. The driver is ``run.run_two_level``.
"""

from __future__ import annotations

import numpy as np

from fastmap_cli.kinematics import wrap_angle


def relative(origin: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """Poses (..., 3) in the frame of ``origin`` (3,)."""
    c, s = np.cos(origin[2]), np.sin(origin[2])
    dx, dy = poses[..., 0] - origin[0], poses[..., 1] - origin[1]
    out = np.empty_like(poses)
    out[..., 0] = c * dx + s * dy
    out[..., 1] = -s * dx + c * dy
    out[..., 2] = wrap_angle(poses[..., 2] - origin[2])
    return out


def compose(frames: np.ndarray, rel: np.ndarray) -> np.ndarray:
    """World poses (M, S, 3) of relative poses rel (M, S, 3) seen from frames (M, 3)."""
    c, s = np.cos(frames[:, None, 2]), np.sin(frames[:, None, 2])
    out = np.empty_like(rel)
    out[..., 0] = frames[:, None, 0] + c * rel[..., 0] - s * rel[..., 1]
    out[..., 1] = frames[:, None, 1] + s * rel[..., 0] + c * rel[..., 1]
    out[..., 2] = wrap_angle(frames[:, None, 2] + rel[..., 2])
    return out


class SegmentMotion:
    """The high level's motion: a low-level path per candidate, with a rigid random error.

    ``paths`` (P, S, 3): the segment's slot poses relative to its start, one row per distinct
    low-level lineage; ``weights`` (P,): how likely the low level found each. The last
    ``n_end`` slots of a path are the poses at the end of each low-level iteration.
    """

    def __init__(self, paths: np.ndarray, weights: np.ndarray, sigma_xy: float, sigma_theta: float):
        self.paths = np.asarray(paths, np.float64)
        w = np.asarray(weights, np.float64)
        self.cum = np.cumsum(w / w.sum())
        self.sigma = np.array([sigma_xy, sigma_xy, sigma_theta])

    def initial_drift(self, n: int, rng: np.random.Generator) -> None:
        return None

    def sample(self, poses: np.ndarray, it, rng: np.random.Generator, drift=None) -> tuple[np.ndarray, np.ndarray]:
        m = len(poses)
        k = np.minimum(np.searchsorted(self.cum, rng.random(m), side="right"), len(self.paths) - 1)
        frames = poses + rng.standard_normal((m, 3)) * self.sigma
        slots = compose(frames, self.paths[k])
        return slots[:, -1].copy(), slots
