"""The map the true path writes: what the sensors and the map model can show at best.

A simulator log's readings written at their true slot poses (``/truth/pose``), one particle,
no resampling: the map a filter would have made had it never been off the truth. Scored as
a run's map is (``outputs.map_report``), it separates what the sensors and the map model
cannot show (an object the true path does not map) from what the filter loses by being off
the true path.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from fastmap_cli.errors import UserError
from fastmap_cli.slam import inputs
from fastmap_cli.slam.evaluation.metrics import interpolate_poses
from fastmap_cli.slam.outputs import map_report
from fastmap_cli.slam.params import SlamParams
from fastmap_cli.slam.run import new_map
from fastmap_cli.slam.sharedmap import occupancy as oc


def true_iterations(job, what: str) -> Iterator[tuple[object, np.ndarray]]:
    """``(iteration, its true slot poses (S, 3))`` for every iteration of ``job`` with readings;
    a log without ``/truth/pose`` is refused in one line saying that ``what`` needs a simulator log."""
    data = job.data
    if getattr(data, "truth", None) is None or len(data.truth) < 2:
        raise UserError(getattr(data, "path", "log"), f"has no /truth/pose: {what} needs a simulator log")
    for it in job.iterations:
        if len(it.beams):
            yield it, interpolate_poses(it.t0 + it.taus * (it.t1 - it.t0), data.truth_t, data.truth)


def truth_path_map(job, params: SlamParams) -> np.ndarray:
    """Occupancy (ny, nx) float32 (NaN: never observed) of the job's readings written at the
    true poses, on the job's grid over its prior (if any), in a map made as a run's is."""
    dpmap = new_map(job, 1, params)
    for it, slots in true_iterations(job, "the true path's map"):
        dpmap.write_path(slots[None], [it.beams])
    return oc.particle_occupancy(dpmap, 0)


def truth_path_scores(log_path, params: SlamParams) -> dict:
    """``map_report`` of the true path's map of a simulator log with an attached course."""
    job = inputs.load_job(log_path, params)
    if job.truth_course is None:
        raise UserError(log_path, "has no course attached: the true path's map cannot be scored")
    occ = truth_path_map(job, params)
    return map_report(job.data.truth[:, :2], job.truth_course, job.prior_course, job.geometry, occ, params)
