"""The particles' motion model: omni-wheel body velocity from pot codes, with noise.

Each motion tick the robot drives the body velocity (vx, vy, omega) its pot codes give
(``fastmap_cli.kinematics``) for ``dt`` seconds. Every particle draws its own executed
velocity (same error family as the simulator: proportional translation scale and turn,
proportional rotation, rotation from wheel-speed mismatch; see ``params.MotionParams``)
and integrates it exactly along the arc. Poses of readings taken during the tick come
from the same arc at their time fractions.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from fastmap_cli.slam.models.contact import ContactMap
from fastmap_cli.slam.params import MotionParams


class OmniMotion:
    """The omni-wheel robot's motion model for ``filter.ParticleFilter``.

    An iteration's ``motion`` is the commanded body velocity (3,); it is driven for
    ``t1 - t0`` s; the reading poses are at the time fractions ``taus``.
    """

    def __init__(self, params: MotionParams, base_radius: float, contact: ContactMap | None = None):
        """``contact``: where a particle touches the prior map (``motion.stall_contact``; None:
        there is no prior map, and with ``stall_contact`` > 0 no particle stalls)."""
        self.params = params
        self.base_radius = float(base_radius)
        self.contact = contact
        self.log_correction: np.ndarray | None = None

    def initial_drift(self, n: int, rng: np.random.Generator) -> np.ndarray | None:
        """(n, 1) per-particle state, 1 while the particle is stalled, when stalls last
        (``stall_persist`` > 0); else None."""
        if self.params.stall_probability > 0 and self.params.stall_persist > 0:
            return np.zeros((n, 1))
        return None

    def sample(self, poses: np.ndarray, it, rng: np.random.Generator,
               drift: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(end poses (M, 3), slot poses (M, S, 3)) for M start poses (M, 3).

        ``drift`` (M, 1), when stalls last (``initial_drift``), is each proposal's stall state,
        updated in place. Also sets ``log_correction``: (M,) log importance weights of the
        proposals when stalls are started more often than the model believes they happen
        (``stall_correction``), else None.
        """
        dt = it.t1 - it.t0
        p = self.params
        vel = sample_velocities(it.motion, len(poses), dt, rng, p, self.base_radius)
        self.log_correction = None
        if p.stall_probability > 0:
            self._stall(poses, vel, dt, rng, drift)
        return move(poses, vel, dt, it.taus)

    def _stall(self, poses: np.ndarray, vel: np.ndarray, dt: float, rng: np.random.Generator,
               drift: np.ndarray | None) -> None:
        """Slow the stalled proposals' velocities ``vel`` (M, 3) in place; update the stall
        state ``drift`` and ``log_correction``. With ``stall_contact`` only the particles that
        touch the prior map draw (the others drive on, and draw nothing from ``rng``)."""
        p = self.params
        m = len(poses)
        sel = np.flatnonzero(self._touching(poses, vel, dt)) if p.stall_contact > 0 else np.arange(m)
        was = np.zeros(m, bool) if drift is None else drift[:, 0] > 0
        stalled = np.zeros(m, bool)
        if len(sel):
            u = rng.random((len(sel), 2))
            if drift is None:
                stalled[sel] = u[:, 0] < p.stall_probability
            else:
                stalled[sel] = np.where(was[sel], u[:, 0] < p.stall_persist, u[:, 0] < p.stall_probability)
            hit = stalled[sel]
            vel[sel[hit]] *= u[hit, 1:2]
        if drift is not None:
            drift[:, 0] = stalled   # a stall ends where the particle no longer touches
        if p.stall_prior > 0 and len(sel):
            corr = np.zeros(m)    # where no stall can happen, the model and the proposal agree
            corr[sel] = stall_correction(stalled[sel], was[sel], p.stall_probability, p.stall_prior)
            self.log_correction = corr

    def _touching(self, poses: np.ndarray, vel: np.ndarray, dt: float) -> np.ndarray:
        """(M,) bool: the particles whose centre, driven on for dt s at ``vel`` (M, 3) (the
        chord of the arc), would touch the prior map."""
        if self.contact is None:
            return np.zeros(len(poses), bool)
        c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
        end = np.column_stack((poses[:, 0] + (c * vel[:, 0] - s * vel[:, 1]) * dt,
                               poses[:, 1] + (s * vel[:, 0] + c * vel[:, 1]) * dt))
        return self.contact.touching(end)


