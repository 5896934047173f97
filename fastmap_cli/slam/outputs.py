"""A SLAM job's outputs: result.mcap messages per iteration, the final maps, metrics, PNG, JSON.

``ResultWriter`` writes ``OUT/result.mcap`` through a ``.partial`` file that replaces the
final name only when the run completes; ``metrics(job, ...)`` builds ``metrics.json``'s
dictionary for either kind of log; ``write_png`` renders map.png.
"""

from __future__ import annotations

import contextlib
import resource
from pathlib import Path

import numpy as np

from fastmap_cli import atomic, jsonfile
from fastmap_cli.log import LogWriter
from fastmap_cli.log import foxglove as fx
from fastmap_cli.result_png import ResultPicture, render_result_picture
from fastmap_cli.slam import foxglove_topics as ft
from fastmap_cli.slam.evaluation import consistency as cs
from fastmap_cli.slam.evaluation import metrics as mt
from fastmap_cli.slam.evaluation.sim_facts import sim_facts
from fastmap_cli.slam.map_updates import MapTracker
from fastmap_cli.slam.models import laser
from fastmap_cli.slam.models import observation as ob
from fastmap_cli.slam.params import SlamParams
from fastmap_cli.slam.sharedmap import occupancy as oc
from fastmap_cli.slam.sharedmap.dpmap import GridGeometry
from fastmap_cli.slam.sharedmap.prior import course_masks


