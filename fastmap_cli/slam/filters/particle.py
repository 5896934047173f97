"""The particle filter around a DP-SLAM map: propose, weigh, resample, write.

One ``step(iteration)`` is three calls: the motion model proposes poses, the map scores
them, resampling picks the next particles and the map writes their readings.

Two configurations (``params.FilterParams``):

- ``resample="ess"``, ``candidates=1`` (the flat filter of the thesis): each particle moves
  once, weights accumulate, and low-variance resampling runs when the effective sample size
  drops below ``resample_ess * N``.
- ``candidates=K`` (DP-SLAM, ``low.c``): K N candidate poses are drawn from the particles
  (a particle proposes as many as its weight earned it) and scored, each in its parent's
  map; with ``resample="distinct"`` the next N particles are drawn until N distinct
  candidates are chosen, and the draws are the next iteration's proposals; with "ess" N
  are resampled from the K N candidates every iteration (systematic).

Each iteration reports the ESS and how many particles of the previous generation have at
least one child ("distinct parents").
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from fastmap_cli.slam.filters.resampling import (
    draw_distinct,
    effective_sample_size,
    log_normalise,
    low_variance_resample,
)
from fastmap_cli.slam.models import observation as ob
from fastmap_cli.slam.params import FilterParams


def quick_beams(beams: np.ndarray, window: float) -> np.ndarray:
    """The line readings of ``beams`` (B, BEAM_FIELDS) cut to their last ``window`` m.

    A line starts at its mount and points along its yaw in the robot frame, so moving its
    start ``r - window`` along itself (and shortening the range to match) is the same for
    every pose: the quick score reads only the cells around the measured end point.
    """
    lines = beams[beams[:, ob.B_KIND] == ob.KIND_LINE].copy()
    shift = np.maximum(lines[:, ob.B_RANGE] - window, 0.0)
    lines[:, ob.B_MX] += shift * np.cos(lines[:, ob.B_YAW])
    lines[:, ob.B_MY] += shift * np.sin(lines[:, ob.B_YAW])
    lines[:, ob.B_RANGE] -= shift
    return lines


@dataclass
class StepStats:
    ess: float
    distinct_parents: int
    resampled: bool
    best: int                 # index (after the step) of the particle that was best
    best_pose: np.ndarray     # (3,)
    best_log_weight: float
    seconds: float
    candidates: int = 0       # poses scored this iteration
    underflow: bool = False   # no scored pose had a finite likelihood


class ParticleFilter:
    """N particles (poses + log weights) whose maps live in ``dpmap`` (Shared or Naive).

    ``motion`` proposes poses: ``motion.sample(poses (M, 3), iteration, rng, drift) -> (end
    poses (M, 3), slot poses (M, S, 3))`` (``motion.OmniMotion``, ``odometry.OdometryMotion``);
    ``motion.initial_drift(N, rng)`` gives each particle its own motion calibration (or None).
    """

    def __init__(self, dpmap, start_pose, rng: np.random.Generator, motion, filter_params: FilterParams,
                 keep_history: bool = True, keep_slots: bool = False):
        self.map = dpmap
        self.n = dpmap.n
        self.poses = np.tile(np.asarray(start_pose, np.float64), (self.n, 1))
        self.logw = np.full(self.n, -np.log(self.n))
        self.rng = rng
        self.motion = motion
        self.fp = filter_params
        k = int(filter_params.candidates)
        self.candidates = k
        self.children = np.full(self.n, k, np.int64)   # proposals per particle (candidate mode)
        # (N, D) per-particle motion calibration, or None (a motion set later, as the high level's, has none)
        self.drift = None if motion is None else motion.initial_drift(self.n, rng)
        self.keep_history = keep_history
        self.hist_poses: list[np.ndarray] = []
        self.hist_parent: list[np.ndarray] = []
        self.keep_slots = keep_slots                     # also keep the survivors' slot poses (``path``)
        self.hist_slots: list[np.ndarray] = []
        self.motion_s = 0.0                              # seconds spent proposing poses so far

    @property
    def flat(self) -> bool:
        return self.candidates == 1 and self.fp.resample == "ess"

    def step(self, it) -> StepStats:
        """One iteration (an ``inputs.Iteration``): propose, weigh, resample, write, prune."""
        t0 = time.perf_counter()
        if self.flat:
            parents = None
            drift = self.drift
            new_poses, slots = self.motion.sample(self.poses, it, self.rng, drift)
        else:
            parents = np.repeat(np.arange(self.n), self.children)
            drift = None if self.drift is None else self.drift[parents]
            new_poses, slots = self.motion.sample(self.poses[parents], it, self.rng, drift)
        self.motion_s += time.perf_counter() - t0
        # the proposal's importance weights, when it is not the motion model itself
        correction = getattr(self.motion, "log_correction", None)
        power = self.fp.likelihood_power
        if parents is not None and self.fp.cull > 0:
            keep = self._quick_survivors(slots, it.beams, parents, power)
            if keep is not None:
                parents, new_poses, slots = parents[keep], new_poses[keep], slots[keep]
                drift = None if drift is None else drift[keep]
                correction = None if correction is None else correction[keep]
        loglik, best_line, inlier = self.map.evaluate(slots, it.beams, parents)
        underflow = not np.isfinite(np.max(loglik, initial=-np.inf)) if len(it.beams) else False
        if parents is None:
            logw = self.logw + power * loglik
        else:
            # a particle's weight is in how many candidates it proposed
            logw = power * loglik
        logw = log_normalise(logw if correction is None else logw + correction)
        ess = effective_sample_size(logw)
        best_c = int(np.argmax(logw))
        best_lw = float(logw[best_c])
        if parents is None and ess >= self.fp.resample_ess * self.n:
            idx = np.arange(self.n, dtype=np.int64)
            new_logw = logw
            resampled = False
        elif self.fp.resample == "distinct":
            idx, self.children = draw_distinct(logw, self.n, self.candidates * self.n, self.rng)
            new_logw = log_normalise(np.log(np.maximum(self.children, 1e-300)))
            resampled = True
        else:
            idx = low_variance_resample(logw, self.rng, self.n)
            new_logw = np.full(self.n, -np.log(self.n))
            resampled = True
        self.map.commit(idx, slots, it.beams, best_line, inlier, parents)
        parent_of = idx if parents is None else parents[idx]
        distinct = int(len(np.unique(parent_of)))
        self.poses = new_poses[idx]
        if drift is not None:
            self.drift = drift[idx]
        self.logw = new_logw
        pos = np.flatnonzero(idx == best_c)
        best_new = int(pos[0]) if len(pos) else int(np.argmax(self.logw))
        if self.keep_history:
            self.hist_poses.append(self.poses.astype(np.float32))
            self.hist_parent.append(parent_of.astype(np.int32))
            if self.keep_slots:
                self.hist_slots.append(slots[idx].astype(np.float64))
        return StepStats(ess=ess, distinct_parents=distinct, resampled=resampled, best=best_new,
                         best_pose=new_poses[best_c].copy(), best_log_weight=best_lw,
                         seconds=time.perf_counter() - t0, candidates=len(new_poses),
                         underflow=underflow)

    def _quick_survivors(self, slots, beams, parents, power) -> np.ndarray | None:
        """Indices of the candidates whose quick score is within ``cull`` of the best (DP-SLAM's
        QuickScore pass), at least N of them; None when there are no lines to score quickly."""
        quick = quick_beams(beams, self.fp.cull_window)
        if len(quick) == 0:
            return None
        ql, _, _ = self.map.evaluate(slots, quick, parents)
        ql = power * ql
        keep = np.flatnonzero(ql >= np.max(ql) - self.fp.cull)
        if len(keep) < self.n:
            # N distinct particles must come out of resampling: keep the N quickest
            keep = np.sort(np.argsort(-ql, kind="stable")[: self.n])
        return keep

    def best_index(self) -> int:
        return int(np.argmax(self.logw))

    def path(self, j: int) -> np.ndarray:
        """(sum of S, 3) slot poses of particle j's ancestors, step after step (``keep_slots``)."""
        parts = []
        for t in range(len(self.hist_slots) - 1, -1, -1):
            parts.append(self.hist_slots[t][j])
            j = int(self.hist_parent[t][j])
        return np.concatenate(parts[::-1]) if parts else np.zeros((0, 3))

    def lineage(self, j: int) -> np.ndarray:
        """(K, 3) poses of particle j's ancestors at every iteration (its own at the end)."""
        k = len(self.hist_poses)
        out = np.empty((k, 3))
        for t in range(k - 1, -1, -1):
            out[t] = self.hist_poses[t][j]
            j = int(self.hist_parent[t][j])
        return out
