"""A SLAM job's inputs: a raw log turned into iterations, a grid, a prior and a motion model.

``load_job(log_path, params) -> Job`` reads either kind of log:

- a robot or simulator log (``/motor/pots``, ``/ir/adc``, ``/us/ticks``): an iteration is
  one motion tick; the pot codes at t_k drive the robot until t_{k+1}; the IR and sonar
  readings taken in (t_k, t_{k+1}] are scored at the poses the particles had when each was
  taken (omni-wheel motion, ``motion.OmniMotion``);
- a laser log (robot description motion model "differential", ``fastmap import dpslam``):
  an iteration is one odometry + scan pair, moved by the odometry delta
  (``odometry.OdometryMotion``).

Every iteration carries its own motion (``Iteration.motion``), so one filter step serves both.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fastmap_cli.course import load_course, parse_course
from fastmap_cli.errors import UserError
from fastmap_cli.kinematics import integrate_pose, pots_to_body_velocity
from fastmap_cli.log import LogReader
from fastmap_cli.robot_description import sensor_mounts
from fastmap_cli.slam import budget, log_checks
from fastmap_cli.slam.models import laser
from fastmap_cli.slam.models import observation as ob
from fastmap_cli.slam.models import sensor_models as sm
from fastmap_cli.slam.models.contact import ContactMap, contact_map
from fastmap_cli.slam.models.motion import OmniMotion
from fastmap_cli.slam.models.odometry import OdometryMotion, odometry_deltas
from fastmap_cli.slam.params import FilterParams, SlamParams
from fastmap_cli.slam.sharedmap.dpmap import GridGeometry
from fastmap_cli.slam.sharedmap.prior import course_masks, mid_cell_offsets, prior_arrays, prior_surfaces

NEEDED = "/motor/pots"
RANGE_TOPICS = ("/ir/adc", "/us/ticks")


@dataclass
class Iteration:
    t0: float
    t1: float
    motion: np.ndarray        # (3,) omni: commanded body velocity (m/s, m/s, rad/s); laser: odometry delta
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


@dataclass
class Job:
    """Everything a SLAM job needs, from either kind of log."""

    kind: str                             # "omni" (robot / simulator log) or "laser"
    data: object                          # LogData or laser.LaserLog
    iterations: list[Iteration]
    times: np.ndarray                     # (K,) s, end of each iteration
    start: np.ndarray                     # (3,) start pose
    reference: np.ndarray                 # (K, 3) dead reckoning (omni) or raw odometry (laser)
    geometry: GridGeometry
    model: np.ndarray                     # observation model vector
    prior: tuple | None                   # (d, h) prior evidence arrays, or None
    motion: object                        # OmniMotion or OdometryMotion
    filter_params: FilterParams
    prior_course: object | None = None
    truth_course: object | None = None
    meta: dict = dataclasses.field(default_factory=dict)   # result.mcap metadata
    prior_surface: np.ndarray | None = None   # (ny * nx, 3) the prior walls' lines (``map.prior_surfaces``)


def load_job(log_path, params: SlamParams) -> Job:
    """Read a log and prepare its iterations, grid, prior and motion model (UserError if unusable)."""
    reader = LogReader(log_path)
    log_checks.check_reader(reader, log_path)
    if laser.is_laser_description(reader.metadata.get("robot")):
        return _laser_job(laser.read_laser_log(log_path, reader), params)
    return _omni_job(read_log(log_path, reader), params)


def _meta(description: dict, metadata: dict, params: SlamParams) -> dict:
    meta = {"robot": description, "slam": params.to_dict()}
    if "source" in metadata:
        meta["source"] = metadata["source"]
    return meta


def _omni_job(data: LogData, params: SlamParams) -> Job:
    prior_course, frame, start = omni_frame(data, params)
    iterations = build_iterations(data, params)
    if not iterations:
        raise UserError(data.path, "log has no motion ticks to iterate over")
    dr = dead_reckoning(start, iterations)
    return omni_job(data, params, iterations, prior_course, frame, start, dr, np.vstack([start[None, :2], dr[:, :2]]))


def omni_frame(data: LogData, params: SlamParams):
    """(prior course or None, the grid's frame: a course, a ``MapFrame`` or None, the start pose (3,)).

    The frame is the prior's course, else the attached course, else the log's ``map_frame``
    record; without any, the start is the first /truth/pose (or the origin) and the grid
    covers the dead-reckoned path."""
    prior_course = resolve_prior(params.prior, data)
    frame = prior_course or data.course or map_frame(data.metadata, data.path)
    if frame is not None:
        start = np.asarray(frame.start, np.float64)
    elif data.truth is not None:
        start = data.truth[0].copy()
    else:
        start = np.zeros(3)
    return prior_course, frame, start


def prior_contact(prior_course, geo, params: SlamParams, description: dict) -> ContactMap | None:
    """Where a particle touches the prior course's outline (``motion.stall_contact`` > 0 and
    a prior in use), else None."""
    if prior_course is None or params.motion.stall_contact <= 0:
        return None
    outline, _ = course_masks(prior_course, geo, "prior")
    reach = float(description.get("radius", 0.0)) + params.motion.stall_contact
    return contact_map(outline, geo.x0, geo.y0, geo.resolution, reach)


def omni_job(data: LogData, params: SlamParams, iterations, prior_course, frame, start, reference, path_xy,
             times=None) -> Job:
    """The Job of a robot / simulator log from its iterations (a list, or the online mode's growing
    sequence with its ``times`` and ``reference``); ``path_xy`` (P, 2) sizes a grid without a frame."""
    geo = budget.checked_geometry(functools.partial(make_geometry, prior_course=prior_course), frame, start,
                                  path_xy, params, data.path)
    surface = walls = None
    if prior_course is not None and params.map.prior_surfaces:
        surface, walls = prior_surfaces(prior_course, geo)
    prior = prior_arrays(prior_course, geo, params.map, walls=walls) if prior_course is not None else None
    model = ob.model_from_params(params)
    return Job(kind="omni", data=data, iterations=iterations,
               times=np.array([it.t1 for it in iterations]) if times is None else times,
               start=start, reference=reference, geometry=geo, model=model, prior=prior,
               motion=OmniMotion(params.motion, float(data.description["wheels"]["base_radius"]),
                                 prior_contact(prior_course, geo, params, data.description)),
               filter_params=params.filter, prior_course=prior_course, truth_course=data.course,
               meta=_meta(data.description, data.metadata, params), prior_surface=surface)


@dataclass(frozen=True)
class MapFrame:
    """The grid's frame of a log without a course, from its ``map_frame`` metadata record
    (``{"world": [x0, y0, x1, y1] m, "start": [x m, y m, theta rad]}``, written by `fastmap
    record`): a grid known from the start, so that online and offline SLAM use the same one."""

    world: tuple[float, float, float, float]
    start: tuple[float, float, float]
    name: str = "map_frame"


def map_frame(metadata: dict, path) -> MapFrame | None:
    """The log's ``map_frame`` record as a MapFrame, None if it has none (UserError if malformed)."""
    rec = metadata.get("map_frame")
    if rec is None:
        return None
    try:
        world = tuple(float(v) for v in rec["world"])
        start = tuple(float(v) for v in rec["start"])
    except (KeyError, TypeError, ValueError) as exc:
        raise UserError(path, f"bad map_frame metadata record: {exc}") from None
    if len(world) != 4 or len(start) != 3 or not all(map(math.isfinite, world + start)) \
            or not (world[2] > world[0] and world[3] > world[1]):
        raise UserError(path, "bad map_frame metadata record: world must be [x0, y0, x1, y1] with x1 > x0, "
                              "y1 > y0 and start [x, y, theta], all finite")
    return MapFrame(world, start)


