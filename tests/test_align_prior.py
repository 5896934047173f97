"""The grid placed so that the prior's walls lie mid-cell (``map.align_prior``), and the
likelihood profile around the true path (``slam.benches.likelihood_profile``) that shows why."""

from __future__ import annotations

import numpy as np
import pytest

from fastmap_cli.course import load_course, parse_course
from fastmap_cli.devices.sim.run import run_sim
from fastmap_cli.slam import inputs as I
from fastmap_cli.slam import run as R
from fastmap_cli.slam.benches.likelihood_profile import one_sensor, peak, sensors, shifted, truth_profiles
from fastmap_cli.slam.evaluation.metrics import outline_mask
from fastmap_cli.slam.params import SlamParams
from fastmap_cli.slam.sharedmap.prior import course_masks, lattice_origin, mid_cell_offsets

COURSE = """
name: lattice
world: {xmin: 0.0, ymin: 0.0, xmax: 2.0, ymax: 2.0}
objects:
  - {id: a, shape: polyline, material: wood, points: [[0.30, 0.2], [0.30, 1.8]]}
  - {id: b, shape: polyline, material: wood, points: [[0.80, 0.2], [0.80, 1.0]]}
  - {id: c, shape: polyline, material: wood, points: [[0.4, 0.33], [1.8, 0.33]]}
  - {id: d, shape: polyline, material: wood, points: [[0.4, 1.33], [1.0, 1.33]]}
  - {id: slant, shape: polyline, material: wood, points: [[1.2, 1.2], [1.7, 1.61]]}
robot:
  start: {x: 1.4, y: 0.8, theta: 0.0}
  speed: 0.2
  waypoints: [[1.5, 0.8]]
"""


def test_the_offsets_put_axis_parallel_walls_mid_cell():
    """x walls at 0.30, 0.80 (on a 5 cm lattice): lines at 0.025 + k 0.05; y walls at 0.33,
    1.33: lines at 0.005 + k 0.05 (0.33 is then 0.025 past one); the slant does not count."""
    ox, oy = mid_cell_offsets(parse_course(COURSE), 0.05, which="truth")
    assert ox == pytest.approx(0.025, abs=0.05 / 64)
    assert oy == pytest.approx(0.005, abs=0.05 / 64)


def test_the_aligned_grid_draws_the_prior_on_its_own_cells():
    course = load_course("corridor")
    on = SlamParams(prior="auto").with_overrides(["map.align_prior=true"])
    geo = I.make_geometry(course, course.start, None, on, prior_course=course)
    res = geo.resolution
    segs, _ = course.segments("prior")
    vertical = np.isclose(segs[:, 0], segs[:, 2])
    for c, g0 in ((segs[vertical, 0], geo.x0), (segs[~vertical, 1], geo.y0)):
        assert np.allclose(np.mod((c - g0) / res, 1.0), 0.5, atol=1e-6)   # every wall mid-cell
    assert geo.x0 <= course.world[0] - on.map.margin and geo.y0 <= course.world[1] - on.map.margin
    full, _ = course_masks(course, geo, "prior")
    assert np.array_equal(full, outline_mask(segs, geo))                 # drawn on the grid's lattice
    off = I.make_geometry(course, course.start, None, SlamParams(prior="auto"), prior_course=course)
    assert (off.x0, off.y0) == (course.world[0] - 1.0, course.world[1] - 1.0)
    assert lattice_origin(course, off) is None                           # off: the old raster, unmoved


def test_without_a_prior_course_nothing_moves():
    """A log's map_frame (no course, no walls) or no prior: the grid stays where it was."""
    on = SlamParams(prior="auto").with_overrides(["map.align_prior=true"])
    frame = I.MapFrame(world=(0.0, 0.0, 5.0, 5.0), start=(2.5, 2.5, 0.0))
    assert I.make_geometry(frame, frame.start, None, on) == I.make_geometry(frame, frame.start, None, SlamParams())
    course = load_course("corridor")
    assert I.make_geometry(course, course.start, None, on) == I.make_geometry(course, course.start, None, SlamParams())


def test_shifted_moves_in_the_poses_own_frame():
    poses = np.array([[1.0, 2.0, np.pi / 2], [0.0, 0.0, 0.0]])
    fwd = shifted(poses, "forward", np.array([0.1]))[0]
    left = shifted(poses, "left", np.array([0.1]))[0]
    assert np.allclose(fwd[:, :2], [[1.0, 2.1], [0.1, 0.0]])
    assert np.allclose(left[:, :2], [[0.9, 2.0], [0.0, 0.1]])
    assert np.allclose(shifted(poses, "turn", np.array([-0.2]))[0][:, 2], poses[:, 2] - 0.2)


@pytest.fixture(scope="module")
def ideal_corridor(tmp_path_factory):
    log = tmp_path_factory.mktemp("profile") / "corridor.mcap"
    run_sim("corridor", log, seed=1, ideal=True, progress=None)
    return log


def _deficits(log, sets):
    """How far (log-likelihood) the true path lies below the profile's peak, left and turned."""
    offsets = {"left": np.linspace(-0.03, 0.03, 13), "turn": np.linspace(-0.06, 0.06, 13)}
    params = SlamParams(particles=13, prior="auto").with_overrides(sets)
    job = I.load_job(log, params)
    prof = truth_profiles(job, R.new_map(job, params.particles, params), offsets)
    return {ax: peak(v, prof[ax])[1] for ax, v in offsets.items()}


def test_aligned_walls_bring_the_true_path_to_the_likelihoods_peak(ideal_corridor):
    """The corridor's walls lie on cell sides: a stop expected mid-piece is half a cell off
    and the true path lies far below the likelihood's peak, sideways and turned (noise-free
    readings, the prior map only); with the walls mid-cell it lies near the peak."""
    base = _deficits(ideal_corridor, [])
    aligned = _deficits(ideal_corridor, ["map.align_prior=true"])
    assert base["left"] > 10 and base["turn"] > 10, base
    assert aligned["left"] < 0.5 * base["left"] and aligned["turn"] < 0.5 * base["turn"], (base, aligned)


def test_the_profile_without_a_prior_scores_against_the_true_path_mapped_so_far(ideal_corridor):
    """Without a prior and without writing, every offset sees the same unknown map: a flat
    profile (up to how the lines' pieces fall in the cells); writing each iteration's readings
    at the true path makes it depend on the offset."""
    offsets = {"forward": np.linspace(-0.05, 0.05, 11)}
    params = SlamParams(particles=11, prior="none")
    job = I.load_job(ideal_corridor, params)
    flat = truth_profiles(job, R.new_map(job, 11, params), offsets)["forward"]
    mapped = truth_profiles(job, R.new_map(job, 11, params), offsets, write=True)["forward"]
    assert np.ptp(flat) < 1.0, flat
    assert np.ptp(mapped) > 10 * np.ptp(flat), (flat, mapped)


def test_one_sensors_readings_alone(ideal_corridor):
    job = I.load_job(ideal_corridor, SlamParams(prior="auto"))
    groups = sensors(job)
    assert {k for k, _ in groups} == {0, 1}                     # IR lines and sonar fans
    per = [sum(len(it.beams) for it in one_sensor(job, k, y).iterations) for k, y in groups]
    assert all(n > 0 for n in per) and sum(per) == sum(len(it.beams) for it in job.iterations)
    assert sum(len(it.beams) for it in job.iterations) > 0     # the job itself is untouched
