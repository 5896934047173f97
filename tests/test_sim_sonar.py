"""The simulated SRF04: exact noise-free echoes and each effect of thesis chapter 2."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fastmap_cli.devices.sim import SimParams, SimulatedRobot
from fastmap_cli.devices.sim.scenes import pole, scene, wall

X0, Y0 = 1.0, 4.0
SX = X0 + 0.20  # sonar 0 sits on the rim, yaw 0: it looks along +x when the robot heads 0
C = 343.0
TICK = 1e-4


def exact_ticks(d):
    return 2.0 * d / C / TICK


def sonar_robot(objects, params, seed=0, start=(X0, Y0, 0.0)):
    return SimulatedRobot(scene(objects, start), params, seed=seed)


def sonar_readings(robot, n, index=0, max_t=600.0):
    """The next ``n`` fresh readings of sonar ``index`` (ticks), with their fire times."""
    ticks, times = [], []
    last = -1.0
    t = robot.clock()
    while len(ticks) < n and t < max_t:
        t += 0.01
        robot.wait_until(t)
        _, k, st = robot.read_us()
        if st[index] != last and st[index] > 0:
            last = st[index]
            ticks.append(k[index])
            times.append(st[index])
    return np.array(ticks), np.array(times)


def params(**sonar):
    base = SimParams().noise_free()
    return dataclasses.replace(base, sonar=dataclasses.replace(base.sonar, **sonar))


@pytest.mark.parametrize("d", [0.25, 0.5, 1.0, 2.0, 3.5])
def test_noise_free_ticks_equal_geometric_distance(d):
    r = sonar_robot([wall("w", SX + d, 0.5, SX + d, 7.5)], SimParams().noise_free())
    ticks, _ = sonar_readings(r, 3)
    assert np.all(np.abs(ticks - exact_ticks(d)) <= 1.0), (ticks, exact_ticks(d))


def test_the_tick_count_is_unbiased_as_the_firmware_polls_it():
    # Noise free over walls at 24 distances spread over one tick: the firmware counts the polls
    # that see the echo line high, on average the echo's length in ticks; the old floor model
    # (tick_phase=0) reads half a tick short.
    ds = 1.0 + np.arange(24) * (C * TICK / 2) / 24
    err = {}
    for phase in (0.5, 0.0):
        e = []
        for d in ds:
            r = sonar_robot([wall("w", SX + float(d), 0.5, SX + float(d), 7.5)], params(tick_phase=phase))
            e.append(sonar_readings(r, 1)[0][0] - exact_ticks(d))
        err[phase] = np.array(e)
    assert abs(err[0.5].mean()) < 0.1 and np.all(np.abs(err[0.5]) <= 0.5 + 1e-6), err[0.5]
    assert abs(err[0.0].mean() + 0.5) < 0.1, err[0.0]


def test_nearest_surface_in_the_cone_gives_the_echo():
    # A wall straight ahead at 2 m and a pole 15 deg off axis at 1.2 m: the pole answers.
    a = math.radians(15)
    objs = [wall("w", SX + 2.0, 0.5, SX + 2.0, 7.5), pole("p", SX + 1.2 * math.cos(a), Y0 + 1.2 * math.sin(a), 0.02)]
    ticks, _ = sonar_readings(sonar_robot(objs, SimParams().noise_free()), 2)
    assert np.all(np.abs(ticks - exact_ticks(1.18)) <= 1.5)


def test_beyond_max_range_times_out():
    r = sonar_robot([wall("w", SX + 3.8, 0.5, SX + 3.8, 7.5)], SimParams().noise_free())
    ticks, _ = sonar_readings(r, 3)
    assert np.all(ticks == 0)


@pytest.mark.parametrize("deg, dist, seen", [
    (0, 3.0, True), (10, 2.9, True), (20, 1.5, True), (20, 2.5, False),
    (30, 0.5, True), (30, 1.0, False), (38, 0.3, False), (45, 0.3, False),
])
def test_cone_reach_shrinks_with_off_axis_angle(deg, dist, seen):
    """Statistically, with all noise on: a pole is seen where the cone reaches it."""
    a = math.radians(deg)
    p = pole("p", SX + dist * math.cos(a), Y0 + dist * math.sin(a), 0.02)
    ticks, _ = sonar_readings(sonar_robot([p], SimParams(), seed=deg), 60)
    hit = np.abs(ticks - exact_ticks(dist - 0.02)) <= 4
    if seen:
        assert hit.mean() > 0.75, hit.mean()
    else:
        assert hit.mean() < 0.1, hit.mean()


def tilted_wall(id, cx, cy, incidence, half, material):
    """A wall through (cx, cy) whose normal is ``incidence`` rad from the -x direction."""
    ux, uy = math.sin(incidence), math.cos(incidence)
    return wall(id, cx - half * ux, cy - half * uy, cx + half * ux, cy + half * uy, material)


def test_specular_metal_loses_the_beam_at_grazing_incidence():
    inc = math.radians(65)
    metal = sonar_readings(sonar_robot([tilted_wall("m", SX + 1.0, Y0, inc, 0.5, "metal")], SimParams(), seed=1), 100)[0]
    wood = sonar_readings(sonar_robot([tilted_wall("m", SX + 1.0, Y0, inc, 0.5, "wood")], SimParams(), seed=2), 100)[0]
    square = sonar_readings(sonar_robot([tilted_wall("m", SX + 1.0, Y0, 0.0, 0.5, "metal")], SimParams(), seed=3), 100)[0]
    assert np.mean(metal == 0) > 0.8
    assert np.mean(wood == 0) < 0.05
    assert np.mean(np.abs(square - exact_ticks(1.0)) <= 2) > 0.8
    no_specular = dataclasses.replace(SimParams(), sonar=dataclasses.replace(SimParams().sonar, specular=False))
    assert np.mean(sonar_readings(sonar_robot([tilted_wall("m", SX + 1.0, Y0, inc, 0.5, "metal")], no_specular), 50)[0] == 0) < 0.05


def multipath_scene():
    """Metal at 1 m, 65 deg incidence; the burst bounces off 50 deg left to a wood board 1.5 m on."""
    inc = math.radians(65)
    hx, hy = SX + 1.0, Y0
    rx, ry = math.cos(math.radians(50)), math.sin(math.radians(50))
    wx, wy = hx + 1.5 * rx, hy + 1.5 * ry
    board = wall("board", wx + 0.15 * ry, wy - 0.15 * rx, wx - 0.15 * ry, wy + 0.15 * rx, "wood")
    return [tilted_wall("metal", hx, hy, inc, 0.5, "metal"), board]


def test_multipath_echo_is_half_the_bounced_path():
    exact = sonar_readings(sonar_robot(multipath_scene(), params(multipath=True, multipath_prob=1.0)), 5)[0]
    assert np.all(np.abs(exact - exact_ticks(2.5)) <= 1.0), exact
    lost = sonar_readings(sonar_robot(multipath_scene(), params(multipath=True, multipath_prob=0.0)), 5)[0]
    assert np.all(lost == 0)
    # With the thesis noise and a 50 % chance: about half the readings come via the board.
    ticks = sonar_readings(sonar_robot(multipath_scene(), SimParams(), seed=4), 300)[0]
    via = np.abs(ticks - exact_ticks(2.5)) <= 3
    assert 0.33 < via.mean() < 0.6, via.mean()
    assert np.mean(ticks == 0) > 0.3


def room(half=1.0):
    # A room around the robot is an open polyline back to its first point (closed = solid).
    return [{"id": "room", "shape": "polyline", "material": "wood",
             "points": [[X0 - half, Y0 - half], [X0 + half, Y0 - half], [X0 + half, Y0 + half],
                        [X0 - half, Y0 + half], [X0 - half, Y0 - half]]}]


def all_readings(robot, n_cycles):
    out, seen = [], set()
    t = robot.clock()
    while len(out) < 6 * n_cycles:
        t += 0.004
        robot.wait_until(t)
        _, ticks, st = robot.read_us()
        for i in range(6):
            if st[i] > 0 and (i, st[i]) not in seen:
                seen.add((i, st[i]))
                out.append((st[i], i, ticks[i]))
    return sorted(out)


def test_crosstalk_when_sonars_fire_less_than_22ms_apart():
    truth = {i: k for _, i, k in all_readings(sonar_robot(room(), params()), 2)}
    fast = all_readings(sonar_robot(room(), params(slot=0.006, crosstalk=True), seed=5), 60)
    short = np.mean([k < truth[i] - 3 for _, i, k in fast])
    assert short > 0.1, short
    quiet = all_readings(sonar_robot(room(), params(slot=0.006, crosstalk=False), seed=5), 30)
    assert all(abs(k - truth[i]) <= 1 for _, i, k in quiet)
    slow = all_readings(sonar_robot(room(), params(slot=0.022, crosstalk=True), seed=5), 30)
    assert all(abs(k - truth[i]) <= 1 for _, i, k in slow)


@pytest.mark.parametrize("rate", [0.1, 0.3])
def test_outlier_rate(rate):
    truth = {i: k for _, i, k in all_readings(sonar_robot(room(), params()), 2)}
    got = all_readings(sonar_robot(room(), params(outliers=True, outlier_rate=rate), seed=6), 150)
    off = np.mean([abs(k - truth[i]) > 3 for _, i, k in got])
    assert abs(off - rate * 0.96) < 0.045, off


def test_default_outlier_rate_is_one_in_ten():
    assert SimParams().sonar.outlier_rate == pytest.approx(0.1)


def test_sequential_polling_with_own_sample_times():
    got = all_readings(sonar_robot(room(), params()), 5)
    times = np.array([t for t, _, _ in got])
    order = [i for _, i, _ in got]
    assert order[:12] == list(range(6)) * 2
    assert times[0] == pytest.approx(0.001)  # so that sample_t 0 means "no reading yet"
    assert np.allclose(np.diff(times), 0.022)  # echoes shorter than a slot: one slot each
    # Nothing to hear: each sonar waits for the 36 ms time-out and 10 ms reset.
    lonely = all_readings(sonar_robot([], params()), 3)
    assert all(k == 0 for _, _, k in lonely)
    assert np.allclose(np.diff([t for t, _, _ in lonely]), 0.046)


def test_readings_are_never_from_the_future():
    r = sonar_robot(room(), SimParams(), seed=7)
    for k in range(1, 40):
        r.wait_until(k * 0.1)
        t, ticks, st = r.read_us()
        assert all(s <= t + 1e-9 for s in st)
        assert all(s + tk * TICK <= t + 1e-9 for s, tk in zip(st, ticks))


def test_range_noise():
    got = sonar_readings(sonar_robot([wall("w", SX + 1.5, 0.5, SX + 1.5, 7.5)], params(range_noise=True), seed=8), 200)[0]
    d = got * TICK * C / 2
    assert 0.008 < d.std() < 0.016
    assert abs(d.mean() - 1.5) < 0.012