def map_frame_record(start, size: float) -> dict:
    """The ``map_frame`` metadata record of a log without a course: a ``size`` m square around ``start``."""
    x, y, th = (float(v) for v in start)
    h = size / 2.0
    return {"world": [x - h, y - h, x + h, y + h], "start": [x, y, th]}


def _laser_job(log, params: SlamParams) -> Job:
    if params.prior not in (None, "", "none", "auto"):
        raise UserError("--prior", "laser logs have no course frame: a prior map cannot be used")
    if not params.laser.likelihood_power > 0:
        raise UserError("--set", f"laser.likelihood_power: must be > 0 (got {params.laser.likelihood_power})")
    max_range = laser.no_return_threshold(log.max_range, params.laser)
    odom = log.odometry
    used = laser.used_beams(log.ranges, max_range, params.laser)
    deltas = odometry_deltas(odom)
    one_slot = np.zeros(1)
    iterations = [Iteration(float(log.t[k]), float(log.t[k]), deltas[k], one_slot,
                            laser.scan_rows(log.ranges[k], log.angles, log.mount, max_range, params.laser, scan=k))
                  for k in range(len(odom))]
    reach = float(np.max(log.ranges[used], initial=0.0)) + params.map.margin
    model = ob.model_from_params(params, laser=True)
    return Job(kind="laser", data=log, iterations=iterations, times=np.asarray(log.t, np.float64),
               start=odom[0].copy(), reference=odom,
               geometry=budget.checked_laser_geometry(laser_geometry, odom[:, :2], reach, params, log.path),
               model=model, prior=None, motion=OdometryMotion(params.odometry),
               filter_params=dataclasses.replace(params.filter, likelihood_power=params.laser.likelihood_power,
                                                 candidates=params.laser.candidates, resample=params.laser.resample,
                                                 cull=0.0),   # laser.cull culls in the kernels (model vector)
               meta=_meta(log.description, log.metadata, params))


