"""DP-SLAM on laser logs (issue 9, the SLAM half): laser beams as lines, differential-drive
odometry motion, scan consistency, and the whole job on the loop5 excerpt.

The excerpt ``tests/data/loop5_excerpt.log`` is 20 scans of the real loop5 log.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from fastmap_cli.errors import UserError
from fastmap_cli.importers.dpslam import import_dpslam
from fastmap_cli.kinematics import wrap_angle
from fastmap_cli.slam.evaluation import consistency as cs
from fastmap_cli.slam.filters.particle import ParticleFilter
from fastmap_cli.slam.inputs import Iteration
from fastmap_cli.slam.models import laser
from fastmap_cli.slam.models import observation as ob
from fastmap_cli.slam.models import odometry as od
from fastmap_cli.slam.params import FilterParams, LaserParams, OdometryParams, SlamParams
from fastmap_cli.slam.run import run_slam
from fastmap_cli.slam.sharedmap.dpmap import GridGeometry, SharedMap
from tests.cli_runner import run_cli as run

EXCERPT = Path(__file__).parent / "data" / "loop5_excerpt.log"
ZERO_NOISE = OdometryParams(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, model="rtr")


@pytest.fixture(scope="module")
def excerpt_log(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("laser") / "loop5_excerpt.mcap"
    import_dpslam(EXCERPT, out)
    return out


def excerpt_text():
    lines = EXCERPT.read_text().splitlines()
    odom = np.array([[float(v) for v in ln.split()[1:]] for ln in lines if ln.startswith("Odometry")])
    ranges = np.array([[float(v) for v in ln.split()[2:]] for ln in lines if ln.startswith("Laser")])
    return odom, ranges


# ----------------------------------------------------------------------------- odometry motion


def test_delta_is_in_the_previous_pose_frame():
    prev = np.array([1.0, 2.0, math.pi / 2])
    cur = np.array([0.0, 2.0, math.pi])          # 1 m to the robot's left, then facing -x
    rot1, trans, rot2 = od.odometry_delta(prev, cur)
    assert trans == pytest.approx(1.0)
    assert rot1 == pytest.approx(math.pi / 2)
    assert rot2 == pytest.approx(0.0, abs=1e-12)
    # a turn on the spot is all rot2
    assert np.allclose(od.odometry_delta(prev, np.array([1.0, 2.0, 0.3])), [0.0, 0.0, 0.3 - math.pi / 2])


def test_zero_noise_reproduces_the_odometry_exactly():
    odom, _ = excerpt_text()
    rng = np.random.default_rng(1)
    # add a wider, wrapping path too
    t = np.linspace(0, 4 * math.pi, 60)
    wide = np.stack([3 * np.cos(t / 2), 2 * np.sin(t), wrap_angle(t + 0.1 * rng.standard_normal(60))], axis=1)
    for path in (odom, wide):
        deltas = od.odometry_deltas(path)
        poses = np.tile(path[0], (4, 1))
        for k in range(1, len(path)):
            poses = od.sample_motion(poses, deltas[k], rng, ZERO_NOISE)
            assert np.allclose(poses[:, :2], path[k, :2], atol=1e-9)
            assert np.allclose(wrap_angle(poses[:, 2] - path[k, 2]), 0.0, atol=1e-9)


def test_noise_is_proportional_to_the_motion():
    p = OdometryParams(rot_per_rot=0.1, rot_per_trans=0.02, trans_per_trans=0.05, trans_per_rot=0.0,
                       min_translation_sigma=0.0, min_rotation_sigma=0.0)
    start = np.zeros((20000, 3))
    spreads = []
    for trans in (0.5, 1.0):
        moved = od.sample_motion(start, np.array([0.0, trans, 0.0]), np.random.default_rng(3), p)
        dist = np.hypot(moved[:, 0], moved[:, 1])
        assert dist.mean() == pytest.approx(trans, rel=0.01)
        assert dist.std() == pytest.approx(0.05 * trans, rel=0.05)
        spreads.append(np.std(moved[:, 2]))
    # heading spread from translation only (rot_per_trans): two rotations of 0.02 * trans each
    assert spreads[1] == pytest.approx(2 * spreads[0], rel=0.05)
    assert spreads[1] == pytest.approx(math.sqrt(2) * 0.02, rel=0.05)


def test_spin_floors_widen_only_a_turn_on_the_spot():
    p = OdometryParams(spin_rotation_sigma=0.05, spin_translation_sigma=0.02)
    base = OdometryParams()
    start = np.zeros((20000, 3))
    spin = np.array([0.0, 0.0, -0.12])          # 7 degrees on the spot
    moved = od.sample_cdt(start, spin, np.random.default_rng(3), p)
    assert np.std(moved[:, 2]) == pytest.approx(0.05, rel=0.05)
    assert np.std(moved[:, 0]) == pytest.approx(0.02, rel=0.05)
    assert np.std(od.sample_cdt(start, spin, np.random.default_rng(3), base)[:, 2]) < 0.02
    for drive in (np.array([0.0, 0.1, 0.0]), np.array([0.05, 0.1, 0.1])):   # driving: the usual floors
        assert np.array_equal(od.sample_cdt(start, drive, np.random.default_rng(3), p),
                              od.sample_cdt(start, drive, np.random.default_rng(3), base))


def test_spin_turn_scale_replaces_the_turn_drift_only_on_the_spot():
    p = OdometryParams(spin_t_per_t=1.0)
    base = OdometryParams()
    start = np.zeros((20000, 3))
    spin = np.array([0.0, 0.0, -0.12])
    assert np.mean(od.sample_cdt(start, spin, np.random.default_rng(3), p)[:, 2]) == pytest.approx(-0.12, rel=0.01)
    assert np.mean(od.sample_cdt(start, spin, np.random.default_rng(3), base)[:, 2]) == pytest.approx(
        -0.12 * base.cdt_t_per_t, rel=0.01)
    drive = np.array([0.05, 0.1, 0.1])
    assert np.array_equal(od.sample_cdt(start, drive, np.random.default_rng(3), p),
                          od.sample_cdt(start, drive, np.random.default_rng(3), base))


def test_sampling_is_seeded():
    d = np.array([0.1, 0.4, -0.2])
    a = od.sample_motion(np.zeros((50, 3)), d, np.random.default_rng(7), OdometryParams())
    b = od.sample_motion(np.zeros((50, 3)), d, np.random.default_rng(7), OdometryParams())
    c = od.sample_motion(np.zeros((50, 3)), d, np.random.default_rng(8), OdometryParams())
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_zero_noise_filter_follows_the_odometry(excerpt_log):
    log = laser.read_laser_log(excerpt_log)
    lp = LaserParams(beam_step=6)
    geo = GridGeometry.covering(-12.0, -4.0, 8.0, 14.0, 0.1)
    m = SharedMap(3, geo, ob.model_vector(0.3, 1 / 3))
    pf = ParticleFilter(m, log.odometry[0], np.random.default_rng(0), od.OdometryMotion(ZERO_NOISE), FilterParams())
    for k, d in enumerate(od.odometry_deltas(log.odometry)):
        pf.step(Iteration(0.0, 0.0, d, np.zeros(1), laser.scan_rows(log.ranges[k], log.angles, log.mount, log.max_range, lp)))
    lin = pf.lineage(pf.best_index())
    assert np.allclose(lin[:, :2], log.odometry[:, :2], atol=1e-5)


# ----------------------------------------------------------------------------- laser beams


def test_read_laser_log_matches_the_text(excerpt_log):
    odom, ranges = excerpt_text()
    log = laser.read_laser_log(excerpt_log)
    assert np.allclose(log.odometry, odom) and np.allclose(log.ranges, ranges)
    assert log.angles[0] == pytest.approx(-math.pi / 2) and log.angles[-1] == pytest.approx(math.pi / 2)
    assert np.allclose(np.diff(log.angles), math.radians(1.0))


def test_beam_rows_skip_no_return_and_subsample():
    angles = np.radians(np.arange(-90, 91, 1.0))
    r = np.full(181, 2.0)
    r[10] = 8.183           # no return
    r[20] = 9.0             # beyond the threshold: no return too
    r[30] = 0.01            # below min_range
    p = LaserParams(beam_step=5, min_range=0.05)
    rows = laser.scan_rows(r, angles, np.array([0.1, 0.0, 0.0]), 8.183, p)
    kept = [j for j in range(0, 181, 5) if j not in (10, 20, 30)]
    assert len(rows) == len(kept)
    assert np.allclose(rows[:, ob.B_YAW], angles[kept])
    assert np.all(rows[:, ob.B_KIND] == ob.KIND_LINE) and np.all(rows[:, ob.B_LINES] == 1)
    assert np.allclose(rows[:, ob.B_MX], 0.1) and np.allclose(rows[:, ob.B_RANGE], 2.0)
    assert np.allclose(rows[:, ob.B_UNIFORM], 1 / 8.183)
    with pytest.raises(UserError):
        laser.scan_rows(r, angles, np.zeros(3), 8.183, LaserParams(beam_step=0))


def test_rotated_beams_start_at_the_scan_number_modulo_the_step():
    angles = np.radians(np.arange(-90, 91, 1.0))
    ranges = np.full((4, 181), 2.0)
    fixed, turning = LaserParams(beam_step=3), LaserParams(beam_step=3, rotate_beams=True)
    assert np.array_equal(laser.used_beams(ranges, 8.0, fixed), np.tile(np.arange(181) % 3 == 0, (4, 1)))
    used = laser.used_beams(ranges, 8.0, turning, first_scan=1)
    for k in range(4):
        assert np.array_equal(np.flatnonzero(used[k]), np.arange((1 + k) % 3, 181, 3))
        rows = laser.scan_rows(ranges[k], angles, np.zeros(3), 8.0, turning, scan=1 + k)
        assert np.allclose(rows[:, ob.B_YAW], angles[used[k]])
    assert np.array_equal(laser.scan_rows(ranges[0], angles, np.zeros(3), 8.0, fixed, scan=2),
                          laser.scan_rows(ranges[0], angles, np.zeros(3), 8.0, fixed))


def test_no_returns_become_free_lines_only_when_asked():
    angles = np.radians(np.arange(-90, 91, 1.0))
    r = np.full(181, 2.0)
    r[[10, 20, 21]] = [8.183, 9.0, 8.183]   # 21 is not on the beam step
    mount = np.array([0.1, 0.0, 0.0])
    off = laser.scan_rows(r, angles, mount, 8.183, LaserParams(beam_step=5))
    on = laser.scan_rows(r, angles, mount, 8.183, LaserParams(beam_step=5, no_return_range=7.95))
    np.testing.assert_array_equal(on[:len(off)], off)        # the hits unchanged, first
    free = on[len(off):]
    assert len(free) == 2 and np.all(free[:, ob.B_KIND] == ob.KIND_FREE)
    assert np.allclose(free[:, ob.B_YAW], angles[[10, 20]]) and np.allclose(free[:, ob.B_RANGE], 7.95)
    assert laser.no_return_beams(r[None], 8.183, LaserParams(beam_step=5)).sum() == 0


def test_a_no_return_line_is_free_space_and_scores_the_chance_of_passing():
    """Written: distance through every cell of the line, no stop anywhere. Scored: a
    no-return through a wall (here a prior one) is less likely than one along the free
    space that no-returns mapped."""
    from fastmap_cli.slam.sharedmap.reference import NaiveMap
    geo = GridGeometry(0.0, 0.0, 0.05, 60, 40)
    prior_d = np.zeros(geo.n_cells, np.float32)
    prior_h = np.zeros((geo.ny, geo.nx), np.float32)
    prior_h[10:31, 30] = 7.0                                # a wall at x = 1.5 m, y = 0.5 .. 1.55 m
    m = NaiveMap(1, geo, ob.model_vector(0.3, 1.0 / 3.0, robust=False), prior_d=prior_d, prior_h=prior_h.ravel())
    free = ob.beam_rows(1, kind=ob.KIND_FREE, rng=2.0, free_w=1.0, eps=0.1)
    along = np.array([[[0.2, 1.925, 0.0]]])                # the middle of cell row 38
    for _ in range(10):
        _, best, inlier = m.evaluate(along, free)
        m.commit(np.zeros(1, np.int64), along, free, best, inlier)
    d, h, _ = (a.reshape(geo.ny, geo.nx) for a in m.observed(0))
    assert np.all(h == 0) and np.all(d[38, 5:43] > 0) and np.all(d[38, 45:] == 0) and np.all(d[:38] == 0)
    through_wall = np.array([[[0.2, 1.0, 0.0]]])
    l_wall, _, _ = m.evaluate(through_wall, free)
    l_free, _, _ = m.evaluate(along, free)
    assert l_wall[0] < l_free[0] - 1.0
    assert l_wall[0] >= np.log(0.1) - 1e-12                  # a spurious no-return: never below eps


def test_prior_weight_scales_the_laser_cell_prior_only():
    p = SlamParams().with_overrides(["laser.prior_cells=0"])
    sonar = ob.model_from_params(p)
    for w in (1.0, 0.01):
        m = ob.model_from_params(p.with_overrides([f"laser.prior_weight={w}"]), laser=True)
        assert m[ob.M_TWEAK_D] == pytest.approx(p.model.tweak_d * w) and m[ob.M_TWEAK_H] == pytest.approx(p.model.tweak_h * w)
        assert ob.model_from_params(p.with_overrides([f"laser.prior_weight={w}"])).tolist() == sonar.tolist()
    with pytest.raises(UserError, match="laser.prior_weight"):
        p.with_overrides(["laser.prior_weight=0"])


def test_the_default_laser_cell_prior_is_dp_slams_in_cells_of_the_run():
    """lowMap.c: unseen cells stop a beam once per 8 m, with the strength of 4 cells' length
    seen; the cells are the run's (--resolution), and sonar / IR keep model.tweak_d / tweak_h."""
    for res in (0.05, 0.1):
        p = SlamParams(resolution=res)
        m = ob.model_from_params(p, laser=True)
        assert m[ob.M_TWEAK_D] == pytest.approx(4 * res) and m[ob.M_TWEAK_H] == pytest.approx(4 * res / 8.0)
        assert ob.model_from_params(p)[ob.M_TWEAK_D] == pytest.approx(p.model.tweak_d)
    m = ob.model_from_params(SlamParams().with_overrides(["laser.prior_cells=2", "laser.prior_stop_distance=4"]),
                             laser=True)
    assert m[ob.M_TWEAK_D] == pytest.approx(0.1) and m[ob.M_TWEAK_H] == pytest.approx(0.025)
    with pytest.raises(UserError, match="laser.prior_stop_distance"):
        SlamParams().with_overrides(["laser.prior_stop_distance=0"])


