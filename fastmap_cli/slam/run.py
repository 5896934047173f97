"""One SLAM job: read a raw log, run DP-SLAM, write result.mcap, map.png and metrics.json.

``run_slam(log_path, params, outdir, progress=None) -> metrics dict`` is the single-job
library function (the CLI and sweeps call it). An iteration is one motion tick: the pot
codes at t_k drive the robot until t_{k+1}; the IR and sonar readings taken in
(t_k, t_{k+1}] are scored and written at the poses the particles had when each was taken.

A laser log (robot description motion model "differential", ``fastmap import dpslam``) goes
to ``run_laser_slam``: one iteration per odometry + scan pair, differential-drive motion
from the odometry deltas, scan-consistency scores instead of truth metrics.
"""

from __future__ import annotations

import dataclasses
import gc
import json
import math
import os
import resource
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from fastmap_cli.errors import UserError
from fastmap_cli.kinematics import integrate_pose
from fastmap_cli.slam import budget, extract, log_checks, metrics as mt, sensor_models as sm
from fastmap_cli.slam import observation as ob
from fastmap_cli.slam.dpmap import GridGeometry, SharedMap
from fastmap_cli.slam.filter import ParticleFilter
from fastmap_cli.slam.motion import body_velocity
from fastmap_cli.slam.params import SlamParams

NEEDED = "/motor/pots"
RANGE_TOPICS = ("/ir/adc", "/us/ticks")


@dataclass
class Iteration:
    t0: float
    t1: float
    velocity: np.ndarray      # (3,) commanded body velocity
    taus: np.ndarray          # (S,) time fractions of the pose slots
    beams: np.ndarray         # (B, BEAM_FIELDS)


@dataclass
class LogData:
    path: Path
    description: dict
    metadata: dict
    course: object | None                 # the attached course (truth), if any
    pots_t: np.ndarray
    pots: np.ndarray                      # (K, 3)
    ir_t: np.ndarray
    ir_adc: np.ndarray                    # (M, n_ir)
    us_t: np.ndarray
    us_ticks: np.ndarray                  # (M, n_us)
    us_sample_t: np.ndarray               # (M, n_us)
    truth_t: np.ndarray | None
    truth: np.ndarray | None              # (T, 3)


# ----------------------------------------------------------------------------- input


def settle_memory() -> None:
    """Collect once, then exempt everything alive (the log, the iterations) from later
    collections: a full collection over the decoded log's objects otherwise stalls a
    filter iteration by about 0.3 s now and then."""
    gc.collect()
    gc.freeze()