def stall_correction(stalled: np.ndarray, was: np.ndarray, proposed: float, prior: float) -> np.ndarray:
    """(M,) log weights prior / proposal of the proposals that start a stall, and of those
    that go on moving (``was``: already stalled, for which proposal and model agree).

    A stall starts with probability ``proposed`` but happens with probability ``prior``;
    the stall's fraction of the velocity is uniform in both, so the ratio is constant in each class.
    """
    moving = np.log1p(-prior) - np.log1p(-proposed) if proposed < 1 else 0.0
    return np.where(was, 0.0, np.where(stalled, math.log(prior / proposed), moving))


def sample_velocities(v, n: int, dt: float, rng: np.random.Generator, p: MotionParams,
                      base_radius: float) -> np.ndarray:
    """(n, 3) executed body velocities for command ``v`` (one error per particle per tick)."""
    vx, vy, om = (float(a) for a in v)
    z = rng.standard_normal((n, 6)) * p.noise_scale
    speed = math.hypot(vx, vy)
    scale = 1.0 + p.translation_noise * z[:, 0]
    turn = p.translation_noise * z[:, 1]
    c, s = np.cos(turn), np.sin(turn)
    out = np.empty((n, 3))
    out[:, 0] = scale * (c * vx - s * vy)
    out[:, 1] = scale * (s * vx + c * vy)
    out[:, 2] = om * (1.0 + p.rotation_noise * z[:, 2]) + p.rotation_noise * z[:, 3] * speed / base_radius
    if dt > 0:
        out[:, 0] += p.min_translation_sigma / dt * z[:, 4]
        out[:, 2] += p.min_rotation_sigma / dt * z[:, 5]
    return out


@njit(cache=True, nogil=True, inline="always")
def arc(x, y, th, vx, vy, om, dt):
    """Pose after dt s at constant body velocity (exact arc, as kinematics.integrate_pose)."""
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
    t = th + om * dt
    t = (t + math.pi) % (2.0 * math.pi) - math.pi
    return x + ct * dx - st * dy, y + st * dx + ct * dy, t


@njit(cache=True, nogil=True)
def propagate(poses, vel, dt, taus, slot_poses, out):
    """Move every particle: ``out[j]`` = pose after dt, ``slot_poses[j, s]`` = at taus[s]*dt.

    poses, vel, out: (N, 3); taus: (S,) in [0, 1]; slot_poses: (N, S, 3).
    """
    n = poses.shape[0]
    for j in range(n):
        x, y, th = poses[j, 0], poses[j, 1], poses[j, 2]
        for s in range(taus.shape[0]):
            px, py, pt = arc(x, y, th, vel[j, 0], vel[j, 1], vel[j, 2], taus[s] * dt)
            slot_poses[j, s, 0] = px
            slot_poses[j, s, 1] = py
            slot_poses[j, s, 2] = pt
        px, py, pt = arc(x, y, th, vel[j, 0], vel[j, 1], vel[j, 2], dt)
        out[j, 0] = px
        out[j, 1] = py
        out[j, 2] = pt


def move(poses: np.ndarray, vel: np.ndarray, dt: float, taus: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(new poses (N, 3), slot poses (N, S, 3)) after driving ``vel`` (N, 3) for dt s."""
    poses = np.ascontiguousarray(poses, np.float64)
    taus = np.ascontiguousarray(taus, np.float64)
    out = np.empty_like(poses)
    slots = np.empty((len(poses), len(taus), 3))
    propagate(poses, np.ascontiguousarray(vel, np.float64), float(dt), taus, slots, out)
    return out, slots