def test_a_light_prior_makes_a_mapped_wall_opaque():
    """A ring wall written 5 times: a scan whose readings run 0.2 m past it (the pose of a
    particle ahead of the one that mapped it) loses much more against the scan that ends on
    it when the cell prior is light: the wall's own stops decide, unknown-like transparency
    does not remain. Behind the wall (0.2 m short) the light prior also costs more."""
    geo = GridGeometry(0.0, 0.0, 0.05, 80, 80)
    pose = np.array([[[2.0, 2.0, 0.0]]])

    def ring(r):
        yaw = np.linspace(-np.pi, np.pi, 36, endpoint=False)
        mounts = np.stack([np.zeros(36), np.zeros(36), yaw], axis=1)
        return ob.beam_rows(36, mount=mounts, rng=r, sigma=0.035, free_w=1.0, stop_w=1.0, eps=0.1, uniform=1 / 8)

    gap = {}
    for w in (1.0, 0.01):
        m = SharedMap(1, geo, ob.model_vector(0.3 * w, w / 3.0))
        for _ in range(5):
            _, best, inlier = m.evaluate(pose, ring(1.0))
            m.commit(np.array([0]), pose, ring(1.0), best, inlier)
        on = m.evaluate(pose, ring(1.0))[0][0]
        gap[w] = (on - m.evaluate(pose, ring(1.2))[0][0], on - m.evaluate(pose, ring(0.8))[0][0])
    assert gap[0.01][0] > gap[1.0][0] + 5.0, gap
    assert gap[0.01][1] > gap[1.0][1], gap


