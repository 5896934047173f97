"""Differential-drive motion from odometry (Thrun, Burgard, Fox: sample_motion_model_odometry).

The motion between consecutive odometry poses is expressed in the previous pose's frame as
``(rot1, trans, rot2)``: turn by rot1 towards the new position, drive trans metres, turn by
rot2 to the new heading. Every particle draws its own noisy (rot1, trans, rot2), with
standard deviations proportional to the motion (``params.OdometryParams``), and applies it
to its own pose. Vectorised numpy over particles (no loop); zero noise reproduces the
odometry exactly (up to rounding).

``OdometryMotion`` moves the particles of laser logs (``filters.particle.ParticleFilter``
with odometry deltas instead of velocities).
"""

from __future__ import annotations

import numpy as np

from fastmap_cli.kinematics import wrap_angle
from fastmap_cli.slam.params import OdometryParams

SPIN_DISTANCE = 0.01   # m: a step that moves less than this ...
SPIN_TURN = 0.02       # rad: ... and turns more than this is a turn on the spot (``spin_*`` floors)


def odometry_delta(prev, cur) -> np.ndarray:
    """(rot1, trans, rot2) (rad, m, rad) taking pose prev (3,) to cur (3,).

    A pure rotation (trans below 1e-9 m) has rot1 = 0 and rot2 = the whole turn.
    """
    dx, dy = float(cur[0] - prev[0]), float(cur[1] - prev[1])
    trans = float(np.hypot(dx, dy))
    rot1 = float(wrap_angle(np.arctan2(dy, dx) - prev[2])) if trans > 1e-9 else 0.0
    rot2 = float(wrap_angle(cur[2] - prev[2] - rot1))
    return np.array([rot1, trans, rot2])


def odometry_deltas(poses: np.ndarray) -> np.ndarray:
    """(K, 3) deltas: row 0 is zero (the first scan is at the start), row k from pose k-1 to k."""
    poses = np.asarray(poses, np.float64)
    out = np.zeros((len(poses), 3))
    for k in range(1, len(poses)):
        out[k] = odometry_delta(poses[k - 1], poses[k])
    return out


def apply_delta(poses: np.ndarray, rot1, trans, rot2) -> np.ndarray:
    """(N, 3) poses after (rot1, trans, rot2); scalars or (N,) arrays."""
    poses = np.asarray(poses, np.float64)
    h = poses[:, 2] + rot1
    out = np.empty_like(poses)
    out[:, 0] = poses[:, 0] + trans * np.cos(h)
    out[:, 1] = poses[:, 1] + trans * np.sin(h)
    out[:, 2] = wrap_angle(h + rot2)
    return out


def noise_sigmas(delta, p: OdometryParams) -> tuple[float, float, float]:
    """Standard deviations (rad, m, rad) of rot1, trans, rot2 for the odometry delta."""
    rot1, trans, rot2 = (abs(float(v)) for v in delta)
    s1 = p.rot_per_rot * rot1 + p.rot_per_trans * trans + p.min_rotation_sigma
    st = p.trans_per_trans * trans + p.trans_per_rot * (rot1 + rot2) + p.min_translation_sigma
    s2 = p.rot_per_rot * rot2 + p.rot_per_trans * trans + p.min_rotation_sigma
    return s1, st, s2


def sample_motion(poses: np.ndarray, delta, rng: np.random.Generator, p: OdometryParams) -> np.ndarray:
    """(N, 3) poses moved by the odometry delta with one noise draw per particle.

    Draws exactly 3 N standard normals from rng (so runs are reproducible); a zero-noise
    parameter set moves every particle by the delta itself.
    """
    poses = np.asarray(poses, np.float64)
    n = len(poses)
    s1, st, s2 = noise_sigmas(delta, p)
    z = rng.standard_normal((n, 3))
    return apply_delta(poses, delta[0] + s1 * z[:, 0], delta[1] + st * z[:, 1], delta[2] + s2 * z[:, 2])


