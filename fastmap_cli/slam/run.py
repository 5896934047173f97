"""One SLAM job: read a raw log, run DP-SLAM, write result.mcap, map.png and metrics.json.

``run_slam(log_path, params, outdir, progress=None) -> metrics dict`` is the single-job
library function (the CLI and sweeps call it): inputs (``inputs.load_job``: iterations,
grid, prior, motion model) -> map and filter -> the loop -> outputs (``outputs``).
"""

from __future__ import annotations

import gc
import itertools
import time
from pathlib import Path
from typing import Callable

import numpy as np

from fastmap_cli.errors import UserError
from fastmap_cli.slam import outputs
from fastmap_cli.slam.evaluation import consistency
from fastmap_cli.slam.filters import hierarchy
from fastmap_cli.slam.filters.divergence import DivergenceGuard
from fastmap_cli.slam.filters.particle import ParticleFilter
from fastmap_cli.slam.inputs import Iteration, load_job
from fastmap_cli.slam.models import observation as ob
from fastmap_cli.slam.models.motion import OmniMotion
from fastmap_cli.slam.params import FilterParams, SlamParams
from fastmap_cli.slam.sharedmap import grid, threaded
from fastmap_cli.slam.sharedmap.dpmap import GridGeometry, SharedMap


def run_slam(log_path, params: SlamParams, outdir, progress: Callable[[int, int, float], None] | None = None,
             warn: Callable[[str], None] | None = None, before_compile: Callable[[], None] | None = None,
             threads: int = 1) -> dict:
    """Run DP-SLAM on a raw log; write OUTDIR/result.mcap, map.png, metrics.json; return the metrics.

    ``progress(done, total, mean seconds per iteration)`` after every iteration; ``warn(line)``
    once if the filter diverges (``divergence``); ``before_compile()`` once the inputs are
    read and checked, just before the kernels are loaded or compiled (the first-run notice).
    ``threads``: the map kernels' threads (1: the one-thread kernels; the results are the
    same bit for bit with any number).
    """
    params.validate()
    outdir = Path(outdir)
    if outdir.exists() and not outdir.is_dir():
        raise UserError(outdir, "output exists and is not a directory")
    job = load_job(log_path, params)
    outdir.mkdir(parents=True, exist_ok=True)
    if before_compile is not None:
        before_compile()
    jit_s = warm_up(threads)
    settle_memory()
    loop = Loop(job, params, progress, warn, threads)
    seg = params.segment_for(job.kind)
    two_level = 0 < seg < len(job.iterations)
    with outputs.ResultWriter(outdir, job, params) as out:
        if two_level:
            pf, dpmap, lineage_of = run_two_level(job, params, loop, out, seg)
        else:
            dpmap = new_map(job, params.particles, params, threads)
            pf = ParticleFilter(dpmap, job.start, loop.rng, job.motion, job.filter_params)
            loop.run(pf, dpmap, job.iterations, 0, out)
            lineage_of = pf.lineage
        best, best_occ = out.final_maps(pf, dpmap)
        lineage = lineage_of(best)
        out.trajectory(lineage)
    seconds, online, guard = loop.seconds, loop.online, loop.guard
    result = outputs.metrics(job, params, log_path, out.rows, seconds, np.asarray(online), lineage, best_occ,
                             dpmap, jit_s)
    result.update(guard.report())
    result["segment"] = seg if two_level else 0   # hierarchy.segment as run (0: one level)
    if params.output.png:
        outputs.write_png(outdir / "map.png", job, best_occ, lineage, params)
    outputs.write_json(outdir / "metrics.json", result)
    return result


def new_map(job, n: int, params: SlamParams, threads: int = 1) -> SharedMap:
    prior_d, prior_h = job.prior if job.prior is not None else (None, None)
    return SharedMap(n, job.geometry, job.model, prior_d=prior_d, prior_h=prior_h, prior_s=job.prior_surface,
                     fade=params.map.fade, threads=threads)


class Loop:
    """The iteration loop of a job: steps a filter, writes each iteration, reports progress,
    watches for divergence; keeps the seconds and online poses of every iteration."""

    def __init__(self, job, params: SlamParams, progress, warn, threads: int = 1):
        self.n_iter = len(job.iterations)
        self.threads = threads
        self.rng = np.random.default_rng(params.seed)
        self.guard = DivergenceGuard(job.geometry, params.particles)
        self.progress, self.warn = progress, warn
        self.seconds: list[float] = []
        self.online: list[np.ndarray] = []

    def run(self, pf, dpmap, iterations, first: int, out) -> None:
        for i, it in enumerate(iterations):
            k = first + i
            st = pf.step(it)
            self.seconds.append(st.seconds)
            self.online.append(st.best_pose)
            out.iteration(k, st, pf, dpmap)
            if self.guard.update(k, st) and self.warn is not None:
                self.warn(self.guard.message())
            if self.progress is not None:
                self.progress(k + 1, self.n_iter, float(np.mean(self.seconds)))