def test_endpoints_are_projected_from_the_pose():
    angles = np.array([-math.pi / 2, 0.0, math.pi / 2])
    ranges = np.array([[1.0, 2.0, 8.183]])
    used = laser.used_beams(ranges, 8.183, LaserParams(beam_step=1))
    pts = laser.endpoints(np.array([[1.0, 1.0, math.pi / 2]]), ranges, angles, np.array([0.5, 0.0, 0.0]), used)
    # laser at (1, 1.5) facing +y: the right beam ends at (2, 1.5), the front one at (1, 3.5)
    assert np.allclose(pts, [[2.0, 1.5], [1.0, 3.5]])


# ----------------------------------------------------------------------------- consistency


def test_endpoint_score_counts_one_cell_tolerance():
    geo = GridGeometry(0.0, 0.0, 0.1, 10, 10)
    occ = np.zeros((10, 10), np.float32)
    occ[5, 5] = 0.9
    occ[0, 0] = np.nan
    pts = np.array([[0.55, 0.55], [0.65, 0.45], [0.75, 0.55], [0.05, 0.05], [-5.0, 0.0]])
    # on the cell, a diagonal neighbour, two cells away, unknown cell, outside the grid
    assert cs.endpoint_score(occ, geo, pts, 0.5) == pytest.approx(2 / 5)