def read_log(path) -> LogData:
    """Read what the SLAM needs from a raw log; UserError if it is not usable."""
    from fastmap_cli.course import parse_course
    from fastmap_cli.log import LogReader

    path = Path(path)
    reader = LogReader(path)
    if len(reader) == 0:
        raise UserError(path, "log holds no messages")
    counts = reader.counts()
    if counts.get(NEEDED, 0) == 0:
        have = ", ".join(sorted(t for t, n in counts.items() if n)) or "none"
        raise UserError(path, f"log has no {NEEDED} messages (the motion); topics: {have}")
    if not any(counts.get(t, 0) for t in RANGE_TOPICS):
        raise UserError(path, "log has neither /ir/adc nor /us/ticks messages (no range readings)")
    desc = reader.metadata.get("robot")
    if not isinstance(desc, dict) or "sensors" not in desc or "wheels" not in desc:
        raise UserError(path, "log has no usable 'robot' metadata record (robot description)")
    course = None
    raw = reader.attachments.get("course.yaml")
    if raw:
        course = parse_course(raw, source=f"{path}:course.yaml")
    n_ir = len(sm.mounts(desc, "ir"))
    n_us = len(sm.mounts(desc, "sonar"))

    def rows(topic, fn):
        out_t, out = [], []
        for t_ns, msg in reader.read_topic(topic):
            try:
                out_t.append(float(msg["t"]))
                out.append(fn(msg))
            except (KeyError, TypeError, ValueError) as exc:
                raise UserError(path, f"bad {topic} message at {t_ns} ns: {exc}") from None
        return np.asarray(out_t, np.float64), out

    pots_t, pots = rows("/motor/pots", lambda m: [int(v) for v in m["pots"]][:3])
    ir_t, ir = rows("/ir/adc", lambda m: [float(v) for v in m["adc"]])
    us_t, us = rows("/us/ticks", lambda m: ([float(v) for v in m["ticks"]], [float(v) for v in m["sample_t"]]))
    for name, arr, n in (("/ir/adc", ir, n_ir), ("/us/ticks", [u[0] for u in us], n_us)):
        if arr and any(len(a) != n for a in arr):
            raise UserError(path, f"{name} messages do not have {n} values (one per sensor in the robot description)")
    truth_t = truth = None
    if counts.get("/truth/pose", 0):
        truth_t, tr = rows("/truth/pose", lambda m: [float(m["x"]), float(m["y"]), float(m["theta"])])
        truth = np.asarray(tr, np.float64).reshape(-1, 3)
    return LogData(
        path=path, description=desc, metadata=dict(reader.metadata), course=course,
        pots_t=pots_t, pots=np.asarray(pots, np.float64).reshape(-1, 3),
        ir_t=ir_t, ir_adc=np.asarray(ir, np.float64).reshape(len(ir), n_ir),
        us_t=us_t, us_ticks=np.asarray([u[0] for u in us], np.float64).reshape(len(us), n_us),
        us_sample_t=np.asarray([u[1] for u in us], np.float64).reshape(len(us), n_us),
        truth_t=truth_t, truth=truth,
    )


def _readings(data: LogData, params: SlamParams):
    """All usable readings: (t, kind 0 = IR / 1 = sonar, sensor index, range m), by time."""
    ts, kinds, sens, rng = [], [], [], []
    if params.ir.use and len(data.ir_t):
        a, b = sm.ir_calibration(data.description, params.ir)
        r = sm.ir_ranges(data.ir_adc, a, b, params.ir)
        ii, ss = np.nonzero(np.isfinite(r))
        ts.append(data.ir_t[ii]); kinds.append(np.zeros(len(ii), np.int64)); sens.append(ss); rng.append(r[ii, ss])
    if params.sonar.use and len(data.us_t):
        tick_s, c = sm.sonar_calibration(data.description)
        r = sm.sonar_ranges(data.us_ticks, tick_s, c, params.sonar)
        # a sonar's reading repeats in every message until it fires again: keep new samples
        st = data.us_sample_t
        new = np.ones(st.shape, bool)
        new[1:] = st[1:] != st[:-1]
        ii, ss = np.nonzero(np.isfinite(r) & new)
        ts.append(st[ii, ss]); kinds.append(np.ones(len(ii), np.int64)); sens.append(ss); rng.append(r[ii, ss])
    if not ts:
        return (np.zeros(0),) * 4
    t = np.concatenate(ts)
    order = np.argsort(t, kind="stable")
    return t[order], np.concatenate(kinds)[order], np.concatenate(sens)[order], np.concatenate(rng)[order]


