"""Numba kernel that advances the simulated world: motion substeps and the sonar board's firings.

State arrays (all float64 unless noted), owned by :class:`fastmap_cli.devices.sim.robot.SimulatedRobot`:

- ``clock`` (4,): ``[t, collisions, pinned_s, first_collision_t]``: the time, the motion
  substeps refused by a collision, the simulated seconds they cover (the robot pinned against
  an object) and the time of the first one (-1: none); ``pose`` (3,) true pose; ``vel`` (3,)
  executed velocity;
- ``hist``: pose history (see poses.py);
- ``board`` (3,): ``[next_fire_t, next_sonar, last_fire_t]`` (last_fire_t < 0: none yet);
- ``cur`` (n, 2) / ``pend`` (n, 3): per sonar the latest visible reading ``[ticks, fire_t]`` and
  the one in flight ``[ticks, fire_t, done_t]`` (done_t = inf when none).
"""

from __future__ import annotations

import math

from numba import njit

from fastmap_cli.devices.sim import params as P
from fastmap_cli.devices.sim.motion import step
from fastmap_cli.devices.sim.poses import push
from fastmap_cli.devices.sim.sonar_model import fire


@njit(cache=True)
def _deliver(cur, pend, t):
    for i in range(cur.shape[0]):
        if pend[i, 2] <= t + 1e-12:
            cur[i, 0] = pend[i, 0]
            cur[i, 1] = pend[i, 1]
            pend[i, 2] = math.inf


@njit(cache=True)
def _fire_next(pose, board, cur, pend, us_mounts, segs, groups, mats, mtab, us_p, us_rng):
    t = board[0]
    i = int(board[1])
    c = math.cos(pose[2])
    s = math.sin(pose[2])
    mx = us_mounts[i, 0]
    my = us_mounts[i, 1]
    sx = pose[0] + c * mx - s * my
    sy = pose[1] + s * mx + c * my
    since = t - board[2] if board[2] >= 0.0 else math.inf
    ticks, t_echo = fire(sx, sy, pose[2] + us_mounts[i, 2], segs, groups, mats, mtab, us_p, us_rng, since)
    done = t + (t_echo if ticks > 0 else us_p[P.US_TIMEOUT])
    pend[i, 0] = ticks
    pend[i, 1] = t
    pend[i, 2] = done
    board[2] = t
    if ticks > 0:
        board[0] = t + max(us_p[P.US_SLOT], t_echo)
    else:
        board[0] = t + us_p[P.US_TIMEOUT] + us_p[P.US_RESET]
    board[1] = (i + 1) % us_mounts.shape[0]


@njit(cache=True)
def advance(t_end, clock, pose, vel, hist, board, cur, pend, us_mounts, segs, groups, mats, mtab, mo_p, us_p, us_rng):
    """Advance the world from ``clock[0]`` to ``t_end`` (s)."""
    t = clock[0]
    sub = mo_p[P.MO_SUBSTEP]
    while t < t_end - 1e-12:
        t_next = min(t_end, t + sub)
        if us_mounts.shape[0] > 0 and board[0] <= t_next:
            t_next = max(board[0], t)
        dt = t_next - t
        if dt > 0.0:
            moving = vel[0] != 0.0 or vel[1] != 0.0 or vel[2] != 0.0
            if moving and step(pose, vel, dt, segs, mo_p):
                if clock[1] == 0.0:
                    clock[3] = t
                clock[1] += 1.0
                clock[2] += dt
            t = t_next
            push(hist, t, pose[0], pose[1], pose[2])
        _deliver(cur, pend, t)
        if us_mounts.shape[0] > 0 and board[0] <= t + 1e-12:
            _fire_next(pose, board, cur, pend, us_mounts, segs, groups, mats, mtab, us_p, us_rng)
    clock[0] = max(t, t_end)
    _deliver(cur, pend, clock[0])
