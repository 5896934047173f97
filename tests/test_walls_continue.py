"""``model.walls_continue``: a reading that ends in a never-observed cell next to a mapped wall
scored as if the wall went on (``scoring.wall_neighbour``); off by default."""

from __future__ import annotations

import numpy as np
import pytest

from fastmap_cli.errors import UserError
from fastmap_cli.slam.models import observation as ob
from fastmap_cli.slam.models.scoring import wall_neighbour
from fastmap_cli.slam.params import SlamParams
from fastmap_cli.slam.sharedmap.dpmap import GridGeometry
from fastmap_cli.slam.sharedmap.reference import NaiveMap

TD, TH = 0.3, 1.0 / 3.0
NX, NY = 5, 4


def _cells(walls=(), free=()):
    """Dense (vd, vh, vs, pd, ph) of an NX x NY grid: ``walls`` cells seen as walls (0.05 m, 3
    stops), ``free`` cells seen empty (1 m, no stop), every other cell never observed."""
    vd = np.zeros(NX * NY, np.float32)
    vh = np.zeros(NX * NY, np.float32)
    for c in walls:
        vd[c], vh[c] = 0.05, 3.0
    for c in free:
        vd[c] = 1.0
    return vd, vh, np.zeros(NX * NY, np.int32), np.zeros(NX * NY, np.float32), np.zeros(NX * NY, np.float32)


def _borrow(c, mode, walls=(), free=()):
    vd, vh, vs, pd, ph = _cells(walls, free)
    d, h = wall_neighbour(c, NX, vd, vh, vs, pd, ph, np.ones(1), False, 0, TD, TH, mode)
    return round(float(d), 6), round(float(h), 6)


def test_an_unseen_cell_takes_its_most_opaque_observed_neighbours_totals():
    c = 2 * NX + 2                                              # (2, 2)
    assert _borrow(c, 1) == (0.0, 0.0)                          # nothing mapped around: its own
    assert _borrow(c, 1, walls=[c + 1]) == (0.05, 3.0)          # a wall to the right
    assert _borrow(c, 1, walls=[c - NX - 1]) == (0.05, 3.0)     # diagonal neighbours count too
    assert _borrow(c, 1, free=[c + 1, c - 1]) == (0.0, 0.0)     # mapped free space stops less: not taken


def test_line_takes_a_neighbour_only_where_the_wall_goes_on_beyond_it():
    c = 2 * NX + 2
    assert _borrow(c, 2, walls=[c + 1]) == (0.0, 0.0)           # one wall cell: no line
    assert _borrow(c, 2, walls=[c + 1, c + 2]) == (0.05, 3.0)   # two in a row pointing at c
    assert _borrow(c, 2, walls=[c + 1, c + NX + 1]) == (0.0, 0.0)   # two, but not in line with c


def test_neighbours_never_wrap_across_the_grids_side():
    right_edge = 1 * NX + (NX - 1)                              # (4, 1); cell + 1 is (0, 2)
    assert _borrow(right_edge, 1, walls=[right_edge + 1]) == (0.0, 0.0)
    left_edge = 2 * NX                                          # (0, 2); cell - 1 is (4, 1)
    assert _borrow(left_edge, 1, walls=[left_edge - 1]) == (0.0, 0.0)
    assert _borrow(1, 2, walls=[0]) == (0.0, 0.0)               # (1, 0): no room for a line to the left


def _along_the_wall_loglik(walls_continue: int) -> tuple[float, float]:
    """Log likelihood of one IR line (0.45 m along +x) ending on a mapped wall cell, and of the
    same line 20 cm further along the wall, where it ends in the never-observed cell past the
    wall's end (every other cell unseen in both)."""
    geo = GridGeometry(0.0, 0.0, 0.05, 20, 20)
    wall = np.zeros((geo.ny, geo.nx), np.float32)
    wall[5:11, 15] = 3.0                                         # stops at x = 0.75-0.80 m, y = 0.25-0.55 m
    d = np.where(wall > 0, 0.05, 0.0).astype(np.float32)
    model = ob.model_vector(TD, TH, robust=False, walls_continue=walls_continue)
    m = NaiveMap(1, geo, model, prior_d=d.ravel(), prior_h=wall.ravel())
    beam = ob.beam_rows(1, rng=0.45, sigma=0.012, free_w=1.0, stop_w=1.0, eps=0.05, uniform=1.0 / 0.8)
    on, past = (m.evaluate(np.array([[[0.3, y, 0.0]]]), beam)[0][0] for y in (0.375, 0.575))
    return float(on), float(past)


def test_a_reading_one_cell_past_a_mapped_wall_is_as_likely_as_one_on_it():
    """Off: ending one cell past the wall's end (unseen) is far less likely than ending on it,
    so a particle is pulled back onto what it mapped. ``any``: the two are equally likely.
    ``line``: the wall's two last cells point at the unseen one, which then stops the line as
    they do."""
    on, past = _along_the_wall_loglik(0)
    assert on > past + 1.0, (on, past)
    on_any, past_any = _along_the_wall_loglik(1)
    assert past_any == pytest.approx(on_any, abs=1e-9)
    on_line, past_line = _along_the_wall_loglik(2)
    assert past_line > past + 1.0 and abs(on_line - past_line) < 0.5 * (on - past), (on_line, past_line)


def test_the_parameter_maps_to_the_kernels_code_and_is_checked():
    assert SlamParams().model.walls_continue == "off"
    for i, name in enumerate(ob.WALLS_CONTINUE):
        p = SlamParams().with_overrides([f"model.walls_continue={name}"])
        assert ob.model_from_params(p)[ob.M_WALLS_CONTINUE] == i
    with pytest.raises(UserError, match="model.walls_continue"):
        SlamParams().with_overrides(["model.walls_continue=yes"])
