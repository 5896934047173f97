"""The map the true path writes: what the sensors and the map model can show at best.

A simulator log's readings written at their true slot poses (``/truth/pose``), one particle,
no resampling: the map a filter would have made had it never been off the truth. Scored as
a run's map is (``outputs.map_report``), it separates what the sensors and the map model
cannot show (an object the true path does not map) from what the filter loses by being off
the true path.
"""

from __future__ import annotations

import numpy as np

from fastmap_cli.errors import UserError
from fastmap_cli.slam import inputs
from fastmap_cli.slam.metrics import interpolate_poses
from fastmap_cli.slam.outputs import map_report
from fastmap_cli.slam.params import SlamParams
from fastmap_cli.slam.sharedmap import occupancy as oc
from fastmap_cli.slam.sharedmap.dpmap import SharedMap


def truth_path_map(job) -> np.ndarray:
    """Occupancy (ny, nx) float32 (NaN: never observed) of the job's readings written at the
    true poses, on the job's grid over its prior (if any)."""
    data = job.data
    if getattr(data, "truth", None) is None or len(data.truth) < 2:
        raise UserError(getattr(data, "path", "log"), "has no /truth/pose: the true path's map needs a simulator log")
    prior_d, prior_h = job.prior if job.prior is not None else (None, None)
    dpmap = SharedMap(1, job.geometry, job.model, prior_d=prior_d, prior_h=prior_h, prior_s=job.prior_surface)
    for it in job.iterations:
        if not len(it.beams):
            continue
        t = it.t0 + it.taus * (it.t1 - it.t0)
        dpmap.write_path(interpolate_poses(t, data.truth_t, data.truth)[None], [it.beams])
    return oc.particle_occupancy(dpmap, 0)


def truth_path_scores(log_path, params: SlamParams) -> dict:
    """``map_report`` of the true path's map of a simulator log with an attached course."""
    job = inputs.load_job(log_path, params)
    if job.truth_course is None:
        raise UserError(log_path, "has no course attached: the true path's map cannot be scored")
    occ = truth_path_map(job)
    return map_report(job.data.truth[:, :2], job.truth_course, job.prior_course, job.geometry, occ, params)
