"""DP-SLAM laser logs (Eliazar & Parr, release 0.1.1) -> fastmap raw logs.

The format is plain text, one record per line::

    Odometry x y theta          # metres, metres, radians, from an arbitrary start
    Laser 181 r1 r2 ... r181    # metres, beams from -90 to +90 degrees in 1-degree steps

Any beam count is accepted (the first ``Laser`` line sets it for the file). The beams span
the field of view ``fov_deg`` (default 180) centred on the robot's heading, laid out by
:func:`beam_angles`: ``ends`` puts the first and last beam on the edges (181 beams:
-90..+90 in 1-degree steps), ``step`` spaces ``fov / n`` from the first edge and leaves the
last edge out (180 beams: -90..+89, the original code's convention), ``auto`` (default)
picks ``ends`` for an odd count and ``step`` for an even one. The layout is recorded in the
robot description (``calibration.laser``: ``beams``, ``start_angle``, ``end_angle``,
``fov_deg``, ``layout``).

Every ``Laser`` line belongs to the ``Odometry`` line just before it; together they are one
scan. Blank lines are ignored. The logs carry no timestamps: scan ``k`` (0-based, counting
the scans that were kept) is given ``t = k * SCAN_PERIOD`` seconds, and the ``source``
metadata says so.

No-return readings: the scanner reports "nothing seen" as a reading at (or, for its error
codes, just above) its maximum range. They are kept unchanged in ``ranges``; a reading is a
no-return exactly when ``range >= robot.calibration.laser.max_range``. loop5 (a SICK LMS in
its 8 m mode, which reports 8183 mm and a few codes up to 8191 mm for "no valid return")
has a plateau of 6,468 readings at 8.183 m plus 258 above it (mostly 8.187 and 8.191 m);
the file's maximum is 8.191001 m and its largest ordinary reading 8.178 m. Hence
``DEFAULT_MAX_RANGE`` = 8.183 m, not the file's maximum: that would turn 6,468 "nothing
seen" readings into phantom walls at 8.18 m.

Output channels: ``/odom/pose`` (fastmap.Pose2D, the odometry as logged) and
``/laser/scan`` (foxglove.LaserScan in frame ``laser``, whose ``pose`` is the laser's mount
in the robot frame), both at the scan's time, odometry first.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from fastmap_cli import __version__, atomic
from fastmap_cli.errors import UserError
from fastmap_cli.log import LogWriter, foxglove, seconds_to_ns

N_BEAMS = 181  # the usual count (SICK LMS, 1-degree steps)
MAX_BEAMS = 100_000  # a sanity cap on the declared count
DEFAULT_FOV_DEG = 180.0
LAYOUTS = ("auto", "ends", "step")
SCAN_PERIOD = 0.1  # s between synthesised scan times
DEFAULT_MAX_RANGE = 8.183  # m, loop5's no-return plateau (SICK LMS 8 m mode)
LASER_ID = "laser0"
LASER_FRAME = "laser"
# The original DP-SLAM's robot carries its laser 0.40 m ahead of the centre of rotation (its
# ThisRobot.h TURN_RADIUS): the logged odometry is the centre's, so a turn in place moves the
# laser along a 0.40 m circle. With the laser at the centre, every corner of loop5 is skewed.
LASER_MOUNT = {"id": LASER_ID, "kind": "laser", "x": 0.40, "y": 0.0, "yaw": 0.0}

ODOM_TOPIC = "/odom/pose"
SCAN_TOPIC = "/laser/scan"


@dataclass(frozen=True)
class BadLine:
    """A line that could not be used: its 1-based number and what is wrong with it."""

    line: int
    message: str

    def __str__(self) -> str:
        return f"line {self.line}: {self.message}"


@dataclass
class DpslamLog:
    """The scans of a DP-SLAM log.

    ``odometry`` (N, 3) float64: x (m), y (m), theta (rad) of scan i, as logged.
    ``ranges`` (N, B) float64: metres, B beams per scan (angles: :func:`beam_angles`).
    ``lines`` (N,) int64: the 1-based line number of each scan's ``Laser`` line.
    ``bad_lines``: lines skipped (only ever non-empty when parsed with ``skip_bad``).
    """

    odometry: np.ndarray
    ranges: np.ndarray
    lines: np.ndarray
    bad_lines: list[BadLine] = field(default_factory=list)

    def __len__(self) -> int:
        return int(self.odometry.shape[0])


@dataclass(frozen=True)
class ImportSummary:
    """What :func:`import_dpslam` wrote."""

    output: Path
    scans: int
    bad_lines: list[BadLine]
    readings: int
    no_return: int  # readings >= max_range
    max_range: float


class _Bad(Exception):
    """A malformed line (message without the line number)."""


# ---------------------------------------------------------------------------- parsing


def _number(token: str, what: str) -> float:
    # Python's float() also takes '1_000' and non-ASCII digits; a DP-SLAM log has neither.
    try:
        if not token.isascii() or "_" in token:
            raise ValueError
        value = float(token)
    except ValueError:
        raise _Bad(f"{what} is not a number: {token!r}") from None
    if not math.isfinite(value):
        raise _Bad(f"{what} is not a finite number: {token!r}")
    return value


def _parse_odometry(tokens: list[str]) -> tuple[float, float, float]:
    values = tokens[1:]
    if len(values) != 3:
        raise _Bad(f"Odometry has {len(values)} values, expected 3 (x y theta)")
    x, y, theta = (_number(tok, f"Odometry {name}") for tok, name in zip(values, ("x", "y", "theta")))
    return x, y, theta


def _parse_laser(tokens: list[str], n_beams: int | None) -> list[float]:
    """The ranges of a ``Laser`` line; ``n_beams``: the count of the file's earlier scans (None: first)."""
    if len(tokens) < 2:
        raise _Bad("Laser has no beam count, expected 'Laser N r1..rN'")
    count_token, values = tokens[1], tokens[2:]
    if not (count_token.isascii() and count_token.isdigit()):
        shown = count_token if len(count_token) <= 20 else count_token[:20] + "..."
        raise _Bad(f"Laser beam count is not a whole number: {shown!r}")
    count = int(count_token)
    if not 1 <= count <= MAX_BEAMS:
        raise _Bad(f"Laser declares {count} beams, expected 1..{MAX_BEAMS}")
    if n_beams is not None and count != n_beams:
        raise _Bad(f"Laser declares {count} beams, expected {n_beams} like the file's earlier scans")
    if len(values) != count:
        raise _Bad(f"Laser has {len(values)} ranges, expected {count}")
    ranges = [_number(tok, f"Laser range {j + 1}") for j, tok in enumerate(values)]
    for j, r in enumerate(ranges):
        if not (math.isfinite(r) and r >= 0.0):  # rare: only then name the beam
            raise _Bad(f"Laser range {j + 1} is not a finite distance >= 0: {values[j]!r}")
    return ranges