def test_consistency_prefers_the_true_trajectory():
    """A synthetic box room: scans from the true poses score best; more heading drift, lower score."""
    rng = np.random.default_rng(5)
    geo = GridGeometry.covering(-1.0, -1.0, 7.0, 5.0, 0.05)
    k = 25
    truth = np.stack([np.linspace(1.0, 5.0, k), np.full(k, 2.0), np.zeros(k)], axis=1)
    angles = np.radians(np.arange(-90, 91, 3.0))
    ranges = np.array([_box_ranges(p, angles, 0.0, 0.0, 6.0, 4.0) for p in truth]) + 0.005 * rng.standard_normal((k, len(angles)))
    lp = LaserParams(beam_step=1)
    beams = [laser.scan_rows(ranges[i], angles, np.zeros(3), 8.0, lp) for i in range(k)]
    used = laser.used_beams(ranges, 8.0, lp)
    model = ob.model_vector(0.3, 1 / 3)
    scores = []
    for final_drift in (0.0, 0.1, 0.2, 0.3):          # rad of heading drift at the last scan
        poses = truth.copy()
        poses[:, 2] += np.linspace(0.0, final_drift, k)
        pts = laser.endpoints(poses, ranges, angles, np.zeros(3), used)
        scores.append(cs.scan_consistency(poses, beams, pts, geo, model)[0])
    assert scores[0] > 0.98
    assert all(a > b for a, b in zip(scores, scores[1:])), scores
    assert scores[-1] < scores[0] - 0.1


