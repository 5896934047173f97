"""Simulated motion: omni-wheel kinematics from pot codes, 5 % noise, drift, collisions, waypoints."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fastmap_cli.course import load_course
from fastmap_cli.devices.controllers import GoToTarget, course_controller
from fastmap_cli.devices.record_loop import record
from fastmap_cli.devices.sim import SimParams, SimulatedRobot
from fastmap_cli.devices.sim.scenes import scene, wall
from fastmap_cli.kinematics import body_velocity_to_pots, integrate_pose, pots_to_body_velocity
from fastmap_cli.paths import COURSES_DIR


def motion(**kw):
    base = SimParams().noise_free()
    return dataclasses.replace(base, motion=dataclasses.replace(base.motion, **kw))


def robot(params, objects=(), start=(2.0, 2.0, 0.3), seed=0):
    return SimulatedRobot(scene(list(objects), start), params, seed=seed)


@pytest.mark.parametrize("pots", [(70, 60, 64), (90, 90, 90), (40, 64, 88), (64, 64, 64)])
def test_noise_free_motion_follows_the_pot_kinematics(pots):
    r = robot(SimParams().noise_free())
    r.set_pots(pots)
    r.wait_until(0.9)
    v = pots_to_body_velocity(pots, r.description)
    expected = integrate_pose((2.0, 2.0, 0.3), v, 0.9)
    assert np.allclose(r.truth(), expected, atol=1e-9)


def test_stop_pots_keep_the_robot_still():
    r = robot(SimParams())
    r.set_pots((70, 70, 70))
    r.wait_until(0.3)
    r.stop()
    here = r.truth()
    r.wait_until(2.0)
    assert r.truth() == here


def _one_command_displacements(params, velocity, n, seed=0):
    r = robot(params, seed=seed, start=(4.0, 4.0, 0.0))
    pots = body_velocity_to_pots(velocity, r.description)
    v = pots_to_body_velocity(pots, r.description)
    out = []
    for _ in range(n):
        r.set_pose(4.0, 4.0, 0.0)
        r.set_pots(pots)
        r.wait_until(r.clock() + 0.3)
        x, y, th = r.truth()
        out.append((x - 4.0, y - 4.0, th))
    return np.array(out), v


def test_translation_and_rotation_noise_are_five_percent():
    p = motion(noise=True)
    d, v = _one_command_displacements(p, (0.2, 0.0, 0.0), 400, seed=1)
    length = np.hypot(d[:, 0], d[:, 1])
    nominal = math.hypot(v[0], v[1]) * 0.3
    assert np.std(length / nominal) == pytest.approx(0.05, rel=0.2)
    assert abs(np.mean(length / nominal) - 1.0) < 0.01
    # Rotation noise while turning on the spot: 5 % of the commanded turn.
    d, v = _one_command_displacements(p, (0.0, 0.0, 0.5), 400, seed=2)
    assert np.std(d[:, 2] / (v[2] * 0.3)) == pytest.approx(0.05, rel=0.2)


def test_systematic_drift():
    p = motion(drift=True, drift_omega_per_m=-0.1)
    r = robot(p, start=(1.0, 4.0, 0.0))
    pots = body_velocity_to_pots((0.2, 0.0, 0.0), r.description)
    r.set_pots(pots)
    speed = math.hypot(*pots_to_body_velocity(pots, r.description)[:2])
    r.wait_until(1.0 / speed)  # one metre
    assert r.truth()[2] == pytest.approx(-0.1, abs=1e-6)
    assert r.truth()[1] < 4.0  # drifted to the right


def test_collisions_stop_the_robot_at_the_wall():
    w = wall("w", 3.0, 0.5, 3.0, 7.5)
    r = robot(SimParams().noise_free(), [w], start=(2.0, 4.0, 0.0))
    r.set_pots(body_velocity_to_pots((0.3, 0.0, 0.0), r.description))
    r.wait_until(10.0)
    x = r.truth()[0]
    assert 3.0 - 0.2 - 0.01 < x < 3.0 - 0.2
    assert r.collisions > 0
    # Backing away works.
    r.set_pots(body_velocity_to_pots((-0.3, 0.0, 0.0), r.description))
    r.wait_until(11.0)
    assert r.truth()[0] < x - 0.2
    # Without collisions the robot drives through.
    r2 = robot(motion(collisions=False), [w], start=(2.0, 4.0, 0.0))
    r2.set_pots(body_velocity_to_pots((0.3, 0.0, 0.0), r2.description))
    r2.wait_until(10.0)
    assert r2.truth()[0] > 3.5


class _ListWriter:
    def __init__(self):
        self.messages = []

    def write(self, topic, t_ns, msg):
        self.messages.append((topic, t_ns, msg))

    def flush(self):
        pass

    def close(self):
        pass


@pytest.mark.parametrize("name", ["assault", "alternative", "corridor"])
def test_noise_free_robot_reaches_every_waypoint(name):
    course = load_course(COURSES_DIR / f"{name}.yaml")
    r = SimulatedRobot(course, SimParams().noise_free(), seed=0)
    w = _ListWriter()
    res = record(r, w, course_controller(course), duration=200.0)
    assert res.finished
    path = np.array([[m["x"], m["y"]] for topic, _, m in w.messages if topic == "/truth/pose"])
    for wp in course.waypoints:
        assert np.min(np.hypot(*(path - wp).T)) < 0.06
    assert np.hypot(*(path[-1] - course.waypoints[-1])) < 0.06
    assert r.collisions == 0


def test_noisy_robot_still_gets_near_the_goal():
    course = load_course(COURSES_DIR / "corridor.yaml")
    errs = []
    for seed in range(5):
        r = SimulatedRobot(course, SimParams(), seed=seed)
        res = record(r, _ListWriter(), course_controller(course), duration=200.0)
        assert res.finished
        errs.append(math.hypot(r.truth()[0] - course.waypoints[-1][0], r.truth()[1] - course.waypoints[-1][1]))
    # 1 m at 5 % noise: dead reckoning errors of a few centimetres, not metres.
    assert 0.0 < np.median(errs) < 0.25


def test_go_to_target_is_holonomic_and_keeps_heading():
    c = GoToTarget([[1.0, 1.0]], 0.2, start_pose=(0.0, 0.0, 0.7))
    vx, vy, om = c.command(0.0, (0.0, 0.0, 0.7))
    # Body velocity rotated back to the world points at the target at 0.2 m/s.
    wx = math.cos(0.7) * vx - math.sin(0.7) * vy
    wy = math.sin(0.7) * vx + math.cos(0.7) * vy
    assert math.hypot(wx, wy) == pytest.approx(0.2)
    assert math.atan2(wy, wx) == pytest.approx(math.pi / 4)
    assert om == 0.0
    # Near the target it slows down so one 0.3 s tick does not overshoot; then it is done.
    vx, vy, _ = c.command(1.0, (0.96, 0.96, 0.7))
    assert math.hypot(vx, vy) == pytest.approx(math.hypot(0.04, 0.04) / 0.3)
    assert c.command(2.0, (0.99, 0.99, 0.7)) is None
