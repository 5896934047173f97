"""Numba kernels of the robot's motion: command noise, drift, integration with collisions.

Velocities are body-frame ``(vx, vy, omega)`` (m/s, m/s, rad/s; x forward, y left); poses
``(x, y, theta)`` in the world (m, rad). ``p`` is the packed array of params.pack_motion.
"""

from __future__ import annotations

import math

from numba import njit

from fastmap_cli.devices.sim import params as P
from fastmap_cli.devices.sim.geometry import disc_hits
from fastmap_cli.devices.sim.rng import normal
from fastmap_cli.kinematics import wrap_angle_nb


@njit(cache=True)
def executed_velocity(vx, vy, om, p, rng, out):
    """The velocity the robot really drives for one command (noise drawn once per command)."""
    speed = math.hypot(vx, vy)
    if p[P.MO_NOISE] > 0.0:
        scale = 1.0 + p[P.MO_TRANS] * normal(rng)
        turn = p[P.MO_TRANS] * normal(rng)
        c = math.cos(turn)
        s = math.sin(turn)
        vx, vy = scale * (c * vx - s * vy), scale * (s * vx + c * vy)
        om = om * (1.0 + p[P.MO_ROT] * normal(rng)) + p[P.MO_ROT] * normal(rng) * speed / p[P.MO_BASE_RADIUS]
    if p[P.MO_DRIFT] > 0.0:
        om = om + p[P.MO_DRIFT_OMEGA] * speed
        vy = vy + p[P.MO_DRIFT_LAT] * speed
    out[0] = vx
    out[1] = vy
    out[2] = om


@njit(cache=True)
def integrate(x, y, th, vx, vy, om, dt):
    """Pose after ``dt`` s at constant body velocity (exact arc, as kinematics.integrate_pose)."""
    if abs(om) < 1e-9:
        dx = vx * dt
        dy = vy * dt
    else:
        s = math.sin(om * dt)
        c = math.cos(om * dt)
        dx = (vx * s - vy * (1.0 - c)) / om
        dy = (vx * (1.0 - c) + vy * s) / om
    ct = math.cos(th)
    st = math.sin(th)
    return x + ct * dx - st * dy, y + st * dx + ct * dy, wrap_angle_nb(th + om * dt)


@njit(cache=True)
def step(pose, vel, dt, segs, p):
    """Advance ``pose`` (3,) in place by ``dt``; returns True if a collision stopped the step."""
    nx, ny, nth = integrate(pose[0], pose[1], pose[2], vel[0], vel[1], vel[2], dt)
    if p[P.MO_COLLISIONS] > 0.0 and (nx != pose[0] or ny != pose[1]):
        if disc_hits(nx, ny, p[P.MO_RADIUS], segs):
            return True
    pose[0] = nx
    pose[1] = ny
    pose[2] = nth
    return False