def test_shifted_scores_are_the_one_shift_at_a_time_scores():
    """The closure search's scores of all shifts at once equal, bit for bit, scoring each
    shifted copy of the points on its own (as the search once did)."""
    rng = np.random.default_rng(11)
    geo = GridGeometry(-1.0, 0.5, 0.05, 60, 40)
    mask = rng.random(geo.shape) < 0.15
    near = cs._near_mask(mask)
    pts = np.stack([rng.uniform(-1.2, 2.2, 300), rng.uniform(0.3, 2.7, 300)], axis=1)   # some outside the grid
    c = pts.mean(axis=0)
    rel = pts - c
    xs = np.arange(-0.5, 0.5 + 1e-9, 0.1)
    ys = 0.013 + np.arange(-0.3, 0.3 + 1e-9, 0.025)
    ths = np.radians(np.arange(-6.0, 6.0 + 1e-9, 1.5))
    got = cs.shifted_scores(near, geo, c, rel, xs, ys, ths)
    assert got.shape == (len(ths), len(xs), len(ys))
    for a, dth in enumerate(ths):
        cs_, sn = np.cos(dth), np.sin(dth)
        for i, dx in enumerate(xs):
            for k, dy in enumerate(ys):
                q = np.stack([c[0] + dx + cs_ * rel[:, 0] - sn * rel[:, 1],
                              c[1] + dy + sn * rel[:, 0] + cs_ * rel[:, 1]], 1)
                assert got[a, i, k] == cs._lookup(near, geo, q).mean()
    assert 0.0 < got.min() < got.max() < 1.0