def build_iterations(data: LogData, params: SlamParams) -> list[Iteration]:
    """One Iteration per motion tick, with the readings of its interval."""
    desc = data.description
    tick = float(desc.get("timing", {}).get("motion_tick", 0.3))
    order = np.argsort(data.pots_t, kind="stable")
    pt, pots = data.pots_t[order], data.pots[order]
    t, kind, sensor, ranges = _readings(data, params)
    ir_m, us_m = sm.mounts(desc, "ir"), sm.mounts(desc, "sonar")
    out = []
    n_ir, n_us = len(ir_m), len(us_m)
    for k in range(len(pt)):
        t0 = pt[k]
        t1 = pt[k + 1] if k + 1 < len(pt) else t0 + tick
        lo = 0 if k == 0 else np.searchsorted(t, t0, side="right")
        hi = np.searchsorted(t, t1, side="right")
        sel = np.arange(lo, hi)
        if params.model.readings == "latest" and len(sel):
            key = kind[sel] * (n_ir + n_us + 1) + sensor[sel]
            # last occurrence of each sensor
            _, last = np.unique(key[::-1], return_index=True)
            sel = np.sort(sel[len(sel) - 1 - last])
        dt = max(t1 - t0, 0.0)
        tau = np.clip((t[sel] - t0) / dt, 0.0, 1.0) if dt > 0 else np.zeros(len(sel))
        taus, slot = np.unique(np.round(tau, 6), return_inverse=True)
        is_ir = kind[sel] == 0
        beams = np.zeros((len(sel), ob.BEAM_FIELDS))
        if is_ir.any():
            beams[is_ir] = sm.ir_rows(sensor[sel][is_ir], ranges[sel][is_ir], slot[is_ir], ir_m, params.ir)
        if (~is_ir).any():
            beams[~is_ir] = sm.sonar_rows(sensor[sel][~is_ir], ranges[sel][~is_ir], slot[~is_ir], us_m, params.sonar)
        out.append(Iteration(float(t0), float(t1), body_velocity(pots[k], desc), taus.astype(np.float64), beams))
    return out


def resolve_prior(spec: str, data: LogData):
    """The course whose prior objects are the global map, or None."""
    from fastmap_cli.course import load_course

    if spec in (None, "", "none"):
        return None
    if spec == "auto":
        return data.course
    return load_course(spec)


def make_geometry(course, start, path_xy: np.ndarray, params: SlamParams) -> GridGeometry:
    res = params.resolution
    if course is not None:
        x0, y0, x1, y1 = course.world
        k = math.ceil(params.map.margin / res)
        return GridGeometry.covering(x0 - k * res, y0 - k * res, x1 + k * res, y1 + k * res, res)
    half = params.map.size / 2.0
    xs = np.concatenate([[start[0] - half, start[0] + half], path_xy[:, 0] - params.map.margin, path_xy[:, 0] + params.map.margin])
    ys = np.concatenate([[start[1] - half, start[1] + half], path_xy[:, 1] - params.map.margin, path_xy[:, 1] + params.map.margin])
    x0 = math.floor(xs.min() / res) * res
    y0 = math.floor(ys.min() / res) * res
    return GridGeometry.covering(x0, y0, xs.max(), ys.max(), res)


def dead_reckoning(start, iterations: list[Iteration]) -> np.ndarray:
    """(K, 3) poses at the end of each iteration from the commanded velocities alone."""
    pose = np.asarray(start, np.float64)
    out = np.empty((len(iterations), 3))
    for k, it in enumerate(iterations):
        pose = integrate_pose(pose, it.velocity, it.t1 - it.t0)
        out[k] = pose
    return out


def warm_up() -> float:
    """Compile (or load from cache) the numba kernels; returns the seconds it took."""
    t = time.perf_counter()
    geo = GridGeometry(0.0, 0.0, 0.1, 8, 8)
    m = SharedMap(2, geo, ob.model_vector(0.1, 1 / 3), pool_slots=256)
    f = ParticleFilter(m, (0.4, 0.4, 0.0), np.random.default_rng(0), SlamParams().motion, SlamParams().filter, 0.17)
    beams = np.zeros((2, ob.BEAM_FIELDS))
    beams[:, ob.B_RANGE] = 0.3
    beams[:, ob.B_SIGMA] = 0.02
    beams[:, ob.B_LINES] = (1, 3)
    beams[:, ob.B_KIND] = (0, 1)
    beams[:, ob.B_HALF] = (0.0, 0.2)
    beams[:, ob.B_FREE_W] = beams[:, ob.B_STOP_W] = 1.0
    beams[:, ob.B_EPS] = 0.1
    beams[:, ob.B_UNIFORM] = 1.0
    for _ in range(3):
        f.step(np.array([0.05, 0.0, 0.1]), 0.3, np.array([0.0, 1.0]), beams)
    m.cell_values(0)
    return time.perf_counter() - t


# ----------------------------------------------------------------------------- the job


