"""Sensor beams in the world: each IR reading as a line, each sonar reading as its fan.

Beams are placed at the robot pose of a chosen track (estimate, else truth, else dead
reckoning) at the time each reading was sampled, and coloured by status: used, dropped
(outside the trusted range, drawn to max range) or time-out (sonar only, drawn to max range).
Geometry is vectorised over all readings at once.
"""

from __future__ import annotations

import numpy as np

from fastmap_cli.robot_description import sensor_mounts, sensors_of_kind
from fastmap_cli.viewer.readings import DROPPED, TIMEOUT, USED, ir_readings, sonar_readings
from fastmap_cli.viewer.trajectories import poses_at

STATUS_RGB = {
    USED: (0, 200, 220),  # cyan
    DROPPED: (165, 165, 165),  # grey
    TIMEOUT: (150, 70, 230),  # purple
}
Z_BEAMS = 0.008
FAN_POINTS = 9  # points on a sonar fan's arc


def sensor_origins(poses: np.ndarray, mount: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World (x, y, beam angle) of each sensor, shapes (N, n), from poses (N, 3) or (N, n, 3)."""
    if poses.ndim == 2:
        poses = poses[:, None, :]
    px, py, th = poses[..., 0], poses[..., 1], poses[..., 2]
    c, s = np.cos(th), np.sin(th)
    ox = px + c * mount[:, 0] - s * mount[:, 1]
    oy = py + s * mount[:, 0] + c * mount[:, 1]
    return ox, oy, th + mount[:, 2]


def draw_length(metres: np.ndarray, status: np.ndarray, max_range: float) -> np.ndarray:
    """Length to draw: the reading when used, else up to max range."""
    m = np.where(np.isfinite(metres), metres, max_range)
    return np.where(status == USED, m, np.minimum(m, max_range))


def ir_strips(poses, mount, length) -> np.ndarray:
    """(N*n, 2, 3) lines from each IR sensor along its axis."""
    ox, oy, ang = sensor_origins(poses, mount)
    out = np.empty(ox.shape + (2, 3))
    out[..., 0, 0], out[..., 0, 1] = ox, oy
    out[..., 1, 0] = ox + np.cos(ang) * length
    out[..., 1, 1] = oy + np.sin(ang) * length
    out[..., 2] = Z_BEAMS
    return out.reshape(-1, 2, 3)


def sonar_strips(poses, mount, length, half_angle: float) -> np.ndarray:
    """(N*n, FAN_POINTS + 2, 3) closed fans: sensor, arc of +-half_angle at ``length``, sensor."""
    ox, oy, ang = sensor_origins(poses, mount)
    offs = np.linspace(-half_angle, half_angle, FAN_POINTS)
    a = ang[..., None] + offs  # (N, n, F)
    out = np.empty(ox.shape + (FAN_POINTS + 2, 3))
    out[..., 0, 0], out[..., 0, 1] = ox, oy
    out[..., -1, 0], out[..., -1, 1] = ox, oy
    out[..., 1:-1, 0] = ox[..., None] + np.cos(a) * length[..., None]
    out[..., 1:-1, 1] = oy[..., None] + np.sin(a) * length[..., None]
    out[..., 2] = Z_BEAMS
    return out.reshape(-1, FAN_POINTS + 2, 3)


def status_colours(status: np.ndarray) -> np.ndarray:
    lut = np.array([STATUS_RGB[USED], STATUS_RGB[DROPPED], STATUS_RGB[TIMEOUT]], dtype=np.uint8)
    return lut[np.asarray(status, dtype=np.int64).reshape(-1)]


def _send(rec, rr, entity, t, strips, status, per_row):
    columns = rr.LineStrips3D.columns(strips=strips, colors=status_colours(status))
    rec.send_columns(
        entity,
        indexes=[rr.TimeColumn("time", duration=t)],
        columns=columns.partition(np.full(len(t), per_row)),
    )
    rec.log(entity, rr.LineStrips3D.from_fields(radii=[0.003]), static=True)


def beam_problem(raw, kind: str) -> str | None:
    """Why the readings of ``kind`` ("ir" or "sonar") cannot be drawn, or None if they can."""
    readings = raw.ir_adc if kind == "ir" else raw.us_ticks
    if len(readings) == 0:
        return None
    n_mounts = len(sensors_of_kind(raw.robot, kind)) if raw.robot and "sensors" in raw.robot else 0
    if readings.shape[1] != n_mounts:
        return f"{readings.shape[1]} {kind} readings per message but the robot description has {n_mounts} {kind} mounts"
    cal = (raw.robot.get("calibration") or {}).get(kind)
    need = ("a", "b") if kind == "ir" else ("tick_s", "speed_of_sound")
    if not cal or any(k not in cal for k in need):
        return f"the robot description has no {kind} calibration ({', '.join(need)})"
    return None


def log_ir_beams(rec, rr, entity: str, raw, track: np.ndarray) -> dict[str, int]:
    """IR lines at the track's pose at each /ir/adc time; returns counts per status
    ({} when there is nothing to draw; check :func:`beam_problem` first)."""
    mount = sensor_mounts(raw.robot, "ir")
    if len(raw.ir_t) == 0 or beam_problem(raw, "ir"):
        return {}
    metres, status = ir_readings(raw.ir_adc, raw.robot["calibration"])
    length = draw_length(metres, status, raw.robot["calibration"]["ir"].get("max_range", 0.8))
    strips = ir_strips(poses_at(track, raw.ir_t), mount, length)
    _send(rec, rr, entity, raw.ir_t, strips, status, len(mount))
    return _counts(status)


def log_sonar_beams(rec, rr, entity: str, raw, track: np.ndarray) -> dict[str, int]:
    """Sonar fans at the track's pose when each sonar fired; returns counts per status."""
    mount = sensor_mounts(raw.robot, "sonar")
    if len(raw.us_t) == 0 or beam_problem(raw, "sonar"):
        return {}
    cal = raw.robot["calibration"]["sonar"]
    metres, status = sonar_readings(raw.us_ticks, raw.robot["calibration"])
    length = draw_length(metres, status, cal.get("max_range", 3.0))
    poses = poses_at(track, raw.us_sample_t)  # (M, n, 3): each sonar at its own firing time
    strips = sonar_strips(poses, mount, length, float(cal.get("half_angle", np.radians(15.0))))
    _send(rec, rr, entity, raw.us_t, strips, status, len(mount))
    return _counts(status)


def _counts(status: np.ndarray) -> dict[str, int]:
    return {
        "used": int(np.sum(status == USED)),
        "dropped": int(np.sum(status == DROPPED)),
        "time-out": int(np.sum(status == TIMEOUT)),
    }


def laser_hits(poses: np.ndarray, mount, angles: np.ndarray, ranges: np.ndarray, min_range: float, max_range: float):
    """World (x, y) of every laser return, scan by scan: (points (H, 2), per-scan counts (L,)).

    A reading is a return when ``min_range <= r < max_range`` (>= max_range = no return)."""
    mx, my, myaw = mount
    m = np.array([[mx, my, myaw]])
    ox, oy, base = sensor_origins(poses, m)  # (L, 1)
    ang = base + angles  # (L, B)
    ok = (ranges >= min_range) & (ranges < max_range) & np.isfinite(ranges)
    hx = ox + np.cos(ang) * ranges
    hy = oy + np.sin(ang) * ranges
    return np.column_stack([hx[ok], hy[ok]]), ok.sum(axis=1)


def log_laser_scans(rec, rr, entity: str, raw, track: np.ndarray) -> dict[str, int]:
    """Each scan's returns as points at the track's pose; returns counts (used / dropped)."""
    if len(raw.laser_t) == 0:
        return {}
    cal = ((raw.robot or {}).get("calibration") or {}).get("laser", {})
    hits, per_scan = laser_hits(
        poses_at(track, raw.laser_t), raw.laser_mount, raw.laser_angles, raw.laser_ranges,
        float(cal.get("min_range", 0.0)), float(cal.get("max_range", np.inf)),
    )  # fmt: skip
    pos = np.column_stack([hits, np.full(len(hits), Z_BEAMS)])
    rec.send_columns(
        entity,
        indexes=[rr.TimeColumn("time", duration=raw.laser_t)],
        columns=rr.Points3D.columns(positions=pos).partition(per_scan),
    )
    rec.log(entity, rr.Points3D.from_fields(colors=[STATUS_RGB[USED]], radii=[0.02]), static=True)
    return {"used": int(per_scan.sum()), "dropped": int(raw.laser_ranges.size - per_scan.sum()), "time-out": 0}