# ----------------------------------------------------------------------------- robot / simulator logs


def read_log(path, reader: LogReader | None = None) -> LogData:
    """Read what the SLAM needs from a raw log; UserError if it is not usable."""
    path = Path(path)
    reader = reader if reader is not None else LogReader(path)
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
    n_ir = len(sensor_mounts(desc, "ir"))
    n_us = len(sensor_mounts(desc, "sonar"))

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
    blocks = reading_blocks(data.description, params, data.ir_t, data.ir_adc, data.us_t, data.us_ticks,
                            data.us_sample_t)
    return merge_readings(*blocks)


def reading_blocks(desc: dict, params: SlamParams, ir_t, ir_adc, us_t, us_ticks, us_sample_t, prev_sample_t=None):
    """The usable readings of some consecutive messages as (IR block, sonar block), each
    ``(t s, sensor index, range m)`` arrays in message order (None when the kind is unused).

    ``prev_sample_t`` (n_us,): the sonar sample times of the message before these (a sonar's
    reading repeats in every message until it fires again: only new samples are kept).
    Element-wise arithmetic only, so messages converted in batches of any size give the
    same numbers (the online mode converts them as they come).
    """
    ir_block = us_block = None
    if params.ir.use and len(ir_t):
        a, b = sm.ir_calibration(desc, params.ir)
        r = sm.ir_ranges(ir_adc, a, b, params.ir)
        ii, ss = np.nonzero(np.isfinite(r))
        ir_block = (ir_t[ii], ss, r[ii, ss])
    if params.sonar.use and len(us_t):
        tick_s, c = sm.sonar_calibration(desc)
        r = sm.sonar_ranges(us_ticks, tick_s, c, params.sonar)
        st = us_sample_t
        new = np.ones(st.shape, bool)
        new[1:] = st[1:] != st[:-1]
        if prev_sample_t is not None:
            new[0] = st[0] != prev_sample_t
        ii, ss = np.nonzero(np.isfinite(r) & new)
        us_block = (st[ii, ss], ss, r[ii, ss])
    return ir_block, us_block


def merge_readings(ir_block, us_block):
    """(t, kind, sensor, range) of both blocks, stably sorted by time (IR first on ties)."""
    ts, kinds, sens, rng = [], [], [], []
    for kind, block in ((0, ir_block), (1, us_block)):
        if block is None:
            continue
        ts.append(block[0])
        kinds.append(np.full(len(block[0]), kind, np.int64))
        sens.append(block[1])
        rng.append(block[2])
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
    readings = _readings(data, params)
    out = []
    for k in range(len(pt)):
        t1 = pt[k + 1] if k + 1 < len(pt) else pt[k] + tick
        out.append(make_iteration(k == 0, pt[k], t1, pots[k], readings, desc, params))
    return out