class ResultWriter:
    """result.mcap of one job: the prior and the sensor frames, then per iteration the sensor
    ranges since the previous one, the best pose (also as the map -> base_link transform), the
    reference trajectory, the particles (subsampled), filter stats, the cells of the best
    particle's map that changed (/slam/map_update) and at intervals the whole best map."""

    def __init__(self, outdir: Path, job, params: SlamParams, live: bool = False, data_now=None):
        """``live``: write result.mcap itself, readable while the run goes (the online mode
        flushes it after every iteration; a crash leaves every flushed iteration); else
        through result.mcap.partial, renamed when the run completes. ``data_now(t)``: the
        log's readings received after t (s) (the online mode: they arrive as the run goes),
        read for the ranges of every iteration."""
        self.job, self.params, self.geo = job, params, job.geometry
        self.final = outdir / "result.mcap"
        self.live = live
        self.tmp = self.final if live else atomic.partial_path(self.final)
        self.sub = np.random.default_rng(params.seed + 1)
        self.rows: list[dict] = []
        self.w = None
        self.map = MapTracker(self.geo.shape)  # the best map as /slam/map_update has it
        self.update_every = map_update_every(params.output.map_update_every, self.geo.n_cells)
        self.data_now = data_now
        self.ranges = ft.range_readings(job.data, params) if job.kind == "omni" else None

    def __enter__(self):
        self._replacing = contextlib.nullcontext() if self.live else atomic.replacing(self.final, self.tmp)
        self._replacing.__enter__()
        self.w = LogWriter(self.tmp, metadata=self.job.meta).__enter__()
        occ_prior = prior_occupancy(self.job)
        if occ_prior is not None:
            geo = self.geo
            self.w.write("/slam/prior_map", 0, fx.grid_message(0, occ_prior, geo.origin, geo.resolution))
        for tf in ft.sensor_transforms(self.job.meta.get("robot"), laser_scans=self.job.kind == "laser"):
            self.w.write("/tf", 0, tf)
        return self

    def __exit__(self, exc_type, exc, tb):
        try:
            self.w.__exit__(exc_type, exc, tb)
        finally:
            self._replacing.__exit__(exc_type, exc, tb)
        return False

    def iteration(self, k: int, st, pf, dpmap) -> None:
        """Write iteration k's messages and keep its stats row."""
        w, geo, params = self.w, self.geo, self.params
        t_ns = int(round(float(self.job.times[k]) * 1e9))
        t_prev = float(self.job.times[k - 1]) if k > 0 else -np.inf
        if self.ranges is not None and self.data_now is not None:
            self.ranges = ft.range_readings(self.data_now(t_prev), self.params)
        if self.ranges is not None:
            for topic, r_ns, msg in self.ranges.messages(t_prev, float(self.job.times[k])):
                w.write(topic, r_ns, msg)
        w.write("/tf", t_ns, ft.robot_transform(t_ns, st.best_pose))
        w.write("/slam/pose", t_ns, fx.pose_in_frame(t_ns, *st.best_pose))
        w.write("/slam/dead_reckoning", t_ns, fx.pose_in_frame(t_ns, *self.job.reference[k]))
        poses = pf.poses
        if len(poses) > params.output.particle_poses:
            poses = poses[np.sort(self.sub.choice(len(poses), params.output.particle_poses, replace=False))]
        w.write_encoded("/slam/particles", t_ns, fx.poses_in_frame_json(t_ns, poses[:, 0], poses[:, 1], poses[:, 2]))
        row = {"iteration": k, "t": float(self.job.times[k]), "ess": st.ess, "distinct_parents": st.distinct_parents,
               "seconds": st.seconds, "n_particles": pf.n, "tree_nodes": dpmap.tree_nodes,
               "grid_entries": dpmap.grid_entries, "resampled": st.resampled,
               "best_log_weight": st.best_log_weight}
        w.write("/slam/stats", t_ns, row)
        self.rows.append(row)
        n_iter = len(self.job.iterations)
        whole = bool(params.output.map_every) and (k + 1) % params.output.map_every == 0 and k + 1 < n_iter
        if whole or (k + 1) % self.update_every == 0 or k + 1 >= n_iter:
            changed, values, occ = self.map.update(dpmap, st.best, whole)
            w.write("/slam/map_update", t_ns, fx.grid_update_message(t_ns, k, changed, values, geo.shape,
                                                                     geo.origin, geo.resolution))
        if whole:
            w.write("/slam/map", t_ns, fx.grid_message(t_ns, occ, geo.origin, geo.resolution))

    def trajectory(self, lineage: np.ndarray) -> None:
        """/slam/trajectory at the end: the chosen particle's whole path, (K, 3) one pose per iteration."""
        t_end = int(round(float(self.job.times[-1]) * 1e9))
        self.w.write_encoded("/slam/trajectory", t_end,
                             fx.poses_in_frame_json(t_end, lineage[:, 0], lineage[:, 1], lineage[:, 2]))

    def final_maps(self, pf, dpmap):
        """Write the best particle's /slam/map and the top distinct maps; return (best, its occupancy)."""
        w, geo = self.w, self.geo
        t_end = int(round(float(self.job.times[-1]) * 1e9))
        best = pf.best_index()
        best_occ = oc.particle_occupancy(dpmap, best)
        w.write("/slam/map", t_end, fx.grid_message(t_end, best_occ, geo.origin, geo.resolution))
        order = np.argsort(-pf.logw, kind="stable")
        shown, k = set(), 0
        for j in order:
            node = int(dpmap.node[j])
            if node in shown:
                continue
            shown.add(node)
            occ = best_occ if k == 0 else oc.particle_occupancy(dpmap, int(j))
            w.write(f"/slam/top_maps/{k}", t_end, fx.grid_message(t_end, occ, geo.origin, geo.resolution))
            k += 1
            if k >= self.params.output.top_maps:
                break
        return best, best_occ


# A map update costs about 4 ms per 500,000 cells (MapTracker): up to this many cells every
# iteration, a larger map every k-th (the viewer draws a large map every k-th anyway).
UPDATE_CELLS = 200_000