def test_loop_closure_measures_the_offset_of_the_last_pass_and_splits_it():
    """A path through a box room whose last pass (over the first's ground) is moved 0.2 m
    across its heading: the closure score drops and the search finds that shift, across."""
    geo = GridGeometry.covering(-1.0, -1.0, 7.0, 5.0, 0.05)
    angles = np.radians(np.arange(-90, 91, 2.0))
    lp = LaserParams(beam_step=1)
    model = ob.model_vector(0.3, 1 / 3)
    xs = np.concatenate([np.linspace(1.0, 2.5, 10), np.linspace(2.6, 4.4, 20), np.linspace(1.0, 2.5, 10)])
    truth = np.stack([xs, np.full(len(xs), 1.5), np.zeros(len(xs))], axis=1)
    ranges = np.array([_box_ranges(p, angles, 0.0, 0.0, 6.0, 4.0) for p in truth])
    beams = [laser.scan_rows(ranges[i], angles, np.zeros(3), 8.0, lp) for i in range(len(xs))]
    used = laser.used_beams(ranges, 8.0, lp)

    def closure(poses):
        return cs.loop_closure(poses, beams, lambda idx: laser.endpoints(poses[idx], ranges[idx], angles,
                                                                          np.zeros(3), used[idx]), geo, model)
    closed = closure(truth)
    assert closed["closure_score"] > 0.9 and closed["closure_offset_m"] < 0.03
    off = truth.copy()
    off[-10:, 1] += 0.2
    opened = closure(off)
    assert opened["closure_score"] < closed["closure_score"] - 0.3
    # to within a cell: the score counts endpoints within one cell of a wall, so shifts
    # closer than that tie, and ties keep the smaller shift
    assert opened["closure_across_m"] == pytest.approx(-0.2, abs=0.051)
    assert abs(opened["closure_along_m"]) <= 0.051


def _box_ranges(pose, angles, x0, y0, x1, y1):
    """Ranges (m) from pose to the walls of the box [x0, x1] x [y0, y1] (the pose inside it)."""
    a = pose[2] + angles
    c, s = np.cos(a), np.sin(a)
    with np.errstate(divide="ignore"):
        tx = np.where(c > 0, (x1 - pose[0]) / c, np.where(c < 0, (x0 - pose[0]) / c, np.inf))
        ty = np.where(s > 0, (y1 - pose[1]) / s, np.where(s < 0, (y0 - pose[1]) / s, np.inf))
    return np.minimum(tx, ty)


# ----------------------------------------------------------------------------- the job


def test_slam_on_the_excerpt_beats_odometry(excerpt_log, tmp_path):
    params = SlamParams(particles=30, seed=2)
    params.laser.beam_step = 3
    m = run_slam(excerpt_log, params, tmp_path / "out")
    for name in ("result.mcap", "map.png", "metrics.json"):
        assert (tmp_path / "out" / name).stat().st_size > 0
    saved = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert saved["iterations"] == 20 and saved["motion_model"] == "differential"
    assert "ate_m" not in saved                       # no truth in a real log
    assert 0.0 < saved["odometry_scan_consistency"] < 1.0
    assert saved["scan_consistency"] > saved["odometry_scan_consistency"]
    assert saved["scan_consistency"] == pytest.approx(m["scan_consistency"])


def test_slam_cli_on_a_laser_log(excerpt_log, tmp_path):
    code, _, err = run(["slam", excerpt_log, "--particles", "5", "-o", tmp_path / "o", "--quiet",
                        "--set", "laser.beam_step=9"])
    assert code == 0, err
    first = json.loads((tmp_path / "o" / "metrics.json").read_text())
    code, _, err = run(["slam", excerpt_log, "--particles", "5", "-o", tmp_path / "o2", "--quiet",
                        "--set", "laser.beam_step=9"])
    second = json.loads((tmp_path / "o2" / "metrics.json").read_text())
    assert first["scan_consistency"] == second["scan_consistency"]    # same seed, same result
    code, _, err = run(["slam", excerpt_log, "--particles", "5", "-o", tmp_path / "o3", "--quiet",
                        "--set", "laser.beam_step=0"])
    assert code == 2 and "beam_step" in err and "Traceback" not in err
    code, _, err = run(["slam", excerpt_log, "--particles", "5", "-o", tmp_path / "o4", "--quiet",
                        "--prior", "courses/none.yaml"])
    assert code == 2 and "prior" in err