def run_two_level(job, params: SlamParams, loop: Loop, out, segment: int):
    """DP-SLAM 2.0 (``filters.hierarchy``): each segment mapped by a fresh low-level filter
    from the high level's best pose, then one high-level step over the segment's paths;
    ``segment``: low-level iterations per segment (``SlamParams.segment_for``).
    Returns (the high-level filter, its map, lineage_of(j) -> (K, 3) poses at every iteration)."""
    hp = params.hierarchy
    high_map = new_map(job, hp.particles, params, loop.threads)
    high_fp = FilterParams(likelihood_power=hp.likelihood_power, candidates=hp.candidates, resample="distinct")
    high = ParticleFilter(high_map, job.start, np.random.default_rng(params.seed + 2), None, high_fp, keep_slots=True)
    ends: list[int] = []
    for s0 in range(0, len(job.iterations), segment):
        its = job.iterations[s0:s0 + segment]
        best = high.best_index()
        start = high.poses[best].copy()
        low_map = new_map(job, params.particles, params, loop.threads)
        if hp.replay > 0 and ends:
            replay_segment(low_map, job.iterations[s0 - ends[-1]:s0], high.hist_slots[-1][best], hp.replay)
        low = ParticleFilter(low_map, start, loop.rng, job.motion, job.filter_params, keep_slots=True)
        loop.run(low, low_map, its, s0, out)
        t0 = time.perf_counter()
        _, first = np.unique(low_map.node, return_index=True)
        paths = np.stack([np.concatenate([low.path(j), low.lineage(j)]) for j in first])
        weights = np.exp(low.logw[first] - np.max(low.logw[first]))
        high.motion = hierarchy.SegmentMotion(hierarchy.relative(start, paths), weights, hp.sigma_xy, hp.sigma_theta)
        high.step(segment_iteration(its, hp.beam_step, hp.laser_sigma))
        ends.append(len(its))
        loop.seconds[-1] += time.perf_counter() - t0

    def lineage_of(j: int) -> np.ndarray:
        parts = []
        for t in range(len(high.hist_slots) - 1, -1, -1):
            parts.append(high.hist_slots[t][j][-ends[t]:])
            j = int(high.hist_parent[t][j])
        return np.concatenate(parts[::-1])

    return high, high_map, lineage_of


def replay_segment(low_map: SharedMap, its: list[Iteration], slots: np.ndarray, share: float) -> None:
    """Write the last ``share`` of the previous segment's readings into a new low-level map,
    at the slot poses ``slots`` (sum of S + len(its), 3) the high level's best particle gave
    them, as one lineage all particles descend from (DP-SLAM's LowSlam replays the second
    half of the last segment: the first scans of a segment then localise against them)."""
    first = len(its) - int(round(share * len(its)))
    bounds = np.cumsum([0] + [len(it.taus) for it in its])
    low_map.write_path([slots[bounds[k]:bounds[k + 1]] for k in range(first, len(its))],
                       [it.beams for it in its[first:]])


def segment_iteration(its: list[Iteration], beam_step: int, sigma: float = 0.0) -> Iteration:
    """One high-level iteration: every ``beam_step``-th reading of the segment, each at its
    slot among all the segment's slots (then one slot per iteration end, unused by readings);
    ``sigma`` > 0 (m) replaces the readings' range noise (DP-SLAM's high level: 0.41 m)."""
    rows, offset = [], 0
    for it in its:
        b = it.beams.copy()
        b[:, ob.B_SLOT] += offset
        rows.append(b)
        offset += len(it.taus)
    beams = np.concatenate(rows)[::beam_step] if rows else ob.beam_rows(0)
    if sigma > 0:
        beams[:, ob.B_SIGMA] = sigma
    return Iteration(its[0].t0, its[-1].t1, None, np.zeros(offset + len(its)), np.ascontiguousarray(beams))


def settle_memory() -> None:
    """Collect once, then exempt everything alive (the log, the iterations) from later
    collections: a full collection over the decoded log's objects otherwise stalls a
    filter iteration by about 0.3 s now and then."""
    gc.collect()
    gc.freeze()


def warm_up(threads: int = 1) -> float:
    """Compile (or load from cache) the numba kernels (with ``threads`` > 1 the threaded ones
    too: a run on threads still calls the one-thread kernels for small work); returns the
    seconds it took."""
    t = time.perf_counter()
    geo = GridGeometry(0.0, 0.0, 0.1, 8, 8)
    beams = ob.beam_rows(2, kind=(0, 1), rng=0.3, sigma=0.02, half=(0.0, 0.2), lines=(1, 3),
                         free_w=1.0, stop_w=1.0, eps=0.1, uniform=1.0)
    it = Iteration(0.0, 0.3, np.array([0.05, 0.0, 0.1]), np.array([0.0, 1.0]), beams)
    p = SlamParams()
    for fp, n_threads in itertools.product((p.filter, type(p.filter)(candidates=2, resample="distinct")),
                                           sorted({1, min(threads, 2)})):
        m = SharedMap(2, geo, ob.model_vector(0.1, 1 / 3), pool_slots=256, threads=n_threads)
        m.min_parallel_cells, m.reserve = 0, 0.01   # the threaded kernels too, and their rounds
        f = ParticleFilter(m, (0.4, 0.4, 0.0), np.random.default_rng(0), OmniMotion(p.motion, 0.17), fp)
        for _ in range(3):
            f.step(it)
    m.cell_values(0)
    # what the tiny runs above never reach: the compaction after a commit, and on threads the
    # merge of a parent / only-child pair
    grid.compact(m.tables, m.tree[5], m.pool, m.gstate, m.fheads)
    if threads > 1:
        threaded._absorb_pairs(m.tables, m.pool[0], np.zeros((0, 4), np.int32))
    one = np.zeros(1)
    consistency.shifted_scores(np.zeros((10, 10), bool), geo, np.zeros(2), np.zeros((1, 2)), one, one, one)
    return time.perf_counter() - t