def map_update_every(every: int, n_cells: int) -> int:
    """Iterations between /slam/map_update messages: ``every``, or by the grid's size when 0."""
    return int(every) if every > 0 else max(1, -(-int(n_cells) // UPDATE_CELLS))


def filter_summary(stats_rows: list[dict], seconds: list[float], n_particles: int) -> dict:
    res = [r for r in stats_rows if r["resampled"]]
    return {
        "seconds_per_iteration_mean": float(np.mean(seconds)),
        "seconds_per_iteration_p95": float(np.percentile(seconds, 95)),
        "seconds_total": float(np.sum(seconds)),
        "resampled_iterations": len(res),
        "mean_ess": float(np.mean([r["ess"] for r in stats_rows])),
        "min_distinct_parents_when_resampled": int(min([r["distinct_parents"] for r in res], default=n_particles)),
        "mean_distinct_parents_when_resampled": (float(np.mean([r["distinct_parents"] for r in res])) if res
                                                 else float(n_particles)),
    }


def _memory(dpmap) -> dict:
    return {"peak_memory_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
            "map_memory_mb": dpmap.nbytes() / 2**20, "tree_nodes": dpmap.tree_nodes,
            "grid_entries": dpmap.grid_entries}


def metrics(job, params: SlamParams, log_path, rows: list[dict], seconds: list[float], online: np.ndarray,
            lineage: np.ndarray, best_occ: np.ndarray, dpmap, jit_s: float) -> dict:
    """metrics.json's dictionary: the run, the filter's statistics and the accuracy scores."""
    head = {"log": str(log_path), "particles": params.particles, "resolution": params.resolution,
            "seed": params.seed}
    if job.kind == "laser":
        return _laser_metrics(job, params, head, rows, seconds, lineage, dpmap, jit_s)
    out = dict(head)
    out.update({"prior": None if job.prior_course is None else job.prior_course.name,
                "iterations": len(job.iterations)})
    summary = filter_summary(rows, seconds, params.particles)
    out.update({k: summary[k] for k in ("seconds_per_iteration_mean", "seconds_per_iteration_p95", "seconds_total")})
    out["jit_seconds"] = jit_s
    out.update(_memory(dpmap))
    out.update({k: summary[k] for k in ("resampled_iterations", "mean_ess", "min_distinct_parents_when_resampled",
                                        "mean_distinct_parents_when_resampled")})
    out.update(evaluate_result(job.data, job.truth_course, job.prior_course, job.geometry, best_occ, lineage, online,
                               job.reference, job.times, params))
    out.update(sim_facts(job.data.metadata))
    return out


def _laser_metrics(job, params, head, rows, seconds, lineage, dpmap, jit_s) -> dict:
    log = job.data
    max_range = laser.no_return_threshold(log.max_range, params.laser)
    odom = job.reference
    scores = laser_scores(job, params, lineage)
    out = dict(head)
    out.update({"prior": None, "iterations": len(job.iterations), "motion_model": "differential",
                "beams_used": int(laser.used_beams(log.ranges, max_range, params.laser).sum()),
                "no_return_threshold_m": max_range})
    out.update(filter_summary(rows, seconds, params.particles))
    out["jit_seconds"] = jit_s
    out.update(_memory(dpmap))
    out.update({
        "scan_consistency": scores["scan_consistency"],
        "odometry_scan_consistency": laser_scores(job, params, odom, loop=False)["scan_consistency"],
        "scan_consistency_definition": ("fraction of used beam endpoints within one cell of an occupied cell "
                                        "(occupancy > map.occupied_threshold) of the map that one noise-free "
                                        "particle writes from all scans at the trajectory's poses (cell prior "
                                        "model.tweak_d / tweak_h at full weight, whatever the filter used)"),
        "final_odometry_offset_m": float(np.hypot(*(lineage[-1, :2] - odom[-1, :2]))),
    })
    out["loop"] = scores["loop"]
    return out


def laser_scores(job, params: SlamParams, poses: np.ndarray, loop: bool = True) -> dict:
    """Scan consistency, the map it is scored on (``map``, occupancy (ny, nx)) and (``loop``)
    loop closure of a laser job's trajectory ``poses`` (K, 3), robot centre, m / rad, one pose
    per scan. The scores' map keeps the cell prior (``model.tweak_d``, ``tweak_h``) at full
    weight whatever laser cell prior the filter ran with, so that a trajectory has
    one score, whichever filter (or program) made it; for the same reason it uses the same
    beams of every scan (``rotate_beams`` off)."""
    log, geo = job.data, job.geometry
    mp = params.with_overrides(["laser.prior_cells=0", "laser.prior_weight=1", "laser.rotate_beams=false"])
    max_range = laser.no_return_threshold(log.max_range, mp.laser)
    used = laser.used_beams(log.ranges, max_range, mp.laser)
    beams = [laser.scan_rows(log.ranges[k], log.angles, log.mount, max_range, mp.laser, scan=k)
             for k in range(len(log.ranges))]
    thr = mp.map.occupied_threshold
    metric = ob.model_from_params(mp, laser=True)

    def ends(idx=slice(None)):
        return laser.endpoints(poses[idx], log.ranges[idx], log.angles, log.mount, used[idx])

    score, occ = cs.scan_consistency(poses, beams, ends(), geo, metric, thr)
    out = {"scan_consistency": score, "map": occ}
    if loop:
        out["loop"] = cs.loop_closure(poses, beams, ends, geo, metric, thr) or None
    return out


def evaluate_result(data, truth_course, prior_course, geo: GridGeometry, occ, lineage, online, dr, t_iter,
                    params: SlamParams) -> dict:
    """Trajectory and map metrics against /truth/pose and the attached course (when present)."""
    out: dict = {}
    if data.truth is not None and len(data.truth) >= 2:
        truth = mt.interpolate_poses(t_iter, data.truth_t, data.truth)
        est = lineage
        out["ate_m"] = mt.ate(est, truth)
        out["ate_online_m"] = mt.ate(online, truth)
        out["dead_reckoning_ate_m"] = mt.ate(dr, truth)
        pe, he = mt.pose_error(est[-1], truth[-1])
        out["final_pose_error_m"] = pe
        out["final_heading_error_rad"] = he
        dpe, dhe = mt.pose_error(dr[-1], truth[-1])
        out["dead_reckoning_final_pose_error_m"] = dpe
        if truth_course is not None:
            out.update(map_report(data.truth[:, :2], truth_course, prior_course, geo, occ, params))
    return out


def map_report(truth_xy: np.ndarray, truth_course, prior_course, geo: GridGeometry, occ, params: SlamParams) -> dict:
    """Map precision / recall / F1 of ``occ`` (ny, nx) against the course's truth, over the cells
    within ``output.metrics_range`` m of the true path ``truth_xy`` (T, 2) m; with a prior
    course, also the changed objects (``metrics.changed_object_report``)."""
    outline, free = course_masks(truth_course, geo, "truth")
    # cells inside closed objects can never be observed: not scored
    region = mt.near_path(truth_xy, geo, params.output.metrics_range) & (outline | free)
    out = mt.map_scores(occ, outline, region, params.map.occupied_threshold)
    out["metrics_range_m"] = params.output.metrics_range
    if prior_course is not None:
        changes = mt.changes_between(truth_course.objects, prior_course.prior_objects)
        out["changed_objects"] = mt.changed_object_report(changes, occ, outline, geo, params.map.occupied_threshold)
    return out


def prior_occupancy(job) -> np.ndarray | None:
    """The prior map as /slam/prior_map holds it: occupancy (ny, nx) of the prior evidence, or None."""
    if job.prior is None:
        return None
    geo = job.geometry
    return oc.occupancy(job.prior[0], job.prior[1], geo.resolution, geo.shape)


def write_png(path: Path, job, occ, lineage, params: SlamParams) -> None:
    """map.png: the picture ``fastmap view --png`` draws from result.mcap and the raw log."""
    geo = job.geometry
    pic = ResultPicture(occupancy=occ, origin=geo.origin, resolution=geo.resolution, particles=params.particles,
                        estimate=lineage, reference=job.reference, laser=job.kind == "laser",
                        reference_name="odometry" if job.kind == "laser" else "dead_reckoning")
    if job.kind != "laser":
        if job.data.truth is not None:
            pic.truth = job.data.truth
        if job.truth_course is not None:
            pic.segments = job.truth_course.segments("truth")[0]
        prior = prior_occupancy(job)
        if prior is not None:
            pic.prior = (prior, geo.origin, geo.resolution)
    render_result_picture(path, pic)


def write_json(path: Path, obj: dict) -> None:
    jsonfile.write_json(path, obj, indent=2)
