"""Size and memory limits of one SLAM job, checked before anything big is allocated.

A grid is refused when it would have more than :data:`MAX_CELLS` cells, with a message that
names what made it big (``--resolution``, ``map.margin``, ``map.size``, the course's world,
the path of the dead reckoning or odometry, the laser's reach). A job is refused when its
estimated memory (:func:`estimate_bytes`) exceeds the machine's physical memory.

``run.py`` calls :func:`checked_geometry` / :func:`checked_laser_geometry` in place of
``make_geometry`` / ``laser_geometry``: the same grid, or a UserError.
"""

from __future__ import annotations

import math
import os

import numpy as np

from fastmap_cli.errors import UserError

MAX_CELLS = 16_000_000        # cells: e.g. 200 x 200 m at 5 cm (a 4000 x 4000 px map.png)
BASE_BYTES = 300 * 2**20      # the process with numpy, numba and the decoded log
BYTES_PER_CELL = 64           # root, prior and occupancy arrays, the PNG
BYTES_PER_PARTICLE = 100_000  # measured 24 KB (corridor) to 81 KB (assault, README: 10,000 particles, 1.0 GB)


def physical_memory_bytes() -> int | None:
    """The machine's physical memory (bytes), or None where ``os.sysconf`` cannot tell."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):
        return None


def estimate_bytes(particles: int, cells: int) -> int:
    """Estimated peak memory (bytes) of a job with ``particles`` over a grid of ``cells``."""
    return BASE_BYTES + BYTES_PER_CELL * int(cells) + BYTES_PER_PARTICLE * int(particles)


def check_memory(particles: int, cells: int, available: int | None = None) -> None:
    """UserError (``--particles``) if the job's estimated memory exceeds the machine's."""
    available = physical_memory_bytes() if available is None else available
    need = estimate_bytes(particles, cells)
    if available is not None and need > available:
        most = max(int((available - BASE_BYTES - BYTES_PER_CELL * cells) / BYTES_PER_PARTICLE), 0)
        raise UserError("--particles", f"{particles} particles over {cells} cells need about {need / 2**30:.1f} GiB, "
                                       f"more than this machine's {available / 2**30:.1f} GiB "
                                       f"(at most about {most} particles fit)")


def _check_cells(extent_m: tuple[float, float], resolution: float, parts: dict[str, tuple[str, float]]) -> None:
    """UserError if a grid of ``extent_m`` (x, y metres) at ``resolution`` has too many cells.

    ``parts``: what the extent is made of, ``{cause: (source, metres it adds)}``; the message
    names the largest, or ``--resolution`` when the extent itself is ordinary.
    """
    wx, wy = extent_m
    with np.errstate(over="ignore", invalid="ignore"):
        cells = (wx / resolution) * (wy / resolution)
    if math.isfinite(cells) and cells <= MAX_CELLS:
        return
    side = max(wx, wy)
    if math.isfinite(side) and side <= 500.0:
        source, cause = "--resolution", f"{resolution:g} m is too fine for {side:.3g} m"
    else:
        cause = max(parts, key=lambda k: parts[k][1] if math.isfinite(parts[k][1]) else math.inf)
        source = parts[cause][0]
    size = f"{wx:.3g} x {wy:.3g} m at {resolution:g} m, {cells:.3g} cells" if math.isfinite(cells) else "unbounded"
    raise UserError(source, f"the map grid would be {size} (at most {MAX_CELLS:,} cells): {cause}")


def _span(path_xy: np.ndarray) -> tuple[float, float]:
    p = np.asarray(path_xy, np.float64)
    with np.errstate(over="ignore", invalid="ignore"):
        return float(np.ptp(p[:, 0])), float(np.ptp(p[:, 1]))


def checked_geometry(make_geometry, course, start, path_xy: np.ndarray, params, log="log"):
    """``make_geometry(course, start, path_xy, params)`` after checking its size and the job's memory
    (``log``: the log's path, named when the path is what is too big)."""
    res, margin = params.resolution, params.map.margin
    if course is not None:
        x0, y0, x1, y1 = course.world
        extent = (x1 - x0 + 2 * margin, y1 - y0 + 2 * margin)
        parts = {f"map.margin={margin:g} m": ("--set", 2 * margin),
                 f"the course's world is {x1 - x0:g} x {y1 - y0:g} m": (f"course {course.name}", max(x1 - x0, y1 - y0))}
    else:
        if not np.all(np.isfinite(path_xy)):
            raise UserError(log, "the dead-reckoned path is not finite (check the log's times)")
        sx, sy = _span(path_xy)
        extent = (max(params.map.size, sx + 2 * margin), max(params.map.size, sy + 2 * margin))
        parts = {f"map.margin={margin:g} m": ("--set", 2 * margin),
                 f"map.size={params.map.size:g} m": ("--set", params.map.size),
                 f"the dead-reckoned path spans {max(sx, sy):.3g} m (check the log's times)": (str(log), max(sx, sy))}
    _check_cells(extent, res, parts)
    geo = make_geometry(course, start, path_xy, params)
    check_memory(params.particles, geo.n_cells)
    return geo


def checked_laser_geometry(laser_geometry, path_xy: np.ndarray, reach: float, params, log="log"):
    """``laser_geometry(path_xy, reach, params.resolution)`` after checking its size and the job's memory."""
    if not (np.all(np.isfinite(path_xy)) and math.isfinite(reach)):
        raise UserError(log, "the log's odometry or ranges are not finite")
    sx, sy = _span(path_xy)
    extent = (sx + 2 * reach, sy + 2 * reach)
    parts = {f"the odometry spans {max(sx, sy):.3g} m": (str(log), max(sx, sy)),
             f"map.margin={params.map.margin:g} m": ("--set", 2 * params.map.margin),
             f"the longest laser range is {reach - params.map.margin:.3g} m":
                 (str(log), 2 * (reach - params.map.margin))}
    _check_cells(extent, params.resolution, parts)
    geo = laser_geometry(path_xy, reach, params.resolution)
    check_memory(params.particles, geo.n_cells)
    return geo