def run_slam(log_path, params: SlamParams, outdir, progress: Callable[[int, int, float], None] | None = None) -> dict:
    """Run DP-SLAM on a raw log; write OUTDIR/result.mcap, map.png, metrics.json; return the metrics."""
    from fastmap_cli.log import LogWriter
    from fastmap_cli.log import foxglove as fx

    params.validate()
    outdir = Path(outdir)
    if outdir.exists() and not outdir.is_dir():
        raise UserError(outdir, "output exists and is not a directory")
    from fastmap_cli.log import LogReader
    from fastmap_cli.slam import laser

    reader = LogReader(log_path)
    log_checks.check_reader(reader, log_path)
    if laser.is_laser_description(reader.metadata.get("robot")):
        return run_laser_slam(laser.read_laser_log(log_path, reader), params, outdir, progress)
    data = read_log(log_path)
    prior_course = resolve_prior(params.prior, data)
    truth_course = data.course
    frame_course = prior_course or truth_course
    if frame_course is not None:
        start = np.asarray(frame_course.start, np.float64)
    elif data.truth is not None:
        start = data.truth[0].copy()
    else:
        start = np.zeros(3)
    iterations = build_iterations(data, params)
    if not iterations:
        raise UserError(log_path, "log has no motion ticks to iterate over")
    dr = dead_reckoning(start, iterations)
    geo = budget.checked_geometry(make_geometry, frame_course, start, np.vstack([start[None, :2], dr[:, :2]]), params, log_path)
    prior_d = prior_h = None
    if prior_course is not None:
        from fastmap_cli.slam.prior import prior_arrays

        prior_d, prior_h = prior_arrays(prior_course, geo, params.map)
    outdir.mkdir(parents=True, exist_ok=True)

    jit_s = warm_up()
    settle_memory()
    model = ob.model_vector(params.model.tweak_d, params.model.tweak_h, params.model.k_sigma, params.model.tau_max,
                            params.model.robust_update, params.sonar.share_stops)
    dpmap = SharedMap(params.particles, geo, model, prior_d=prior_d, prior_h=prior_h, fade=params.map.fade)
    rng = np.random.default_rng(params.seed)
    base_radius = float(data.description["wheels"]["base_radius"])
    pf = ParticleFilter(dpmap, start, rng, params.motion, params.filter, base_radius)

    tmp = outdir / "result.mcap.partial"
    final = outdir / "result.mcap"
    meta = {"robot": data.description, "slam": params.to_dict()}
    if "source" in data.metadata:
        meta["source"] = data.metadata["source"]
    seconds, online = [], []
    stats_rows = []
    n_iter = len(iterations)
    sub = np.random.default_rng(params.seed + 1)
    try:
        with LogWriter(tmp, metadata=meta) as w:
            if prior_d is not None:
                occ_prior = extract.occupancy(prior_d, prior_h, geo.resolution, geo.shape)
                w.write("/slam/prior_map", 0, fx.grid_message(0, occ_prior, geo.origin, geo.resolution))
            for k, it in enumerate(iterations):
                st = pf.step(it.velocity, it.t1 - it.t0, it.taus, it.beams)
                seconds.append(st.seconds)
                online.append(st.best_pose)
                stats_rows.append(_write_iteration(w, k, it.t1, st, dr[k], pf, dpmap, geo, params, sub, n_iter))
                if progress is not None:
                    progress(k + 1, n_iter, float(np.mean(seconds)))
            t_end = int(round(iterations[-1].t1 * 1e9))
            best, best_occ = _write_final_maps(w, pf, dpmap, geo, params, t_end)
        os.replace(tmp, final)
    finally:
        if tmp.exists():
            tmp.unlink()

    lineage = pf.lineage(best)
    t_iter = np.array([it.t1 for it in iterations])
    result = {
        "log": str(log_path),
        "particles": params.particles,
        "resolution": params.resolution,
        "seed": params.seed,
        "prior": None if prior_course is None else prior_course.name,
        "iterations": n_iter,
        "seconds_per_iteration_mean": float(np.mean(seconds)),
        "seconds_per_iteration_p95": float(np.percentile(seconds, 95)),
        "seconds_total": float(np.sum(seconds)),
        "jit_seconds": jit_s,
        "peak_memory_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "map_memory_mb": dpmap.nbytes() / 2**20,
        "tree_nodes": dpmap.tree_nodes,
        "grid_entries": dpmap.grid_entries,
        "resampled_iterations": int(sum(r["resampled"] for r in stats_rows)),
        "mean_ess": float(np.mean([r["ess"] for r in stats_rows])),
        "min_distinct_parents_when_resampled": int(min([r["distinct_parents"] for r in stats_rows if r["resampled"]], default=params.particles)),
        "mean_distinct_parents_when_resampled": float(np.mean([r["distinct_parents"] for r in stats_rows if r["resampled"]])) if any(r["resampled"] for r in stats_rows) else float(params.particles),
    }
    result.update(evaluate_result(data, truth_course, prior_course, geo, best_occ, lineage, np.asarray(online), dr, t_iter, params))
    if params.output.png:
        _write_png(outdir / "map.png", best_occ, geo, lineage, dr, data, truth_course, prior_course, params)
    _write_json(outdir / "metrics.json", result)
    return result


