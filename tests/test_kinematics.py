"""Omni-wheel kinematics and the thesis robot description."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fastmap_cli import kinematics
from fastmap_cli.kinematics import (
    body_velocity_to_pots,
    integrate_pose,
    pots_to_body_velocity,
    pots_to_wheel_speeds,
    wrap_angle,
)
from fastmap_cli.robot_description import alternative_robot, sensors_of_kind, thesis_robot


def test_stop_code_gives_no_motion():
    d = thesis_robot()
    assert np.allclose(pots_to_body_velocity((0x40, 0x40, 0x40), d), 0.0)


def test_full_scale_codes():
    d = thesis_robot()
    assert pots_to_wheel_speeds((0, 0, 0), d) == pytest.approx([-0.5] * 3)
    assert pots_to_wheel_speeds((127, 127, 127), d)[0] == pytest.approx(0.5 * 63 / 64)


@pytest.mark.parametrize("v", [(0.2, 0.0, 0.0), (0.0, -0.15, 0.0), (0.0, 0.0, 0.8), (0.1, 0.1, -0.3)])
def test_velocity_round_trip_within_one_code(v):
    d = thesis_robot()
    got = pots_to_body_velocity(body_velocity_to_pots(v, d), d)
    # one pot code is 0.5/64 m/s of wheel speed
    assert np.allclose(got[:2], v[:2], atol=0.012)
    assert got[2] == pytest.approx(v[2], abs=0.012 / 0.17)


def test_pure_rotation_turns_all_wheels_the_same_way():
    p = body_velocity_to_pots((0.0, 0.0, 1.0), thesis_robot())
    assert p[0] == p[1] == p[2] > 0x40


@pytest.mark.parametrize("v", [(0.2, 0.05, 0.4), (0.1, 0.0, 0.0), (0.0, 0.2, -1.0)])
def test_integrate_pose_matches_fine_euler_steps(v):
    pose = np.array([1.0, -2.0, 0.7])
    fine = pose.copy()
    n = 20000
    dt = 0.3 / n
    for _ in range(n):
        c, s = math.cos(fine[2]), math.sin(fine[2])
        fine = fine + dt * np.array([c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]])
    got = integrate_pose(pose, v, 0.3)
    assert np.allclose(got[:2], fine[:2], atol=1e-5)
    assert got[2] == pytest.approx(fine[2], abs=1e-6)


def test_thesis_robot_sensors():
    d = thesis_robot()
    sonar = sensors_of_kind(d, "sonar")
    ir = sensors_of_kind(d, "ir")
    assert len(sonar) == 6 and len(ir) == 6
    yaws = sorted(round(math.degrees(s["yaw"]) % 360) for s in sonar)
    assert yaws == [0, 60, 120, 180, 240, 300]
    for s in sonar + ir:  # each sensor on the rim, looking outward
        assert math.hypot(s["x"], s["y"]) == pytest.approx(0.2, abs=0.011)
        diff = math.atan2(s["y"], s["x"]) - s["yaw"]
        assert math.atan2(math.sin(diff), math.cos(diff)) == pytest.approx(0.0, abs=1e-5)
    assert d["wheels"]["diameter"] == 0.16
    assert len(sensors_of_kind(alternative_robot(), "ir")) == 4


def test_wrap_angle_one_formula_for_floats_arrays_and_kernels():
    a = np.random.default_rng(3).uniform(-20.0, 20.0, 200)
    a[:4] = (math.pi, -math.pi, 0.0, 3 * math.pi)
    wrapped = wrap_angle(a)
    assert np.all((wrapped >= -math.pi) & (wrapped < math.pi))
    assert np.allclose(np.sin(wrapped), np.sin(a)) and np.allclose(np.cos(wrapped), np.cos(a))
    scalars = [wrap_angle(float(x)) for x in a]
    assert all(type(w) is float for w in scalars)
    twin = kinematics.wrap_angle_nb
    assert np.array_equal(scalars, wrapped) and np.array_equal([twin(float(x)) for x in a], wrapped)
