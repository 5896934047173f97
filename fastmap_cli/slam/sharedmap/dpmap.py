"""The shared DP-SLAM map as a Python object: tree + grid state, driven by numba kernels.

``SharedMap`` and ``reference.NaiveMap`` offer the same interface, so the filter, the tests
and the benchmark can use either:

- ``evaluate(slot_poses, beams, parents=None) -> (loglik (M,), best (M, B) int8, inlier (M, B)
  float32)``: log likelihoods, the best line of each sonar fan, each reading's inlier weight
  of M scored poses; pose m is scored in the map of particle ``parents[m]`` (default: M = N,
  pose j in particle j's map; candidate over-sampling scores several poses per particle)
- ``commit(idx, slot_poses, beams, best, inlier, parents=None)``: the resampled (sorted)
  indices of the scored poses that become the N new particles; writes their readings and
  prunes
- ``cell_values(j) -> (d, h)``: particle j's dense map, float64 (ny * nx,), prior included
- ``observed(j) -> (obs_d, obs_h, stamp)``: the stored (unfaded) observation values
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numba
import numpy as np

from fastmap_cli.slam.models import observation as ob
from fastmap_cli.slam.models.raytrace import Grid
from fastmap_cli.slam.sharedmap import ancestry as at
from fastmap_cli.slam.sharedmap import dp_kernels as dk
from fastmap_cli.slam.sharedmap import grid as g
from fastmap_cli.slam.sharedmap import threaded


@dataclass(frozen=True)
class GridGeometry:
    """Cell (ix, iy) covers [x0 + ix*res, ...) x [y0 + iy*res, ...); arrays are (ny, nx)."""

    x0: float
    y0: float
    resolution: float
    nx: int
    ny: int

    def __post_init__(self):
        # the kernels are compiled per argument type: an int origin would compile them again
        for name, kind in (("x0", float), ("y0", float), ("resolution", float), ("nx", int), ("ny", int)):
            object.__setattr__(self, name, kind(getattr(self, name)))

    @property
    def origin(self) -> tuple[float, float]:
        return (self.x0, self.y0)

    @property
    def shape(self) -> tuple[int, int]:
        return (self.ny, self.nx)

    @property
    def n_cells(self) -> int:
        return self.nx * self.ny

    def kernel_grid(self) -> Grid:
        """The geometry as the kernels take it."""
        return Grid(self.x0, self.y0, self.resolution, self.nx, self.ny)

    @staticmethod
    def covering(xmin: float, ymin: float, xmax: float, ymax: float, resolution: float) -> "GridGeometry":
        nx = int(np.ceil((xmax - xmin) / resolution - 1e-9))
        ny = int(np.ceil((ymax - ymin) / resolution - 1e-9))
        return GridGeometry(float(xmin), float(ymin), float(resolution), max(nx, 1), max(ny, 1))


class SharedMap:
    """All particles' maps in ONE grid keyed by ancestry node (thesis 4.2, 4.3)."""

    def __init__(self, n_particles: int, geometry: GridGeometry, model: np.ndarray, *,
                 prior_d: np.ndarray | None = None, prior_h: np.ndarray | None = None,
                 prior_s: np.ndarray | None = None,
                 fade: float = 1.0, pool_slots: int | None = None, write_estimate: float = 0.7,
                 threads: int = 1, reserve: float = 1.0):
        """``write_estimate`` scales the estimate of the cells one survivor writes, which sizes
        a fresh node's table and decides which nodes the writing walk lays (``walk``).
        ``threads`` > 1 scores and writes on that many threads (``threaded``; the same
        results as one thread, bit for bit); ``reserve`` scales their writing tables' first
        sizes (``threaded.insert``). ``prior_d, prior_h`` (ny * nx,) are the prior evidence
        (``prior.prior_arrays``), ``prior_s`` (ny * nx, 3) the prior walls' lines that scoring
        uses (``prior.prior_surfaces``; None: not used)."""
        self.n = int(n_particles)
        self.threads = max(1, int(threads))
        self.reserve = float(reserve)
        self.min_parallel_cells = PARALLEL_MIN_CELLS   # the warm-up sets 0 to compile the threaded kernels
        self._views = None
        self.write_estimate = float(write_estimate)
        self.geo = geometry
        self.model = np.asarray(model, np.float64)
        nc = geometry.n_cells
        self.tree = at.new_tree(3 * self.n + 2)
        cap = len(self.tree[0])
        self.tables = g.new_tables(cap)
        self.pool = g.new_pool(pool_slots or min(1 << 28, max(1 << 20, 16384 * self.n)))
        self.gstate = np.zeros(3, np.int64)
        self.fheads = g.new_free_heads()
        self.root = (np.zeros(nc, np.float32), np.zeros(nc, np.float32), np.zeros(nc, np.int32))
        pd = np.zeros(nc, np.float32) if prior_d is None else np.ascontiguousarray(prior_d, np.float32).reshape(nc)
        ph = np.zeros(nc, np.float32) if prior_h is None else np.ascontiguousarray(prior_h, np.float32).reshape(nc)
        ps = np.full((1, 3), np.nan) if prior_s is None else np.ascontiguousarray(prior_s, np.float64).reshape(nc, 3)
        self.prior = (pd, ph, ps)
        self.fade_pow = ob.fade_table(fade)
        self.node = np.zeros(self.n, np.int32)
        self.now = 0
        self._share = np.zeros((1, 1, 1), np.float32)
        self._mark = np.zeros(cap, np.int32)
        self._held = np.zeros(cap, np.uint8)
        # seconds spent in each step so far (``fastmap bench`` reports them per iteration)
        self.phase_s = dict.fromkeys(PHASES, 0.0)

    # ---- the filter step -------------------------------------------------------------
    def _nodes_of(self, parents) -> np.ndarray:
        return self.node if parents is None else np.ascontiguousarray(self.node[parents], np.int32)

    def evaluate(self, slot_poses: np.ndarray, beams: np.ndarray,
                 parents: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t0 = time.perf_counter()
        geo = self.geo
        m = len(slot_poses)
        loglik = np.zeros(m, np.float64)
        best = np.zeros((m, len(beams)), np.int8)
        inlier = np.ones((m, len(beams)), np.float32)
        # the fan lines' stop shares stay here for the commit that follows
        self._share = dk.share_array(self.model, m, beams)
        if len(beams):
            args = (self.tree, self.tables, self.pool, self.root, self.prior, self.fade_pow,
                    np.int32(self.now + 1), geo.kernel_grid(),
                    self._nodes_of(parents), np.ascontiguousarray(slot_poses, np.float64),
                    np.ascontiguousarray(beams, np.float64), self.model,
                    dk.max_trace_cells(beams, self.model, geo.resolution), loglik, best, inlier, self._share)
            if self.model[ob.M_CULL] <= 0 and self._threaded(m, beams):   # culling: see threaded.evaluate
                views = self._piece_views()
                threaded.evaluate(*args, views, dk.cells_written(beams, geo.resolution), threaded.n_pieces(views))
            else:
                dk.evaluate(*args)
        self.phase_s["score"] += time.perf_counter() - t0
        return loglik, best, inlier

    def commit(self, idx: np.ndarray, slot_poses: np.ndarray, beams: np.ndarray, best: np.ndarray,
               inlier: np.ndarray, parents: np.ndarray | None = None) -> None:
        """Keep scored poses ``idx`` (sorted, repeats allowed) with their readings."""
        t0 = time.perf_counter()
        self.now += 1
        geo = self.geo
        idx = np.ascontiguousarray(idx, np.int64)
        old = self.node.copy()
        new_node, tgt_node, tgt_src = dk.plan_commit(self.tree, self._nodes_of(parents), idx, self._mark)
        t0 = self._phase("plan", t0)
        on_threads = False   # pruning goes on threads where writing does
        if len(beams):
            args = (self.tree, self.tables, self.pool, self.gstate, self.fheads, self.root,
                    self.fade_pow, np.int32(self.now), geo.kernel_grid(), tgt_node, tgt_src,
                    np.ascontiguousarray(slot_poses, np.float64),
                    np.ascontiguousarray(beams, np.float64), np.ascontiguousarray(best, np.int8),
                    np.ascontiguousarray(inlier, np.float32), self._share,
                    dk.write_buffers(dk.max_trace_cells(beams, self.model, geo.resolution)),
                    self.write_estimate * dk.cells_written(beams, geo.resolution))
            on_threads = self._threaded(len(tgt_node), beams, WRITE_VIEW_COPIES)
            if on_threads:
                self.pool = threaded.insert(*args, self._piece_views(), self.reserve)
            else:
                self.pool = dk.insert(*args)
        t0 = self._phase("write", t0)
        prune = threaded.prune if on_threads else dk.prune
        self.pool = prune(self.tree, self.tables, self.pool, self.gstate, self.fheads, self.root,
                          old, new_node, self._held)
        self.node = new_node
        t0 = self._phase("prune", t0)
        top, live = int(self.gstate[0]), int(self.gstate[2])
        if (top - live) * 2 > top and top - live > (1 << 16):
            g.compact(self.tables, self.tree[5], self.pool, self.gstate, self.fheads)
        self._phase("compact", t0)

    def _phase(self, name: str, t0: float) -> float:
        """Add the seconds since ``t0`` to phase ``name``; returns now."""
        t = time.perf_counter()
        self.phase_s[name] += t - t0
        return t

    def write_path(self, slot_poses, beams_per_step) -> None:
        """Write readings as particle 0 at known poses, one commit per step, every particle
        inheriting the result: step k's beams at its slot poses ``slot_poses[k]`` (S, 3)."""
        zero = np.zeros(1, np.int64)
        every = np.zeros(self.n, np.int64)
        for slots, beams in zip(slot_poses, beams_per_step):
            pose = np.ascontiguousarray(np.reshape(slots, (1, -1, 3)), np.float64)
            _, best, inlier = self.evaluate(pose, beams, zero)
            self.commit(every, pose, beams, best, inlier, zero)

    def _threaded(self, m: int, beams: np.ndarray, copies: int = 0) -> bool:
        """Whether m poses' (or survivors') readings are worth the threads (then set them):
        at least ``min_parallel_cells`` cells to read or write, and ``copies`` (default
        ``VIEW_COPIES``) times the threads' copies of the dense view (measured: scoring 100
        particles on the bench's 90,000 cells, or loop5's 50 on 480,000, runs slower on 2
        threads; writing, ``WRITE_VIEW_COPIES``, pays from far fewer cells)."""
        if self.threads == 1:
            return False
        copies = copies or VIEW_COPIES
        limit = self.min_parallel_cells and max(self.min_parallel_cells, copies * self.threads * self.geo.n_cells)
        if m * dk.cells_written(beams, self.geo.resolution) < limit:
            return False
        use_threads(self.threads)
        return True

    def _piece_views(self):
        """The threads' dense views, one row per thread (allocated once: a fresh array per
        iteration would cost its page faults every time)."""
        if self._views is None or self._views[0].shape[0] != self.threads:   # threads may be set anew
            shape = (self.threads, self.geo.n_cells)
            self._views = (np.empty(shape, np.float32), np.empty(shape, np.float32), np.empty(shape, np.int32))
        return self._views

    # ---- maps ------------------------------------------------------------------------
    def observed(self, j: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        nc = self.geo.n_cells
        d = np.empty(nc, np.float32)
        h = np.empty(nc, np.float32)
        s = np.empty(nc, np.int32)
        dk.paint_map(self.tree[0], self.tables, self.pool, self.root, int(self.node[j]), d, h, s)
        return d, h, s

    def cell_values(self, j: int) -> tuple[np.ndarray, np.ndarray]:
        d, h, s = self.observed(j)
        return totals(d, h, s, self.prior, self.fade_pow, self.now)

    # ---- bookkeeping -----------------------------------------------------------------
    @property
    def tree_nodes(self) -> int:
        return int(self.tree[7][1])

    @property
    def grid_entries(self) -> int:
        return int(self.gstate[1])

    def nbytes(self) -> int:
        arrays = list(self.tree) + list(self.tables) + [self.pool[0]] + list(self.root) + list(self.prior)
        return int(sum(a.nbytes for a in arrays))

    def check(self) -> list[str]:
        """Tree invariants plus grid bookkeeping: no entries owned by dead nodes."""
        problems = at.check_tree(self.tree, self.node)
        toff, tcls, tcnt = self.tables
        alive = self.tree[5]
        dead_with_table = np.flatnonzero((alive == 0) & (tcls >= 0))
        if len(dead_with_table):
            problems.append(f"{len(dead_with_table)} dead nodes still own grid entries")
        if tcls[at.ROOT] >= 0:
            problems.append("the root owns a hash table (it must use the dense arrays)")
        live = np.flatnonzero((alive == 1) & (tcls >= 0))
        total = 0
        spans = []
        for n in live:
            cells = g.table_cells(self.tables, self.pool, int(n))
            if len(cells) != int(tcnt[n]):
                problems.append(f"node {n}: {len(cells)} keys but count {int(tcnt[n])}")
            if len(np.unique(cells)) != len(cells):
                problems.append(f"node {n}: duplicate cells")
            total += len(cells)
            spans.append((int(toff[n]), int(toff[n]) + (1 << int(tcls[n]))))
        if total != self.grid_entries:
            problems.append(f"{total} entries in live tables but {self.grid_entries} counted")
        if sum(b - a for a, b in spans) != int(self.gstate[2]):
            problems.append("live slot count disagrees with the live tables")
        spans.sort()
        for (_, a1), (b0, _) in zip(spans, spans[1:]):
            if b0 < a1:
                problems.append("two live tables overlap in the pool")
                break
        return problems


# The map's steps timed in ``phase_s``: scoring (with the quick passes), planning the commit,
# writing the survivors' readings, pruning the tree, compacting the pool.
PHASES = ("score", "plan", "write", "prune", "compact")

# Below about this many cells to read or write, starting the threads costs more than they save.
PARALLEL_MIN_CELLS = 50_000
VIEW_COPIES = 4
# 1,000 particles leave 400-600 survivors to write 1,100-1,500 cells each: under 4 copies of
# the bench's 90,000 cells on 2 threads, yet 20-30 ms on one thread
WRITE_VIEW_COPIES = 1


def available_threads() -> int:
    """The most threads the kernels can use here (numba's pool: the cores, or NUMBA_NUM_THREADS)."""
    return int(numba.config.NUMBA_NUM_THREADS)


def use_threads(n: int) -> None:
    """Run the parallel kernels on n threads (at most the pool's size; the work is cut in
    n pieces whatever the pool, so results never depend on it)."""
    numba.set_num_threads(max(1, min(int(n), available_threads())))


def totals(d, h, s, prior, fade_pow, now) -> tuple[np.ndarray, np.ndarray]:
    """float64 (d, h) from stored values: prior + obs * fade**age (as the kernels compute)."""
    age = np.clip(now - s.astype(np.int64), 0, len(fade_pow) - 1)
    f = fade_pow[age]
    fd = np.where(age > 0, (d.astype(np.float64) * f).astype(np.float32), d)
    fh = np.where(age > 0, (h.astype(np.float64) * f).astype(np.float32), h)
    return (prior[0].astype(np.float64) + fd.astype(np.float64), prior[1].astype(np.float64) + fh.astype(np.float64))
