"""One SLAM job: read a raw log, run DP-SLAM, write result.mcap, map.png and metrics.json.

``run_slam(log_path, params, outdir, progress=None) -> metrics dict`` is the single-job
library function (the CLI and sweeps call it): inputs (``inputs.load_job``: iterations,
grid, prior, motion model) -> map and filter -> the loop -> outputs (``outputs``).
"""

from __future__ import annotations

import gc
import time
from pathlib import Path
from typing import Callable

import numpy as np

from fastmap_cli.errors import UserError
from fastmap_cli.slam import outputs
from fastmap_cli.slam.filters.divergence import DivergenceGuard
from fastmap_cli.slam.filters.particle import ParticleFilter
from fastmap_cli.slam.inputs import Iteration, load_job
from fastmap_cli.slam.models import observation as ob
from fastmap_cli.slam.models.motion import OmniMotion
from fastmap_cli.slam.params import SlamParams
from fastmap_cli.slam.sharedmap.dpmap import GridGeometry, SharedMap


def run_slam(log_path, params: SlamParams, outdir, progress: Callable[[int, int, float], None] | None = None,
             warn: Callable[[str], None] | None = None) -> dict:
    """Run DP-SLAM on a raw log; write OUTDIR/result.mcap, map.png, metrics.json; return the metrics.

    ``progress(done, total, mean seconds per iteration)`` after every iteration; ``warn(line)``
    once if the filter diverges (``divergence``).
    """
    params.validate()
    outdir = Path(outdir)
    if outdir.exists() and not outdir.is_dir():
        raise UserError(outdir, "output exists and is not a directory")
    job = load_job(log_path, params)
    outdir.mkdir(parents=True, exist_ok=True)

    jit_s = warm_up()
    settle_memory()
    prior_d, prior_h = job.prior if job.prior is not None else (None, None)
    dpmap = SharedMap(params.particles, job.geometry, job.model, prior_d=prior_d, prior_h=prior_h,
                      fade=params.map.fade)
    pf = ParticleFilter(dpmap, job.start, np.random.default_rng(params.seed), job.motion, job.filter_params)
    guard = DivergenceGuard(job.geometry, params.particles)
    seconds, online = [], []
    n_iter = len(job.iterations)
    with outputs.ResultWriter(outdir, job, params) as out:
        for k, it in enumerate(job.iterations):
            st = pf.step(it)
            seconds.append(st.seconds)
            online.append(st.best_pose)
            out.iteration(k, st, pf, dpmap)
            if guard.update(k, st) and warn is not None:
                warn(guard.message())
            if progress is not None:
                progress(k + 1, n_iter, float(np.mean(seconds)))
        best, best_occ = out.final_maps(pf, dpmap)
    lineage = pf.lineage(best)
    result = outputs.metrics(job, params, log_path, out.rows, seconds, np.asarray(online), lineage, best_occ,
                             dpmap, jit_s)
    result.update(guard.report())
    if params.output.png:
        outputs.write_png(outdir / "map.png", job, best_occ, lineage, params)
    outputs.write_json(outdir / "metrics.json", result)
    return result


def settle_memory() -> None:
    """Collect once, then exempt everything alive (the log, the iterations) from later
    collections: a full collection over the decoded log's objects otherwise stalls a
    filter iteration by about 0.3 s now and then."""
    gc.collect()
    gc.freeze()


def warm_up() -> float:
    """Compile (or load from cache) the numba kernels; returns the seconds it took."""
    t = time.perf_counter()
    geo = GridGeometry(0.0, 0.0, 0.1, 8, 8)
    beams = np.zeros((2, ob.BEAM_FIELDS))
    beams[:, ob.B_RANGE] = 0.3
    beams[:, ob.B_SIGMA] = 0.02
    beams[:, ob.B_LINES] = (1, 3)
    beams[:, ob.B_KIND] = (0, 1)
    beams[:, ob.B_HALF] = (0.0, 0.2)
    beams[:, ob.B_FREE_W] = beams[:, ob.B_STOP_W] = 1.0
    beams[:, ob.B_EPS] = 0.1
    beams[:, ob.B_UNIFORM] = 1.0
    it = Iteration(0.0, 0.3, np.array([0.05, 0.0, 0.1]), np.array([0.0, 1.0]), beams)
    p = SlamParams()
    for fp in (p.filter, type(p.filter)(candidates=2, resample="distinct")):
        m = SharedMap(2, geo, ob.model_vector(0.1, 1 / 3), pool_slots=256)
        f = ParticleFilter(m, (0.4, 0.4, 0.0), np.random.default_rng(0), OmniMotion(p.motion, 0.17), fp)
        for _ in range(3):
            f.step(it)
    m.cell_values(0)
    return time.perf_counter() - t
