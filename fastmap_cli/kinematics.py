"""Omni-wheel kinematics of the three-wheeled thesis robot: pot codes <-> body velocity.

Body velocity is ``(vx, vy, omega)`` in the robot frame (m/s, m/s, rad/s; x forward, y
left). Wheel i sits at angle ``a_i`` around the centre at ``base_radius`` L and drives along
the tangent, so its rim speed is ``-sin(a_i) vx + cos(a_i) vy + L omega``.

Angles: :func:`wrap_angle` (floats and arrays) and its numba twin ``wrap_angle_nb`` (for
njit kernels; numba is imported only when a kernel asks for it) are the one place angles are
wrapped to [-pi, pi).
"""

from __future__ import annotations

import math

import numpy as np


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def wrap_angle(a):
    """Angle ``a`` (rad) in [-pi, pi): a float for a number, an array for an array."""
    if np.ndim(a) == 0:
        return _wrap(float(a))
    return (np.asarray(a, np.float64) + np.pi) % (2.0 * np.pi) - np.pi


def __getattr__(name: str):
    if name == "wrap_angle_nb":  # compiled on first use, so that importing this module stays light
        from numba import njit

        twin = njit(cache=True)(_wrap)
        globals()["wrap_angle_nb"] = twin
        return twin
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def wheel_matrix(description: dict) -> np.ndarray:
    """(3, 3) matrix W with wheel rim speeds = W @ (vx, vy, omega)."""
    w = description["wheels"]
    a = np.asarray(w["angles"], dtype=np.float64)
    return np.stack([-np.sin(a), np.cos(a), np.full_like(a, w["base_radius"])], axis=1)


def pots_to_wheel_speeds(pots, description: dict) -> np.ndarray:
    """Wheel rim speeds (m/s), shape (3,), from pot codes 0..127 (0x40 = stop)."""
    p = description["pots"]
    span = p["max"] + 1 - p["stop"]
    volts = (np.asarray(pots, dtype=np.float64) - p["stop"]) / span * p["volts_full_scale"]
    return volts / p["volts_full_scale"] * description["wheels"]["max_wheel_speed"]


def pots_to_body_velocity(pots, description: dict) -> np.ndarray:
    """Body velocity (vx, vy, omega) that pot codes would give a slip-free robot."""
    return np.linalg.solve(wheel_matrix(description), pots_to_wheel_speeds(pots, description))


def body_velocity_to_pots(velocity, description: dict) -> tuple[int, int, int]:
    """The nearest pot codes for a body velocity (clipped to 0..127)."""
    p = description["pots"]
    speeds = wheel_matrix(description) @ np.asarray(velocity, dtype=np.float64)
    span = p["max"] + 1 - p["stop"]
    codes = np.rint(speeds / description["wheels"]["max_wheel_speed"] * span + p["stop"])
    codes = np.clip(codes, 0, p["max"]).astype(int)
    return int(codes[0]), int(codes[1]), int(codes[2])


def integrate_pose(pose, velocity, dt: float) -> np.ndarray:
    """Pose (x, y, theta) after moving with constant body velocity for ``dt`` seconds.

    Exact for constant (vx, vy, omega): the body-frame displacement is rotated along the arc.
    """
    x, y, th = pose
    vx, vy, om = velocity
    if abs(om) < 1e-9:
        dx, dy = vx * dt, vy * dt
    else:
        s, c = np.sin(om * dt), np.cos(om * dt)
        dx = (vx * s - vy * (1.0 - c)) / om
        dy = (vx * (1.0 - c) + vy * s) / om
    ct, st = np.cos(th), np.sin(th)
    return np.array([x + ct * dx - st * dy, y + st * dx + ct * dy, wrap_angle(th + om * dt)])
