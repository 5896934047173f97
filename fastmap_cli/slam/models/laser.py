"""Laser logs (imported DP-SLAM logs): reading /odom/pose + /laser/scan, and scans -> beam rows.

Each laser beam is a single line, exactly like an IR beam (``observation.KIND_LINE``).
Readings at or beyond the no-return threshold (``calibration.laser.max_range`` unless
``laser.max_range`` overrides it) say "nothing seen": never a hit; with
``laser.no_return_range`` > 0 they are free space up to that range (``KIND_FREE`` lines:
scored by the chance of passing every cell, written without a stop), else not used. ``laser.beam_step``
keeps every k-th beam (1 = all 181 of loop5).

Iteration k of a laser log is the pair (odometry k, scan k), both at the scan's time.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fastmap_cli.errors import UserError
from fastmap_cli.robot_description import sensors_of_kind
from fastmap_cli.slam.models import observation as ob
from fastmap_cli.slam.params import LaserParams

ODOM_TOPIC = "/odom/pose"
SCAN_TOPIC = "/laser/scan"


@dataclass
class LaserLog:
    path: Path
    description: dict
    metadata: dict
    t: np.ndarray              # (K,) s, time of scan k (and of its odometry)
    odometry: np.ndarray       # (K, 3) m, m, rad as logged
    ranges: np.ndarray         # (K, B) m as logged (no-return readings included)
    angles: np.ndarray         # (B,) rad, beam angles in the laser frame
    mount: np.ndarray          # (3,) laser mount x, y (m), yaw (rad) in the robot frame
    max_range: float           # m, no-return threshold from the robot description


def is_laser_description(description) -> bool:
    """True when a robot description says the motion is known from odometry (laser logs)."""
    return isinstance(description, dict) and (description.get("motion") or {}).get("model") == "differential"


def read_laser_log(path, reader=None) -> LaserLog:
    """Read odometry and scans of a laser raw log; UserError if it is not usable.

    Scans are paired with the odometry message of the same log time; a scan without one
    (or odometry without a scan) is an error, not silently shifted.
    """
    from fastmap_cli.log import LogReader

    path = Path(path)
    reader = reader or LogReader(path)
    desc = reader.metadata.get("robot")
    if not is_laser_description(desc):
        raise UserError(path, "robot description does not say motion model 'differential' (not a laser log)")
    lasers = sensors_of_kind(desc, "laser")
    if len(lasers) != 1:
        raise UserError(path, f"robot description has {len(lasers)} laser sensors (expected 1)")
    cal = (desc.get("calibration") or {}).get("laser") or {}
    try:
        max_range = float(cal["max_range"])
        mount = np.array([float(lasers[0]["x"]), float(lasers[0]["y"]), float(lasers[0]["yaw"])])
    except (KeyError, TypeError, ValueError) as exc:
        raise UserError(path, f"robot description: laser calibration or mount incomplete ({exc})") from None
    odom_topic = (desc.get("motion") or {}).get("odometry_topic", ODOM_TOPIC)
    counts = reader.counts()
    for topic in (odom_topic, SCAN_TOPIC):
        if counts.get(topic, 0) == 0:
            raise UserError(path, f"log has no {topic} messages")
    odom_t, odom = [], []
    for t_ns, m in reader.read_topic(odom_topic):
        try:
            odom_t.append(int(t_ns))
            odom.append((float(m["x"]), float(m["y"]), float(m["theta"])))
        except (KeyError, TypeError, ValueError) as exc:
            raise UserError(path, f"bad {odom_topic} message at {t_ns} ns: {exc}") from None
    scan_t, ranges, angles = [], [], None
    for t_ns, m in reader.read_topic(SCAN_TOPIC):
        try:
            r = np.asarray([float(v) for v in m["ranges"]], np.float64)
            a0, a1 = float(m["start_angle"]), float(m["end_angle"])
        except (KeyError, TypeError, ValueError) as exc:
            raise UserError(path, f"bad {SCAN_TOPIC} message at {t_ns} ns: {exc}") from None
        if angles is None:
            angles = np.linspace(a0, a1, len(r)) if len(r) > 1 else np.array([a0])
        elif len(r) != len(angles):
            raise UserError(path, f"{SCAN_TOPIC} message at {t_ns} ns has {len(r)} ranges (earlier ones {len(angles)})")
        scan_t.append(int(t_ns))
        ranges.append(r)
    if odom_t != scan_t:
        raise UserError(path, f"{odom_topic} and {SCAN_TOPIC} are not paired one to one by time "
                              f"({len(odom_t)} odometry, {len(scan_t)} scans)")
    return LaserLog(path=path, description=desc, metadata=dict(reader.metadata),
                    t=np.asarray(scan_t, np.float64) * 1e-9, odometry=np.asarray(odom, np.float64).reshape(-1, 3),
                    ranges=np.vstack(ranges), angles=np.asarray(angles, np.float64), mount=mount, max_range=max_range)


def no_return_threshold(log_max_range: float, p: LaserParams) -> float:
    return p.max_range if p.max_range > 0 else float(log_max_range)


def used_beams(ranges: np.ndarray, max_range: float, p: LaserParams, first_scan: int = 0) -> np.ndarray:
    """Boolean mask (K, B) of the readings used as hits: every beam_step-th beam, in range
    (row k is scan ``first_scan + k``: with ``rotate_beams`` its beams start at that scan
    number modulo beam_step)."""
    if not isinstance(p.beam_step, int) or p.beam_step < 1:
        raise UserError("--set", f"laser.beam_step: must be an integer >= 1 (got {p.beam_step})")
    r = np.asarray(ranges, np.float64)
    return _on_beam_step(r.shape, p, first_scan) & np.isfinite(r) & (r >= p.min_range) & (r < max_range)


def scan_rows(ranges: np.ndarray, angles: np.ndarray, mount: np.ndarray, max_range: float, p: LaserParams,
              slot: int = 0, scan: int = 0) -> np.ndarray:
    """Beam table rows (k, BEAM_FIELDS) of scan number ``scan``: ranges (B,) m at angles (B,) rad.

    The line of beam j starts at the laser's mount and points at mount yaw + angles[j].
    """
    r = np.asarray(ranges, np.float64)[None, :]
    sel = used_beams(r, max_range, p, scan)[0]
    rr = r[0, sel]
    rows = ob.beam_rows(len(rr), kind=ob.KIND_LINE, slot=slot, mount=_mounts(mount, angles, sel), rng=rr,
                        sigma=p.sigma + p.sigma_per_m * rr, half=0.0, lines=1, free_w=p.free_weight,
                        stop_w=p.stop_weight, eps=p.outlier,
                        uniform=p.outlier_density if p.outlier_density > 0 else 1.0 / max_range)
    if p.no_return_range <= 0:
        return rows
    free = no_return_beams(r, max_range, p, scan)[0]
    free_rows = ob.beam_rows(int(free.sum()), kind=ob.KIND_FREE, slot=slot, mount=_mounts(mount, angles, free),
                             rng=p.no_return_range, lines=1, free_w=p.free_weight, eps=p.outlier)
    return np.concatenate([rows, free_rows])


def _mounts(mount: np.ndarray, angles: np.ndarray, sel: np.ndarray) -> np.ndarray:
    """(k, 3) mounts x, y (m), yaw (rad) of the k selected beams (``sel`` (B,) bool)."""
    out = np.empty((int(sel.sum()), 3))
    out[:, 0] = mount[0]
    out[:, 1] = mount[1]
    out[:, 2] = mount[2] + np.asarray(angles, np.float64)[sel]
    return out


def no_return_beams(ranges: np.ndarray, max_range: float, p: LaserParams, first_scan: int = 0) -> np.ndarray:
    """Boolean mask (K, B) of the no-return readings used as free space (``laser.no_return_range``
    > 0): every beam_step-th beam (as ``used_beams``) at or beyond the no-return threshold."""
    r = np.asarray(ranges, np.float64)
    if p.no_return_range <= 0:
        return np.zeros(r.shape, bool)
    return _on_beam_step(r.shape, p, first_scan) & np.isfinite(r) & (r >= max_range)


def _on_beam_step(shape: tuple[int, int], p: LaserParams, first_scan: int) -> np.ndarray:
    """Boolean mask (K, B): True on every ``beam_step``-th beam of every scan, from beam 0, or
    (``rotate_beams``) from beam (first_scan + k) mod beam_step on row k."""
    k, b = shape
    first = (first_scan + np.arange(k)) if p.rotate_beams else np.zeros(k, np.int64)
    return (np.arange(b)[None, :] - first[:, None]) % p.beam_step == 0


def endpoints(poses: np.ndarray, ranges: np.ndarray, angles: np.ndarray, mount: np.ndarray,
              used: np.ndarray) -> np.ndarray:
    """(M, 2) world x, y (m) of the used beams' endpoints, scan k seen from poses[k] (K, 3)."""
    poses = np.asarray(poses, np.float64)
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    sx = poses[:, 0] + c * mount[0] - s * mount[1]
    sy = poses[:, 1] + s * mount[0] + c * mount[1]
    a = poses[:, 2:3] + mount[2] + np.asarray(angles)[None, :]
    ex = sx[:, None] + ranges * np.cos(a)
    ey = sy[:, None] + ranges * np.sin(a)
    return np.stack([ex[used], ey[used]], axis=1)
