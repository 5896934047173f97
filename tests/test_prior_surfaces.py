"""The prior's walls as lines within their cells (``map.prior_surfaces``)."""

from __future__ import annotations

import numpy as np

from fastmap_cli.course import parse_course, rasterize
from fastmap_cli.slam.sharedmap.dpmap import GridGeometry
from fastmap_cli.slam.sharedmap.prior import course_masks, prior_surfaces

COURSE = """
name: lines
world: {xmin: 0.0, ymin: 0.0, xmax: 2.0, ymax: 2.0}
objects:
  - {id: wall, shape: polyline, material: wood, points: [[0.33, 0.2], [0.33, 1.8]]}
  - {id: slant, shape: polyline, material: wood, points: [[0.6, 0.3], [1.1, 0.8]]}
  - {id: box, shape: box, material: wood, center: [1.5, 1.5], size: [0.4, 0.3]}
robot:
  start: {x: 0.9, y: 1.3, theta: 0.0}
  speed: 0.2
  waypoints: [[0.9, 1.0]]
"""


def test_each_wall_cell_holds_its_walls_line_and_corners_none():
    course = parse_course(COURSE)
    geo = GridGeometry(-1.0, -1.0, 0.05, 80, 80)       # the grid's margin: 20 cells
    s, walls = prior_surfaces(course, geo, "truth", reach=0.0)
    full, _ = course_masks(course, geo, "truth")
    assert np.array_equal(walls, full)
    has = ~np.isnan(s[:, 0])
    assert not np.any(has & ~full.ravel())           # lines only in outline cells
    assert has.sum() > 0.9 * full.sum()              # all but the box's corners

    def line_at(x, y):
        c = int(np.floor((y - geo.y0) / 0.05)) * geo.nx + int(np.floor((x - geo.x0) / 0.05))
        return s[c]

    na, nb, nc = line_at(0.33, 1.0)                   # x = 0.33, inside the cell [0.30, 0.35)
    assert np.isclose(abs(na), 1.0) and np.isclose(nb, 0.0) and np.isclose(nc / na, 0.33)
    na, nb, nc = line_at(0.85, 0.55)                  # the slant x - y = 0.3
    assert np.isclose(abs(na), np.sqrt(0.5)) and np.isclose(na, -nb) and np.isclose(nc / na, 0.3)
    assert np.isnan(line_at(1.3, 1.35)).all()         # the box's corner (1.3, 1.35): two walls
    assert np.isclose(line_at(1.5, 1.35)[2] / line_at(1.5, 1.35)[1], 1.35)   # its bottom edge
    assert np.isnan(line_at(0.9, 1.2)).all()          # free space


def test_a_wall_near_a_cells_side_is_a_wall_of_both_cells():
    """x = 0.33 lies 0.4 cells from the side at 0.35: with reach 0.25 only its own column of
    cells; the box's bottom edge y = 1.35 lies on a side: the cells on both sides, with the
    same line."""
    course = parse_course(COURSE)
    r = rasterize(course, 0.05, "truth")
    geo = GridGeometry(0.0, 0.0, 0.05, r.occupied.shape[1], r.occupied.shape[0])
    s, walls = prior_surfaces(course, geo, "truth")
    assert np.all(r.occupied <= walls)
    has = ~np.isnan(s[:, 0]).reshape(geo.shape)
    assert np.all(has <= walls)
    row = int(1.0 / 0.05)
    assert walls[row].nonzero()[0].tolist()[:1] == [6] and not walls[row, 5] and not walls[row, 7]
    col = int(1.5 / 0.05)
    assert walls[26, col] and walls[27, col]           # cells [1.30, 1.35) and [1.35, 1.40)
    for iy in (26, 27):
        na, nb, nc = s[iy * geo.nx + col]
        assert np.isclose(abs(nb), 1.0) and np.isclose(nc / nb, 1.35)
