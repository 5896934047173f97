"""DP-SLAM building blocks: ray traversal, observation model, sensor and motion models."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from fastmap_cli.kinematics import integrate_pose
from fastmap_cli.robot_description import thesis_robot
from fastmap_cli.slam.models import motion
from fastmap_cli.slam.models import observation as ob
from fastmap_cli.slam.models import sensor_models as sm
from fastmap_cli.slam.models.raytrace import trace
from fastmap_cli.slam.params import IrParams, MotionParams, SonarParams


def brute_force_cells(x0, y0, ang, length, origin, res, shape, step=1e-4):
    """Cells (in order) and metres per cell by dense sampling of the segment."""
    ny, nx = shape
    n = int(length / step)
    s = (np.arange(n) + 0.5) * step
    px = x0 + s * math.cos(ang)
    py = y0 + s * math.sin(ang)
    ix = np.floor((px - origin[0]) / res).astype(int)
    iy = np.floor((py - origin[1]) / res).astype(int)
    inside = (ix >= 0) & (iy >= 0) & (ix < nx) & (iy < ny)
    if not inside.all():
        first_out = int(np.argmin(inside))
        ix, iy = ix[:first_out], iy[:first_out]
    flat = iy * nx + ix
    order, lengths = [], []
    for c in flat:
        if not order or order[-1] != c:
            order.append(int(c))
            lengths.append(0.0)
        lengths[-1] += step
    return order, np.array(lengths)


@settings(max_examples=60, deadline=None)
@given(x0=st.floats(0.01, 1.99), y0=st.floats(0.01, 1.49), ang=st.floats(-math.pi, math.pi),
       length=st.floats(0.01, 3.0))
def test_trace_matches_dense_sampling(x0, y0, ang, length):
    origin, res, shape = (0.0, 0.0), 0.1, (15, 20)

    def on_edge(v):
        # a line running exactly along a cell edge belongs to either row (or column): the
        # sampling and the walk may legitimately pick different ones
        return abs(v / res - round(v / res)) < 1e-6

    assume(not (on_edge(y0) and abs(math.sin(ang)) < 1e-9))
    assume(not (on_edge(x0) and abs(math.cos(ang)) < 1e-9))
    cells, seg, s_enter = trace(x0, y0, ang, length, origin, res, shape)
    want, want_len = brute_force_cells(x0, y0, ang, length, origin, res, shape)
    # pieces are contiguous and add up to the traced length
    assert np.allclose(s_enter[1:], (s_enter + seg)[:-1])
    assert s_enter[0] == 0.0
    assert np.isclose(np.sum(seg), np.sum(want_len), atol=2e-3)
    # every cell the line really crosses is there with its length (cells only grazed at a
    # corner may be missed by the sampling, so only substantial pieces are compared)
    for c, x in zip(want, want_len):
        if x > 1e-3:
            assert c in cells.tolist()
            assert abs(seg[cells.tolist().index(c)] - x) < 2e-3


def test_trace_axis_aligned_exact():
    cells, seg, s_enter = trace(0.05, 0.05, 0.0, 0.3, (0.0, 0.0), 0.1, (4, 10))
    assert cells.tolist() == [0, 1, 2, 3]
    assert np.allclose(seg, [0.05, 0.1, 0.1, 0.05])
    # leaving the grid stops the walk
    cells, seg, _ = trace(0.95, 0.05, 0.0, 5.0, (0.0, 0.0), 0.1, (4, 10))
    assert cells.tolist() == [9] and np.isclose(seg[0], 0.05)
    # a start outside the grid gives nothing
    assert len(trace(-0.5, 0.05, 0.0, 1.0, (0.0, 0.0), 0.1, (4, 10))[0]) == 0


def test_stop_probability_and_opacity():
    model = ob.model_vector(0.1, 1.0 / 3.0)
    # a free cell (much distance, no stops) is more transparent than an unknown one,
    # which is more transparent than a cell where beams stopped
    free = ob.stop_rate(5.0, 0.0, 0.1, 1 / 3)
    unknown = ob.stop_rate(0.0, 0.0, 0.1, 1 / 3)
    full = ob.stop_rate(0.05, 4.0, 0.1, 1 / 3)
    assert free < unknown < full
    assert np.isclose(unknown, (1 / 3) / 0.1)
    # the likelihood of a reading peaks when the occupied cell is at the measured range
    res = 0.05
    n = 40
    seg = np.full(n, res)
    s_enter = np.arange(n) * res
    d = np.full(n, 1.0)
    h = np.zeros(n)
    wall = 20
    d[wall], h[wall] = 0.025, 5.0
    centre = s_enter[wall] + res / 2
    at_wall = ob.line_likelihood(d, h, seg, s_enter, centre, 0.02, model)
    before = ob.line_likelihood(d, h, seg, s_enter, centre - 0.3, 0.02, model)
    after = ob.line_likelihood(d, h, seg, s_enter, centre + 0.3, 0.02, model)
    assert at_wall > 10 * before and at_wall > 10 * after


def test_inlier_weight_and_mixture():
    assert ob.inlier_weight(0.0, 0.1, 0.3, True) == 0.0
    assert ob.inlier_weight(100.0, 0.1, 0.3, True) > 0.99
    assert ob.inlier_weight(0.0, 0.1, 0.3, False) == 1.0
    assert np.isclose(ob.reading_log_likelihood(0.0, 0.1, 0.25), math.log(0.025))


def test_ir_and_sonar_conversions():
    desc = thesis_robot()
    p = IrParams()
    a, b = sm.ir_calibration(desc, p)
    r = sm.ir_ranges([15, 60, 100, 215, 1023], a, b, p)
    # adc 100 -> 50000 / 85 mm = 0.588 m (used); 215 -> 0.25 m; 60 -> 1.11 m (beyond 60 cm: dropped)
    assert np.isnan(r[0]) and np.isnan(r[1])
    assert np.isclose(r[2], 50.0 / 85.0) and np.isclose(r[3], 0.25)
    assert np.isnan(r[4])    # 50000 / 1008 mm = 5 cm: below the 8 cm minimum
    sp = SonarParams()
    tick_s, c = sm.sonar_calibration(desc)
    rs = sm.sonar_ranges([0, 58, 100], tick_s, c, sp)
    assert np.isnan(rs[0])   # time-out: never free space
    assert np.isclose(rs[1], 58 * 1e-4 * 343 / 2) and np.isclose(rs[2], 100 * 1e-4 * 343 / 2)
    # the fan narrows with range as the cone's reach does, within the configured limits
    halves = sm.fan_half_angle(np.array([0.3, 1.0, 2.0, 3.5]), sp)
    assert np.all(np.diff(halves) <= 0)
    assert halves[0] <= math.radians(sp.fan_max_half_deg) + 1e-12
    assert halves[-1] >= math.radians(sp.fan_min_half_deg) - 1e-12
    # noise grows with range (IR: doubling from 40 to 60 cm)
    s40, s60 = sm.ir_sigma(np.array([0.4, 0.6]), p)
    assert 1.8 < s60 / s40 < 2.2


def test_motion_without_noise_is_the_kinematics():
    p = MotionParams(translation_noise=0.0, rotation_noise=0.0, min_translation_sigma=0.0, min_rotation_sigma=0.0)
    rng = np.random.default_rng(0)
    v = np.array([0.2, 0.05, 0.3])
    vel = motion.sample_velocities(v, 4, 0.3, rng, p, 0.17)
    assert np.allclose(vel, v)
    start = np.array([[1.0, 2.0, 0.5]] * 4)
    end, slots = motion.move(start, vel, 0.3, np.array([0.0, 0.5, 1.0]))
    want = integrate_pose(start[0], v, 0.3)
    assert np.allclose(end[0], want)
    assert np.allclose(slots[0, 0], start[0])
    assert np.allclose(slots[0, 1], integrate_pose(start[0], v, 0.15))
    assert np.allclose(slots[0, 2], want)


def test_motion_noise_is_proportional_and_seeded():
    p = MotionParams(noise_scale=1.0, min_translation_sigma=0.0, min_rotation_sigma=0.0)
    v = np.array([0.2, 0.0, 0.0])
    a = motion.sample_velocities(v, 20000, 0.3, np.random.default_rng(1), p, 0.17)
    b = motion.sample_velocities(v, 20000, 0.3, np.random.default_rng(1), p, 0.17)
    assert np.array_equal(a, b)
    speed = np.hypot(a[:, 0], a[:, 1])
    assert abs(np.std(speed) / 0.2 - p.translation_noise) < 0.005
    # driving straight still turns a little (wheel-speed mismatch), proportional to speed
    assert abs(np.std(a[:, 2]) - p.rotation_noise * 0.2 / 0.17) < 0.003
    still = motion.sample_velocities(np.zeros(3), 100, 0.3, np.random.default_rng(1), p, 0.17)
    assert np.allclose(still, 0.0)


@pytest.mark.parametrize("factor", [1.0, 0.98])
def test_fade_table(factor):
    t = ob.fade_table(factor, 10)
    assert t[0] == 1.0 and np.allclose(t, factor ** np.arange(10))