def make_iteration(first: bool, t0, t1, pots, readings, desc: dict, params: SlamParams) -> Iteration:
    """The iteration of the motion tick at ``t0`` (s) driven by ``pots`` until ``t1``, with the
    readings taken in (t0, t1] (the first iteration: every reading up to t1). ``readings``:
    (t, kind, sensor, range) sorted by time (``merge_readings``), holding at least those."""
    t, kind, sensor, ranges = readings
    ir_m, us_m = sensor_mounts(desc, "ir"), sensor_mounts(desc, "sonar")
    n_ir, n_us = len(ir_m), len(us_m)
    lo = 0 if first else np.searchsorted(t, t0, side="right")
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
    beams = ob.beam_rows(len(sel))
    if is_ir.any():
        beams[is_ir] = sm.ir_rows(sensor[sel][is_ir], ranges[sel][is_ir], slot[is_ir], ir_m, params.ir)
    if (~is_ir).any():
        beams[~is_ir] = sm.sonar_rows(sensor[sel][~is_ir], ranges[sel][~is_ir], slot[~is_ir], us_m, params.sonar)
    v = pots_to_body_velocity(pots, desc)
    return Iteration(float(t0), float(t1), v, taus.astype(np.float64), beams)


def resolve_prior(spec: str, data: LogData):
    """The course whose prior objects are the global map, or None."""
    if spec in (None, "", "none"):
        return None
    if spec == "auto":
        return data.course
    return load_course(spec)


def make_geometry(course, start, path_xy: np.ndarray, params: SlamParams, prior_course=None) -> GridGeometry:
    """The grid: ``course``'s world (a course or ``MapFrame``) plus the margin, else the dead-reckoned
    path's span; with ``map.align_prior`` its lines placed by ``prior_course``'s walls."""
    res = params.resolution
    if course is not None:
        x0, y0, x1, y1 = course.world
        k = math.ceil(params.map.margin / res)
        gx0, gy0 = x0 - k * res, y0 - k * res
        if params.map.align_prior and prior_course is not None:
            # the grid's lines moved down to ox + j res: the prior's walls towards cell middles
            # (without a prior the course is only the world's frame: its walls are not known)
            ox, oy = mid_cell_offsets(prior_course, res)
            gx0 -= (gx0 - ox) % res
            gy0 -= (gy0 - oy) % res
        return GridGeometry.covering(gx0, gy0, x1 + k * res, y1 + k * res, res)
    half, margin = params.map.size / 2.0, params.map.margin
    xs = np.concatenate([[start[0] - half, start[0] + half], path_xy[:, 0] - margin, path_xy[:, 0] + margin])
    ys = np.concatenate([[start[1] - half, start[1] + half], path_xy[:, 1] - margin, path_xy[:, 1] + margin])
    x0 = math.floor(xs.min() / res) * res
    y0 = math.floor(ys.min() / res) * res
    return GridGeometry.covering(x0, y0, xs.max(), ys.max(), res)


def dead_reckoning(start, iterations: list[Iteration]) -> np.ndarray:
    """(K, 3) poses at the end of each iteration from the commanded velocities alone."""
    pose = np.asarray(start, np.float64)
    out = np.empty((len(iterations), 3))
    for k, it in enumerate(iterations):
        pose = integrate_pose(pose, it.motion, it.t1 - it.t0)
        out[k] = pose
    return out


# ----------------------------------------------------------------------------- laser logs


def laser_geometry(path_xy: np.ndarray, reach: float, resolution: float) -> GridGeometry:
    """A grid covering the odometry path plus the laser's reach (m) around it."""
    x0 = math.floor((path_xy[:, 0].min() - reach) / resolution) * resolution
    y0 = math.floor((path_xy[:, 1].min() - reach) / resolution) * resolution
    return GridGeometry.covering(x0, y0, path_xy[:, 0].max() + reach, path_xy[:, 1].max() + reach, resolution)