def sample_cdt(poses: np.ndarray, delta, rng: np.random.Generator, p: OdometryParams,
               drift: np.ndarray | None = None) -> np.ndarray:
    """(N, 3) poses moved by DP-SLAM's C/D/T model (Eliazar & Parr, ``low.c``) for a delta.

    The odometry's distance ``d`` (m, signed along the heading) and turn ``t`` (rad) give the
    expected motion along the average heading ``D = cdt_d_per_d d + cdt_d_per_t t``, across it
    ``C = cdt_c_per_d d + cdt_c_per_t t`` and the turn ``T = cdt_t_per_d d + cdt_t_per_t t``:
    systematic drift terms (a robot whose odometry over-reports turns has ``cdt_t_per_t < 1``).
    Each is drawn with standard deviation ``|d| s_d + |t| s_t`` (floored); the position moves
    along the mean of the old and new heading. ``drift`` (N, 2), when given, scales each
    particle's d and t: its own calibration (``OdometryMotion.initial_drift``). Draws exactly
    3 N standard normals.
    """
    poses = np.asarray(poses, np.float64)
    n = len(poses)
    rot1, trans, rot2 = (float(v) for v in delta)
    d = trans * (1.0 if abs(rot1) <= np.pi / 2 else -1.0)
    t = float(wrap_angle(rot1 + rot2))
    ad, at = abs(d), abs(t)
    if drift is not None:
        d = d * drift[:, 0]
        t = t * drift[:, 1]
    z = rng.standard_normal((n, 3))
    floor_xy, floor_t = p.min_translation_sigma, p.min_rotation_sigma
    t_per_t = p.cdt_t_per_t
    if ad < SPIN_DISTANCE and at > SPIN_TURN:
        floor_xy, floor_t = max(floor_xy, p.spin_translation_sigma), max(floor_t, p.spin_rotation_sigma)
        if p.spin_t_per_t > 0:
            t_per_t = p.spin_t_per_t
    sc = np.maximum(p.cdt_c_sigma_d * ad + p.cdt_c_sigma_t * at, floor_xy)
    sd = np.maximum(p.cdt_d_sigma_d * ad + p.cdt_d_sigma_t * at, floor_xy)
    st = np.maximum(p.cdt_t_sigma_d * ad + p.cdt_t_sigma_t * at, floor_t)
    c = p.cdt_c_per_d * d + p.cdt_c_per_t * t + sc * z[:, 0]
    dd = p.cdt_d_per_d * d + p.cdt_d_per_t * t + sd * z[:, 1]
    tt = p.cdt_t_per_d * d + t_per_t * t + st * z[:, 2]
    h0 = poses[:, 2]
    h1 = h0 + tt
    mid = 0.5 * (h0 + h1)
    out = np.empty_like(poses)
    out[:, 0] = poses[:, 0] + dd * np.cos(mid) - c * np.sin(mid)
    out[:, 1] = poses[:, 1] + dd * np.sin(mid) + c * np.cos(mid)
    out[:, 2] = wrap_angle(h1)
    return out


class OdometryMotion:
    """Motion from odometry deltas for ``filter.ParticleFilter`` (laser logs).

    An iteration's ``motion`` is the odometry delta (rot1, trans, rot2); readings are taken
    at the end pose (one slot). ``params.model`` picks the rot-trans-rot model ("rtr") or
    DP-SLAM's C/D/T model with drift terms ("cdt").
    """

    def __init__(self, params: OdometryParams):
        self.params = params

    def initial_drift(self, n: int, rng: np.random.Generator) -> np.ndarray | None:
        """(n, 2) per-particle scales of the odometry's distance and turn, or None when off.

        Each particle carries its own calibration, drawn once around 1 with standard
        deviations ``drift_distance_sigma`` and ``drift_turn_sigma``; resampling keeps the
        calibrations that explain the scans (DP-SLAM's per-particle drift terms).
        """
        p = self.params
        if p.model != "cdt" or (p.drift_distance_sigma <= 0 and p.drift_turn_sigma <= 0):
            return None
        z = rng.standard_normal((n, 2))
        return 1.0 + z * np.array([p.drift_distance_sigma, p.drift_turn_sigma])

    def sample(self, poses: np.ndarray, it, rng: np.random.Generator,
               drift: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        if self.params.model == "cdt":
            new = sample_cdt(poses, it.motion, rng, self.params, drift)
        else:
            new = sample_motion(poses, it.motion, rng, self.params)
        return new, new[:, None, :]