def parse_lines(
    lines: Iterable[str | bytes], source: str, *, skip_bad: bool = False, n_beams: int | None = None
) -> DpslamLog:
    """Parse DP-SLAM log lines (str, or bytes decoded as UTF-8).

    A malformed line raises ``UserError(source, "line N: ...")`` unless ``skip_bad``, in which
    case it is listed in ``bad_lines`` and left out. Malformed means: a wrong number of
    values, a value that is not a number (or not finite, or a negative range), a ``Laser``
    with no ``Odometry`` before it, an ``Odometry`` not followed by its ``Laser``, or an
    unknown keyword, or a beam count other than ``n_beams`` (None: the first scan's count).
    When a ``Laser`` line is bad, its ``Odometry`` goes with it.
    """
    odometry: list[tuple[float, float, float]] = []
    scans: list[list[float]] = []
    laser_lines: list[int] = []
    bad: list[BadLine] = []
    pending: tuple[int, tuple[float, float, float]] | None = None  # (line, pose) awaiting its Laser

    def report(line: int, message: str) -> None:
        if not skip_bad:
            raise UserError(source, f"line {line}: {message}")
        bad.append(BadLine(line, message))

    lineno = 0
    for lineno, raw in enumerate(lines, 1):
        try:
            text = raw.decode("utf-8") if isinstance(raw, bytes) else raw
        except UnicodeDecodeError:
            report(lineno, "is not UTF-8 text (is this a DP-SLAM log?)")
            continue
        tokens = text.split()
        if not tokens:
            continue
        keyword = tokens[0]
        try:
            if keyword == "Odometry":
                pose = _parse_odometry(tokens)
                if pending is not None:
                    report(pending[0], f"Odometry is not followed by its Laser (line {lineno} is another Odometry)")
                pending = (lineno, pose)
            elif keyword == "Laser":
                try:
                    ranges = _parse_laser(tokens, n_beams)
                except _Bad:
                    pending = None  # the scan is lost; its odometry is not an error of its own
                    raise
                if pending is None:
                    raise _Bad("Laser without its Odometry (no Odometry line since the previous scan)")
                odometry.append(pending[1])
                scans.append(ranges)
                n_beams = len(ranges)
                laser_lines.append(lineno)
                pending = None
            else:
                shown = keyword if len(keyword) <= 40 else keyword[:40] + "..."
                raise _Bad(f"unknown keyword {shown!r} (expected Odometry or Laser)")
        except _Bad as exc:
            report(lineno, str(exc))
    if pending is not None:
        report(pending[0], "Odometry is not followed by its Laser (end of file)")

    if not scans:
        detail = f" ({len(bad)} bad lines skipped)" if bad else ""
        raise UserError(source, f"no Odometry/Laser scans found{detail}")
    return DpslamLog(
        odometry=np.asarray(odometry, dtype=np.float64).reshape(-1, 3),
        ranges=np.asarray(scans, dtype=np.float64).reshape(len(scans), n_beams),
        lines=np.asarray(laser_lines, dtype=np.int64),
        bad_lines=bad,
    )


