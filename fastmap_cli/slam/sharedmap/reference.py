"""The naive reference: a full grid per particle (thesis figure 4.1), same maths.

Used by the tests (the shared grid must give bit-identical maps and weights) and by the
benchmark (to measure what the shared grid buys). Resampling copies whole grids, so time
and memory grow with particles x cells.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from fastmap_cli.slam.models import observation as ob
from fastmap_cli.slam.models.scoring import new_bests, score_particle
from fastmap_cli.slam.sharedmap.dp_kernels import max_trace_cells, share_array, write_buffers, write_dense
from fastmap_cli.slam.sharedmap.dpmap import GridGeometry, totals


@njit(cache=True, nogil=True)
def naive_evaluate(od, oh, os_, grid_of, prior, fade_pow, now, grid, slot_poses, beams, model,
                   max_cells, loglik_out, best_out, inlier_out, share_out):
    """Score every pose j against the grid ``grid_of[j]`` (rows of ``od, oh, os_``)."""
    lp = np.zeros(64, np.float64)
    cells = np.empty(max_cells, np.int32)
    seg = np.empty(max_cells, np.float64)
    s_in = np.empty(max_cells, np.float64)
    pd, ph, ps = prior
    bests = new_bests()
    for j in range(grid_of.shape[0]):
        g = grid_of[j]
        loglik_out[j] = score_particle(j, od[g], oh[g], os_[g], pd, ph, ps, fade_pow, now, grid,
                                       slot_poses, beams, model, cells, seg, s_in, lp, bests, best_out,
                                       inlier_out, share_out)


@njit(cache=True, nogil=True)
def naive_insert(od, oh, os_, rows, src, fade_pow, now, grid, slot_poses, beams, best, inlier, share,
                 bufs):
    """Write the readings of scored pose ``src[q]`` into grid ``rows[q]``."""
    for q in range(rows.shape[0]):
        g = rows[q]
        write_dense(src[q], od[g], oh[g], os_[g], fade_pow, now, slot_poses, beams, best, inlier, share,
                    grid, bufs)


class NaiveMap:
    """Same interface as :class:`fastmap_cli.slam.sharedmap.dpmap.SharedMap`, one dense grid each."""

    def __init__(self, n_particles: int, geometry: GridGeometry, model: np.ndarray, *,
                 prior_d: np.ndarray | None = None, prior_h: np.ndarray | None = None,
                 prior_s: np.ndarray | None = None, fade: float = 1.0, **_):
        self.n = int(n_particles)
        self.geo = geometry
        self.model = np.asarray(model, np.float64)
        nc = geometry.n_cells
        self.od = np.zeros((self.n, nc), np.float32)
        self.oh = np.zeros((self.n, nc), np.float32)
        self.os = np.zeros((self.n, nc), np.int32)
        pd = np.zeros(nc, np.float32) if prior_d is None else np.ascontiguousarray(prior_d, np.float32).reshape(nc)
        ph = np.zeros(nc, np.float32) if prior_h is None else np.ascontiguousarray(prior_h, np.float32).reshape(nc)
        ps = np.full((1, 3), np.nan) if prior_s is None else np.ascontiguousarray(prior_s, np.float64).reshape(nc, 3)
        self.prior = (pd, ph, ps)
        self.fade_pow = ob.fade_table(fade)
        self.now = 0
        self._share = np.zeros((1, 1, 1), np.float32)

    def evaluate(self, slot_poses, beams, parents=None):
        geo = self.geo
        m = len(slot_poses)
        grid_of = np.arange(self.n, dtype=np.int64) if parents is None else np.asarray(parents, np.int64)
        loglik = np.zeros(m, np.float64)
        best = np.zeros((m, len(beams)), np.int8)
        inlier = np.ones((m, len(beams)), np.float32)
        self._share = share_array(self.model, m, beams)
        if len(beams):
            naive_evaluate(self.od, self.oh, self.os, grid_of, self.prior, self.fade_pow, np.int32(self.now + 1),
                           geo.kernel_grid(),
                           np.ascontiguousarray(slot_poses, np.float64), np.ascontiguousarray(beams, np.float64),
                           self.model, max_trace_cells(beams, self.model, geo.resolution), loglik, best, inlier,
                           self._share)
        return loglik, best, inlier

    def commit(self, idx, slot_poses, beams, best, inlier, parents=None) -> None:
        self.now += 1
        geo = self.geo
        idx = np.asarray(idx, np.int64)
        if parents is None:
            rows = src = np.unique(idx).astype(np.int64)
        else:
            # every new particle starts from a copy of its parent's grid, then writes its pose's readings
            g = np.asarray(parents, np.int64)[idx]
            self.od, self.oh, self.os = self.od[g], self.oh[g], self.os[g]
            rows, src = np.arange(len(idx), dtype=np.int64), idx
            idx = rows
        if len(beams):
            naive_insert(self.od, self.oh, self.os, rows, src, self.fade_pow, np.int32(self.now), geo.kernel_grid(),
                         np.ascontiguousarray(slot_poses, np.float64),
                         np.ascontiguousarray(beams, np.float64), np.ascontiguousarray(best, np.int8),
                         np.ascontiguousarray(inlier, np.float32), self._share,
                         write_buffers(max_trace_cells(beams, self.model, geo.resolution)))
        if not np.array_equal(idx, np.arange(self.n)):
            self.od = self.od[idx]
            self.oh = self.oh[idx]
            self.os = self.os[idx]

    def observed(self, j: int):
        return self.od[j].copy(), self.oh[j].copy(), self.os[j].copy()

    def cell_values(self, j: int):
        return totals(self.od[j], self.oh[j], self.os[j], self.prior, self.fade_pow, self.now)

    @property
    def tree_nodes(self) -> int:
        return self.n

    @property
    def grid_entries(self) -> int:
        return int(self.od.size)

    def nbytes(self) -> int:
        return int(self.od.nbytes + self.oh.nbytes + self.os.nbytes)

    def check(self) -> list[str]:
        return []