def _write_iteration(w, k: int, t: float, st, dead_reckoning_pose, pf, dpmap, geo, params, sub, n_iter: int) -> dict:
    """Write iteration k's best pose, dead reckoning, particles (subsampled), stats and, at
    intervals, the best particle's map to result.mcap; returns the stats row."""
    from fastmap_cli.log import foxglove as fx

    t_ns = int(round(t * 1e9))
    w.write("/slam/pose", t_ns, fx.pose_in_frame(t_ns, *st.best_pose))
    w.write("/slam/dead_reckoning", t_ns, fx.pose_in_frame(t_ns, *dead_reckoning_pose))
    poses = pf.poses
    if len(poses) > params.output.particle_poses:
        poses = poses[np.sort(sub.choice(len(poses), params.output.particle_poses, replace=False))]
    w.write("/slam/particles", t_ns, fx.poses_in_frame(t_ns, poses[:, 0], poses[:, 1], poses[:, 2]))
    row = {"iteration": k, "t": t, "ess": st.ess, "distinct_parents": st.distinct_parents,
           "seconds": st.seconds, "n_particles": pf.n, "tree_nodes": dpmap.tree_nodes,
           "grid_entries": dpmap.grid_entries, "resampled": st.resampled,
           "best_log_weight": st.best_log_weight}
    w.write("/slam/stats", t_ns, row)
    if params.output.map_every and (k + 1) % params.output.map_every == 0 and k + 1 < n_iter:
        occ = extract.particle_occupancy(dpmap, st.best)
        w.write("/slam/map", t_ns, fx.grid_message(t_ns, occ, geo.origin, geo.resolution))
    return row


def _write_final_maps(w, pf, dpmap, geo: GridGeometry, params: SlamParams, t_end: int):
    """Write the best particle's /slam/map and the top distinct maps; return (best, its occupancy)."""
    from fastmap_cli.log import foxglove as fx

    best = pf.best_index()
    best_occ = extract.particle_occupancy(dpmap, best)
    w.write("/slam/map", t_end, fx.grid_message(t_end, best_occ, geo.origin, geo.resolution))
    order = np.argsort(-pf.logw, kind="stable")
    shown, k = set(), 0
    for j in order:
        node = int(dpmap.node[j])
        if node in shown:
            continue
        shown.add(node)
        occ = best_occ if k == 0 else extract.particle_occupancy(dpmap, int(j))
        w.write(f"/slam/top_maps/{k}", t_end, fx.grid_message(t_end, occ, geo.origin, geo.resolution))
        k += 1
        if k >= params.output.top_maps:
            break
    return best, best_occ


