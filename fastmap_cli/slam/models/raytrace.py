"""Grid traversal of a line (Amanatides & Woo 1987) with the distance travelled in each cell.

Grid convention (docs/internals.md): cell ``(ix, iy)`` covers
``[x0 + ix*res, x0 + (ix+1)*res) x [y0 + iy*res, y0 + (iy+1)*res)``; the flat cell index is
``iy * nx + ix``. Distances are in metres along the line.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

# The grid geometry as the kernels take it (a numba-compatible named tuple of scalars):
# cell (ix, iy) covers [x0 + ix*res, ...) x [y0 + iy*res, ...); floats x0, y0, res, ints nx, ny.
Grid = namedtuple("Grid", ["x0", "y0", "res", "nx", "ny"])


def max_cells(length: float, resolution: float) -> int:
    """An upper bound on the number of cells a line of ``length`` m can cross."""
    return int(2 * math.ceil(length / resolution) + 4)


@njit(cache=True, nogil=True)
def trace_line(x0, y0, angle, length, gx0, gy0, res, nx, ny, cells, seg, s_enter):
    """Walk the cells crossed by the segment of ``length`` m from (x0, y0) along ``angle``.

    Fills ``cells[k]`` (flat index), ``seg[k]`` (m travelled inside cell k) and
    ``s_enter[k]`` (m from the start to where the line enters cell k), in order from the
    start; returns the number of cells written. The walk stops at ``length``, at the grid's
    edge or when the buffers are full. A start outside the grid gives 0 cells.
    """
    cap = cells.shape[0]
    fx = (x0 - gx0) / res
    fy = (y0 - gy0) / res
    ix = int(math.floor(fx))
    iy = int(math.floor(fy))
    if ix < 0 or iy < 0 or ix >= nx or iy >= ny or length <= 0.0:
        return 0
    dx = math.cos(angle)
    dy = math.sin(angle)
    inf = 1e300
    if dx > 1e-12:
        step_x = 1
        t_max_x = ((ix + 1) - fx) * res / dx
        t_delta_x = res / dx
    elif dx < -1e-12:
        step_x = -1
        t_max_x = (ix - fx) * res / dx
        t_delta_x = -res / dx
    else:
        step_x = 0
        t_max_x = inf
        t_delta_x = inf
    if dy > 1e-12:
        step_y = 1
        t_max_y = ((iy + 1) - fy) * res / dy
        t_delta_y = res / dy
    elif dy < -1e-12:
        step_y = -1
        t_max_y = (iy - fy) * res / dy
        t_delta_y = -res / dy
    else:
        step_y = 0
        t_max_y = inf
        t_delta_y = inf
    n = 0
    s = 0.0
    while n < cap:
        t_next = t_max_x if t_max_x < t_max_y else t_max_y
        t_exit = t_next if t_next < length else length
        cells[n] = iy * nx + ix
        seg[n] = t_exit - s
        s_enter[n] = s
        n += 1
        if t_next >= length:
            break
        s = t_next
        if t_max_x < t_max_y:
            ix += step_x
            t_max_x += t_delta_x
        else:
            iy += step_y
            t_max_y += t_delta_y
        if ix < 0 or iy < 0 or ix >= nx or iy >= ny:
            break
    return n


def trace(x0: float, y0: float, angle: float, length: float, origin, resolution: float, shape):
    """Python convenience wrapper: ``(cells, seg, s_enter)`` arrays for one line."""
    ny, nx = shape
    m = max_cells(length, resolution)
    cells = np.empty(m, np.int32)
    seg = np.empty(m, np.float64)
    s_enter = np.empty(m, np.float64)
    n = trace_line(float(x0), float(y0), float(angle), float(length), float(origin[0]), float(origin[1]),
                   float(resolution), int(nx), int(ny), cells, seg, s_enter)
    return cells[:n].copy(), seg[:n].copy(), s_enter[:n].copy()