def read_log(path: str | os.PathLike, *, skip_bad: bool = False) -> DpslamLog:
    """Parse the DP-SLAM log file at ``path`` (see :func:`parse_lines`)."""
    path = Path(path)
    if not path.exists():
        raise UserError(path, "no such file")
    if path.is_dir():
        raise UserError(path, "is a directory, not a DP-SLAM log")
    try:
        with open(path, "rb") as f:
            return parse_lines(f, str(path), skip_bad=skip_bad)
    except OSError as exc:
        raise UserError(path, f"cannot read: {exc.strerror or exc}") from None


# ---------------------------------------------------------------------------- raw log


def beam_angles(n_beams: int, fov_deg: float = DEFAULT_FOV_DEG, layout: str = "auto") -> tuple[float, float, str]:
    """(start_angle, end_angle) in rad of the first and last of ``n_beams`` beams, and the layout used.

    The beams span ``fov_deg`` degrees centred on the heading. ``ends``: first and last beam
    on the edges; ``step``: ``fov / n`` apart from the first edge, the last edge left out;
    ``auto``: ``ends`` for an odd count (a beam on the axis), ``step`` for an even one.
    """
    if layout not in LAYOUTS:
        raise UserError("--layout", f"must be one of {', '.join(LAYOUTS)} (got {layout!r})")
    if not (math.isfinite(fov_deg) and 0.0 < fov_deg <= 360.0):
        raise UserError("--fov", f"must be > 0 and <= 360 degrees (got {fov_deg})")
    if layout == "auto":
        layout = "ends" if n_beams % 2 == 1 else "step"
    start = -math.radians(fov_deg) / 2.0
    if n_beams == 1:
        return 0.0, 0.0, layout
    if layout == "ends":
        return start, -start, layout
    return start, start + math.radians(fov_deg) * (n_beams - 1) / n_beams, layout


def laser_robot(max_range: float, n_beams: int = N_BEAMS, fov_deg: float = DEFAULT_FOV_DEG,
                layout: str = "auto") -> dict:
    """The robot description of an imported laser log: one laser at the robot's origin.

    ``calibration.laser.max_range`` (m) is the no-return threshold: ``range >= max_range``
    means the beam saw nothing; ``beams``, ``start_angle``, ``end_angle`` (rad), ``fov_deg``
    and ``layout`` give the beam angles (:func:`beam_angles`). Motion is differential drive,
    known only from odometry.
    """
    start_angle, end_angle, used_layout = beam_angles(n_beams, fov_deg, layout)
    return {
        "name": "dpslam-laser",
        "sensors": [dict(LASER_MOUNT)],
        "motion": {"model": "differential", "odometry_topic": ODOM_TOPIC},
        "timing": {"measure_tick": SCAN_PERIOD},
        "calibration": {
            "laser": {
                "max_range": float(max_range),
                "min_range": 0.0,
                "beams": int(n_beams),
                "start_angle": start_angle,
                "end_angle": end_angle,
                "fov_deg": float(fov_deg),
                "layout": used_layout,
                "no_return": "range >= max_range",
            }
        },
    }


def source_metadata(file_name: str, log: DpslamLog, max_range: float) -> dict:
    """The ``source`` metadata record of an imported DP-SLAM log."""
    return {
        "kind": "import",
        "format": "dpslam",
        "file": file_name,
        "course": None,
        "seed": None,
        "version": __version__,
        "timestamps": f"synthesised: the log has none; scan k is at t = k * {SCAN_PERIOD} s",
        "scan_period": SCAN_PERIOD,
        "scans": len(log),
        "max_range": float(max_range),
        "skipped_lines": [b.line for b in log.bad_lines],
    }