def _filter_summary(stats_rows: list[dict], seconds: list[float], n_particles: int) -> dict:
    res = [r for r in stats_rows if r["resampled"]]
    return {
        "seconds_per_iteration_mean": float(np.mean(seconds)),
        "seconds_per_iteration_p95": float(np.percentile(seconds, 95)),
        "seconds_total": float(np.sum(seconds)),
        "resampled_iterations": len(res),
        "mean_ess": float(np.mean([r["ess"] for r in stats_rows])),
        "min_distinct_parents_when_resampled": int(min([r["distinct_parents"] for r in res], default=n_particles)),
        "mean_distinct_parents_when_resampled": float(np.mean([r["distinct_parents"] for r in res])) if res else float(n_particles),
    }


# ----------------------------------------------------------------------------- laser logs


def laser_geometry(path_xy: np.ndarray, reach: float, resolution: float) -> GridGeometry:
    """A grid covering the odometry path plus the laser's reach (m) around it."""
    x0 = math.floor((path_xy[:, 0].min() - reach) / resolution) * resolution
    y0 = math.floor((path_xy[:, 1].min() - reach) / resolution) * resolution
    return GridGeometry.covering(x0, y0, path_xy[:, 0].max() + reach, path_xy[:, 1].max() + reach, resolution)


def run_laser_slam(log, params: SlamParams, outdir, progress: Callable[[int, int, float], None] | None = None) -> dict:
    """DP-SLAM on a laser log (``laser.LaserLog``): one iteration per odometry + scan pair.

    Motion: differential drive from the odometry deltas (``odometry``); readings: the scan's
    used beams as lines (``laser``); no truth, so the metrics are the scan-consistency
    scores of the SLAM trajectory and of raw odometry (``consistency``).
    """
    from fastmap_cli.log import LogWriter
    from fastmap_cli.slam import consistency as cs
    from fastmap_cli.slam import laser
    from fastmap_cli.slam.odometry import OdometryFilter, odometry_deltas

    outdir = Path(outdir)
    if params.prior not in (None, "", "none", "auto"):
        raise UserError("--prior", "laser logs have no course frame: a prior map cannot be used")
    if not params.laser.likelihood_power > 0:
        raise UserError("--set", f"laser.likelihood_power: must be > 0 (got {params.laser.likelihood_power})")
    max_range = laser.no_return_threshold(log.max_range, params.laser)
    odom = log.odometry
    used = laser.used_beams(log.ranges, max_range, params.laser)
    beams = [laser.scan_rows(log.ranges[k], log.angles, log.mount, max_range, params.laser) for k in range(len(odom))]
    deltas = odometry_deltas(odom)
    reach = float(np.max(log.ranges[used], initial=0.0)) + params.map.margin
    geo = budget.checked_laser_geometry(laser_geometry, odom[:, :2], reach, params, log.path)
    outdir.mkdir(parents=True, exist_ok=True)

    jit_s = warm_up()
    settle_memory()
    model = ob.model_vector(params.model.tweak_d, params.model.tweak_h, params.model.k_sigma, params.model.tau_max,
                            params.model.robust_update)
    dpmap = SharedMap(params.particles, geo, model, fade=params.map.fade)
    fp = dataclasses.replace(params.filter, likelihood_power=params.laser.likelihood_power)
    pf = OdometryFilter(dpmap, odom[0], np.random.default_rng(params.seed), params.odometry, fp)
    tmp, final = outdir / "result.mcap.partial", outdir / "result.mcap"
    meta = {"robot": log.description, "slam": params.to_dict()}
    if "source" in log.metadata:
        meta["source"] = log.metadata["source"]
    seconds, online, stats_rows = [], [], []
    n_iter = len(odom)
    sub = np.random.default_rng(params.seed + 1)
    try:
        with LogWriter(tmp, metadata=meta) as w:
            for k in range(n_iter):
                st = pf.step(deltas[k], beams[k])
                seconds.append(st.seconds)
                online.append(st.best_pose)
                stats_rows.append(_write_iteration(w, k, float(log.t[k]), st, odom[k], pf, dpmap, geo, params, sub,
                                                   n_iter))
                if progress is not None:
                    progress(k + 1, n_iter, float(np.mean(seconds)))
            best, best_occ = _write_final_maps(w, pf, dpmap, geo, params, int(round(log.t[-1] * 1e9)))
        os.replace(tmp, final)
    finally:
        if tmp.exists():
            tmp.unlink()

    lineage = pf.lineage(best)
    thr = params.map.occupied_threshold
    slam_score, _ = cs.scan_consistency(lineage, beams, laser.endpoints(lineage, log.ranges, log.angles, log.mount, used),
                                        geo, model, thr)
    odom_score, odom_occ = cs.scan_consistency(odom, beams, laser.endpoints(odom, log.ranges, log.angles, log.mount, used),
                                               geo, model, thr)
    result = {
        "log": str(log.path), "particles": params.particles, "resolution": params.resolution, "seed": params.seed,
        "prior": None, "iterations": n_iter, "motion_model": "differential", "beams_used": int(used.sum()),
        "no_return_threshold_m": max_range,
    }
    result.update(_filter_summary(stats_rows, seconds, params.particles))
    result.update({
        "jit_seconds": jit_s,
        "peak_memory_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "map_memory_mb": dpmap.nbytes() / 2**20,
        "tree_nodes": dpmap.tree_nodes,
        "grid_entries": dpmap.grid_entries,
        "scan_consistency": slam_score,
        "odometry_scan_consistency": odom_score,
        "scan_consistency_definition": ("fraction of used beam endpoints within one cell of an occupied cell "
                                        "(occupancy > map.occupied_threshold) of the map that one noise-free "
                                        "particle writes from all scans at the trajectory's poses"),
        "final_odometry_offset_m": float(np.hypot(*(lineage[-1, :2] - odom[-1, :2]))),
    })
    if params.output.png:
        from fastmap_cli.render import render_map_png

        title = f"fastmap slam: {params.particles} particles, {params.resolution * 100:g} cm, laser"
        render_map_png(outdir / "map.png", best_occ, geo.origin, geo.resolution,
                       trajectories={"estimate": lineage[:, :2], "odometry": odom[:, :2]}, title=title)
    _write_json(outdir / "metrics.json", result)
    return result