def odom_message(t: float, pose: np.ndarray) -> dict:
    """fastmap.Pose2D of one odometry sample (t s; pose (3,) m, m, rad)."""
    return {"t": float(t), "x": float(pose[0]), "y": float(pose[1]), "theta": float(pose[2])}


def scan_message(t_ns: int, ranges: np.ndarray, start_angle: float, end_angle: float) -> dict:
    """foxglove.LaserScan of one scan (ranges (B,) m, first and last beam at start/end_angle rad;
    pose = laser mount in robot frame)."""
    return {
        "timestamp": foxglove.timestamp(t_ns),
        "frame_id": LASER_FRAME,
        "pose": foxglove.pose(LASER_MOUNT["x"], LASER_MOUNT["y"], LASER_MOUNT["yaw"]),
        "start_angle": float(start_angle),
        "end_angle": float(end_angle),
        "ranges": np.asarray(ranges, dtype=np.float64).tolist(),
        "intensities": [],
    }


def write_raw_log(
    log: DpslamLog,
    out_path: str | os.PathLike,
    *,
    max_range: float,
    file_name: str,
    fov_deg: float = DEFAULT_FOV_DEG,
    layout: str = "auto",
    progress: Callable[[int, int], None] | None = None,
) -> None:
    """Write ``log`` as a fastmap raw log at ``out_path``.

    The file is written under a temporary name and renamed at the end: on any failure
    ``out_path`` is left as it was. ``progress(done, total)`` is called now and then.
    """
    out_path = Path(out_path)
    robot = laser_robot(max_range, log.ranges.shape[1], fov_deg, layout)
    start_angle, end_angle = robot["calibration"]["laser"]["start_angle"], robot["calibration"]["laser"]["end_angle"]
    metadata = {"robot": robot, "source": source_metadata(file_name, log, max_range)}
    tmp = atomic.partial_path(out_path)
    n = len(log)
    try:
        # No timed flushes: the temp file is thrown away on failure anyway, and this way the
        # chunking, hence the bytes, depend only on the input.
        with (atomic.replacing(out_path, tmp),
              LogWriter(tmp, metadata=metadata, flush_interval_s=math.inf) as writer):
            for k in range(n):
                t = k * SCAN_PERIOD
                t_ns = seconds_to_ns(t)
                writer.write(ODOM_TOPIC, t_ns, odom_message(t, log.odometry[k]))
                writer.write(SCAN_TOPIC, t_ns, scan_message(t_ns, log.ranges[k], start_angle, end_angle))
                if progress is not None and (k + 1) % 500 == 0:
                    progress(k + 1, n)
    except OSError as exc:
        if exc.filename is not None and str(exc.filename) not in (str(tmp), str(out_path)):
            raise  # not the output (e.g. a schema file missing): an internal error, not the user's
        raise UserError(out_path, f"cannot write: {exc.strerror or exc}") from exc
    if progress is not None:
        progress(n, n)


def import_dpslam(
    log_path: str | os.PathLike,
    out_path: str | os.PathLike,
    *,
    max_range: float = DEFAULT_MAX_RANGE,
    skip_bad: bool = False,
    fov_deg: float = DEFAULT_FOV_DEG,
    layout: str = "auto",
    progress: Callable[[int, int], None] | None = None,
) -> ImportSummary:
    """Convert the DP-SLAM log at ``log_path`` to a raw log at ``out_path``.

    ``max_range`` (m) is the no-return threshold stored in the robot description;
    ``fov_deg`` and ``layout`` place the beams (:func:`beam_angles`).
    """
    log_path, out_path = Path(log_path), Path(out_path)
    if not (math.isfinite(max_range) and max_range > 0.0):
        raise UserError("max_range", f"must be a positive number of metres, got {max_range}")
    if out_path.exists() and log_path.exists() and out_path.resolve() == log_path.resolve():
        raise UserError(out_path, "the output would overwrite the input log")
    if out_path.is_dir():
        raise UserError(out_path, "is a directory; give the output file name")
    if not out_path.parent.is_dir():
        raise UserError(out_path, f"directory {str(out_path.parent)!r} does not exist")
    beam_angles(N_BEAMS, fov_deg, layout)  # option errors before reading the file
    log = read_log(log_path, skip_bad=skip_bad)
    write_raw_log(log, out_path, max_range=max_range, file_name=log_path.name, fov_deg=fov_deg, layout=layout,
                  progress=progress)
    return ImportSummary(
        output=out_path,
        scans=len(log),
        bad_lines=list(log.bad_lines),
        readings=int(log.ranges.size),
        no_return=int(np.count_nonzero(log.ranges >= max_range)),
        max_range=float(max_range),
    )