def evaluate_result(data: LogData, truth_course, prior_course, geo: GridGeometry, occ, lineage, online, dr, t_iter,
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
            from fastmap_cli.slam.prior import course_masks

            outline, free = course_masks(truth_course, geo, "truth")
            # cells inside closed objects can never be observed: not scored
            region = mt.near_path(data.truth[:, :2], geo, params.output.metrics_range) & (outline | free)
            out.update(mt.map_scores(occ, outline, region, params.map.occupied_threshold))
            out["metrics_range_m"] = params.output.metrics_range
            if prior_course is not None:
                changes = mt.changes_between(truth_course.objects, prior_course.prior_objects)
                out["changed_objects"] = mt.changed_object_report(changes, occ, outline, geo, params.map.occupied_threshold)
    return out


def _write_png(path: Path, occ, geo, lineage, dr, data, truth_course, prior_course, params) -> None:
    from fastmap_cli.render import render_map_png

    trajs = {"estimate": lineage[:, :2], "dead_reckoning": dr[:, :2]}
    if data.truth is not None:
        trajs["truth"] = data.truth[:, :2]
    segs = truth_course.segments("truth")[0] if truth_course is not None else None
    prior = None
    if prior_course is not None:
        from fastmap_cli.slam.prior import course_masks

        full, _ = course_masks(prior_course, geo, "prior")
        prior = (full.astype(np.float32), geo.origin, geo.resolution)
    title = f"fastmap slam: {params.particles} particles, {params.resolution * 100:g} cm"
    render_map_png(path, occ, geo.origin, geo.resolution, trajectories=trajs, segments=segs, title=title, prior=prior)


def _write_json(path: Path, obj: dict) -> None:
    tmp = path.with_name(path.name + ".partial")
    tmp.write_text(json.dumps(_clean(obj), indent=2) + "\n")
    os.replace(tmp, path)


def _clean(v):
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if isinstance(v, (np.floating, float)):
        f = float(v)
        return f if math.isfinite(f) else None
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.bool_):
        return bool(v)
    return v
