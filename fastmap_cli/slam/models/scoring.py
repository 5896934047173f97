"""Score one particle's readings against a dense map: the inner loop of every DP-SLAM step.

Both map implementations end here with a dense view of the particle's map: the naive
reference passes the particle's own grid; the shared grid passes its root arrays while a
depth-first walk (``walk``) has laid the particle's ancestors' entries over them. Sharing
this one function is what keeps the two bit-identical.

Dense map arguments, all of shape (ny * nx,): ``vd, vh`` float32
observed distance (m) and stops, ``vs`` int32 iteration stamp of the last write (for
fading); ``pd, ph`` float32 prior evidence, never faded; ``ps`` float64 (ny * nx, 3) the
prior walls' lines per cell (NaN: none), or (1, 3) when the prior's surfaces are not used.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from fastmap_cli.slam.models import observation as ob
from fastmap_cli.slam.models.raytrace import trace_line


@njit(cache=True, nogil=True, inline="always")
def line_stop_sum(n, cells, seg, s_in, vd, vh, vs, pd, ph, ps, surf, ox, oy, ca, sa, fade_pow, fading, now, r,
                  sigma, lead, tweak_d, tweak_h, k_sigma, tau_max, nx, wall_nb):
    """The stop-sum of a traced line of n cells for a reading r (thesis eq. 4.2).

    ``lead`` is :func:`observation.window_lead` for this line: cells whose middle lies
    more than ``lead`` before r only add optical depth (no square root, no exponentials).
    Without ``fading`` the stamps are not read (every age gives the same value then).
    With ``surf``, a cell that holds a prior wall (``ps[c]`` = its line ``(na, nb, nc)``,
    not NaN) expects the stop where the line (from ``(ox, oy)`` heading ``(ca, sa)``)
    crosses that wall (``observation.surface_stop``), spread by the sensor's sigma alone
    (not by the length of the line's piece of the cell). With ``wall_nb`` (1, 2: the code of
    ``model.walls_continue``) a never-observed cell in the window is scored as an observed
    neighbour (``wall_neighbour``; ``nx``: the grid's width in cells).
    """
    tau = 0.0
    psum = 0.0
    for i in range(n):
        x = seg[i]
        if x <= 0.0:
            continue
        c = cells[i]
        age = now - vs[c] if fading else 0
        d, h = ob.cell_totals(pd[c], ph[c], vd[c], vh[c], age, fade_pow)
        if s_in[i] + 0.5 * x + lead < r:
            tau += x * ob.stop_rate(d, h, tweak_d, tweak_h)
        else:
            if ob.past_window(s_in[i], x, r, sigma, k_sigma):
                break
            if wall_nb > 0 and d == 0.0 and h == 0.0:
                d, h = wall_neighbour(c, nx, vd, vh, vs, pd, ph, fade_pow, fading, now, tweak_d, tweak_h, wall_nb)
            if surf and ps[c, 0] == ps[c, 0]:
                mid = ob.surface_stop(ps[c, 0], ps[c, 1], ps[c, 2], ox, oy, ca, sa, s_in[i], x)
                tau, p = ob.cell_term_at(tau, x, mid, sigma, d, h, r, tweak_d, tweak_h, k_sigma)
            else:
                tau, p = ob.cell_term(tau, x, s_in[i], d, h, r, sigma, tweak_d, tweak_h, k_sigma)
            psum += p
        if tau > tau_max:
            break
    return psum


@njit(cache=True, nogil=True, inline="always")
def wall_neighbour(c, nx, vd, vh, vs, pd, ph, fade_pow, fading, now, tweak_d, tweak_h, mode):
    """(d, h) to score the never-observed cell c where a reading ends with (``model.walls_continue``):
    those of its most opaque observed neighbour of the 8 (``mode`` 1), or only of one whose cell
    beyond, in the same direction, stops more too (``mode`` 2: the wall goes on in a line), when
    that neighbour stops more than an unseen cell; else (0, 0), the unseen cell's own.

    Why: a sparse sensor's next reading, the robot a cell further on, ends on wall it has not
    mapped, in a cell 4-7x less likely to stop it than the mapped cell its last reading ended in;
    so the readings are likelier with the particle turned or held back onto what it has mapped
    than where it is (long loop without a prior, the map written along the true path: the true
    heading is a minimum of the readings' likelihood, ~100 below peaks 50-60 mrad either side).
    ``nx``: the grid's width; ``vd`` etc. the dense map of ``line_stop_sum``.
    """
    n_cells = vd.shape[0]
    ix = c % nx
    unseen = ob.stop_rate(0.0, 0.0, tweak_d, tweak_h)
    best, best_d, best_h = unseen, 0.0, 0.0
    reach = 2 if mode == 2 else 1
    for dy in (-nx, 0, nx):
        for dx in (-1, 0, 1):
            if (dx == 0 and dy == 0) or (dx < 0 and ix < reach) or (dx > 0 and ix >= nx - reach):
                continue
            q = c + dy + dx
            q2 = q + dy + dx
            if q < 0 or q >= n_cells or (mode == 2 and (q2 < 0 or q2 >= n_cells)):
                continue
            d, h = ob.cell_totals(pd[q], ph[q], vd[q], vh[q], now - vs[q] if fading else 0, fade_pow)
            rate = ob.stop_rate(d, h, tweak_d, tweak_h)
            if rate <= best:
                continue
            if mode == 2:
                d2, h2 = ob.cell_totals(pd[q2], ph[q2], vd[q2], vh[q2], now - vs[q2] if fading else 0, fade_pow)
                if ob.stop_rate(d2, h2, tweak_d, tweak_h) <= best:
                    continue
            best, best_d, best_h = rate, d, h
    return best_d, best_h


@njit(cache=True, nogil=True, inline="always")
def line_depth(n, cells, seg, vd, vh, vs, pd, ph, fade_pow, fading, now, tweak_d, tweak_h, tau_max):
    """Optical depth of a traced line of n cells (a no-return beam's whole line); stops adding
    past ``tau_max`` (the line is hopeless then)."""
    tau = 0.0
    for i in range(n):
        x = seg[i]
        if x <= 0.0:
            continue
        c = cells[i]
        age = now - vs[c] if fading else 0
        d, h = ob.cell_totals(pd[c], ph[c], vd[c], vh[c], age, fade_pow)
        tau += x * ob.stop_rate(d, h, tweak_d, tweak_h)
        if tau > tau_max:
            break
    return tau


# Candidate culling (DP-SLAM's passes, ``low.c``): the running best score of every pass over
# the candidates of one evaluate call, in ``bests`` (float64 (2 * MAX_PASSES,): quick passes,
# then full passes), which the caller starts at -inf for each call (``new_bests``).
MAX_PASSES = 12
CULLED = -1.0e7          # a culled candidate's log likelihood: CULLED + its partial score, scaled to all readings


@njit(cache=True, nogil=True)
def quick_stage(j, vd, vh, vs, pd, ph, ps, fade_pow, fading, now, grid, slot_poses, beams, model, cells, seg,
                s_in, bests, passes, cull):
    """DP-SLAM's quick passes over candidate j: each reading scored only over the last
    ``model[M_QUICK_WINDOW]`` m before its range (and the likelihood window past it), with
    no optical depth from before, in ``passes`` interleaved passes. Returns (culled, value):
    culled after a pass more than ``cull`` below the best quick score so far at that pass
    (``bests[p]``, updated), value = ``CULLED`` + the partial score scaled to all
    readings. Nothing is written but the bests.
    """
    gx0, gy0, res, nx, ny = grid
    tweak_d = model[ob.M_TWEAK_D]
    tweak_h = model[ob.M_TWEAK_H]
    k_sigma = model[ob.M_K_SIGMA]
    tau_max = model[ob.M_TAU_MAX]
    window = model[ob.M_QUICK_WINDOW]
    wall_nb = int(model[ob.M_WALLS_CONTINUE])
    surf = ps.shape[0] > 1
    n_beams = beams.shape[0]
    quick = 0.0
    done = 0
    for p in range(passes):
        for b in range(p, n_beams, passes):
            if int(beams[b, ob.B_KIND]) == ob.KIND_FREE:
                continue          # DP-SLAM's quick score ignores no-returns too
            ox, oy, oyaw = ob.beam_origin(slot_poses, j, beams, b)
            r = beams[b, ob.B_RANGE]
            sigma = beams[b, ob.B_SIGMA]
            n_lines = int(beams[b, ob.B_LINES])
            skip = r - window if r > window else 0.0
            rr = r - skip
            length = ob.trace_length(rr, sigma, k_sigma, res)
            lead = ob.window_lead(sigma, k_sigma, res)
            best_p = -1.0
            for k in range(n_lines):
                ang = ob.fan_angle(oyaw, beams[b, ob.B_HALF], n_lines, k)
                ca = math.cos(ang)
                sa = math.sin(ang)
                sx = ox + skip * ca
                sy = oy + skip * sa
                n = trace_line(sx, sy, ang, length, gx0, gy0, res, nx, ny, cells, seg, s_in)
                psum = line_stop_sum(n, cells, seg, s_in, vd, vh, vs, pd, ph, ps, surf, sx, sy, ca, sa, fade_pow,
                                     fading, now, rr, sigma, lead, tweak_d, tweak_h, k_sigma, tau_max, nx, wall_nb)
                if psum > best_p:
                    best_p = psum
            quick += ob.reading_log_likelihood(best_p, beams[b, ob.B_EPS], beams[b, ob.B_UNIFORM])
            done += 1
        if quick < bests[p] - cull:
            return True, CULLED + quick * n_beams / max(done, 1)
        if quick > bests[p]:
            bests[p] = quick
    return False, 0.0


@njit(cache=True, nogil=True)
def new_bests():
    """The culling's running bests for one evaluate call: float64 (2 * MAX_PASSES,), all -inf."""
    return np.full(2 * MAX_PASSES, -np.inf)


@njit(cache=True, nogil=True)
def score_particle(j, vd, vh, vs, pd, ph, ps, fade_pow, now, grid, slot_poses, beams, model,
                   cells, seg, s_in, lp, bests, best_out, inlier_out, share_out):
    """Log likelihood of particle j's readings in the dense map ``(vd, vh, vs)`` over the prior.

    Also writes ``best_out[j, b]`` (the fan line that best explains sonar beam b, 0 for
    lines), ``inlier_out[j, b]`` and, when stops are shared, ``share_out[j, b, :]``.
    ``cells, seg, s_in`` are trace buffers, ``lp`` (>= 64,) scratch for a fan's lines,
    ``bests`` the culling's running bests over this call's candidates (``new_bests``).

    The readings are summed in ``model[M_PASSES]`` P interleaved passes (b = p, p + P, ...;
    P = 1: in order). With ``model[M_CULL]`` C > 0 the candidates scored in this call are
    culled as in DP-SLAM: P quick passes (``quick_stage``; none when
    ``model[M_QUICK_WINDOW]`` is 0), then the P full passes; after each pass a candidate
    more than C (log likelihood) below the best candidate scored so far at that pass stops
    and gets ``CULLED`` plus its partial score scaled to all readings (culled candidates
    keep their order, far below every survivor); its best / inlier rows are then only
    partly written.
    """
    gx0, gy0, res, nx, ny = grid   # flat scalars for the probe loops
    tweak_d = model[ob.M_TWEAK_D]
    tweak_h = model[ob.M_TWEAK_H]
    k_sigma = model[ob.M_K_SIGMA]
    tau_max = model[ob.M_TAU_MAX]
    robust = model[ob.M_ROBUST] > 0.0
    share = model[ob.M_SHARE] > 0.0
    wall_nb = int(model[ob.M_WALLS_CONTINUE])
    fading = fade_pow.shape[0] > 1 and fade_pow[1] != 1.0
    surf = ps.shape[0] > 1
    ca = 1.0
    sa = 0.0
    n_beams = beams.shape[0]
    passes = min(max(int(model[ob.M_PASSES]), 1), MAX_PASSES)
    cull = model[ob.M_CULL]
    culling = cull > 0.0 and n_beams > 0
    if culling and model[ob.M_QUICK_WINDOW] > 0.0:
        culled, value = quick_stage(j, vd, vh, vs, pd, ph, ps, fade_pow, fading, now, grid, slot_poses, beams,
                                    model, cells, seg, s_in, bests, passes, cull)
        if culled:
            return value
    total = 0.0
    done = 0
    last_slot = -1
    c = 1.0
    sn = 0.0
    for p in range(passes):
        for b in range(p, n_beams, passes):
            # observation.beam_origin, the heading's cos and sin once per slot
            slot = int(beams[b, ob.B_SLOT])
            pt = slot_poses[j, slot, 2]
            if slot != last_slot:
                last_slot = slot
                c = math.cos(pt)
                sn = math.sin(pt)
            mx = beams[b, ob.B_MX]
            my = beams[b, ob.B_MY]
            ox = slot_poses[j, slot, 0] + c * mx - sn * my
            oy = slot_poses[j, slot, 1] + sn * mx + c * my
            oyaw = pt + beams[b, ob.B_YAW]
            r = beams[b, ob.B_RANGE]
            if int(beams[b, ob.B_KIND]) == ob.KIND_FREE:
                n = trace_line(ox, oy, oyaw, r, gx0, gy0, res, nx, ny, cells, seg, s_in)
                tau = line_depth(n, cells, seg, vd, vh, vs, pd, ph, fade_pow, fading, now, tweak_d, tweak_h, tau_max)
                best_out[j, b] = 0
                total += ob.close_free(tau, beams[b, ob.B_EPS], robust, inlier_out, j, b)
                done += 1
                continue
            sigma = beams[b, ob.B_SIGMA]
            n_lines = int(beams[b, ob.B_LINES])
            half = beams[b, ob.B_HALF]
            length = ob.trace_length(r, sigma, k_sigma, res)
            lead = ob.window_lead(sigma, k_sigma, res)
            best_p = -1.0
            best_k = 0
            for k in range(n_lines):
                ang = ob.fan_angle(oyaw, half, n_lines, k)
                n = trace_line(ox, oy, ang, length, gx0, gy0, res, nx, ny, cells, seg, s_in)
                if surf:
                    ca = math.cos(ang)
                    sa = math.sin(ang)
                psum = line_stop_sum(n, cells, seg, s_in, vd, vh, vs, pd, ph, ps, surf, ox, oy, ca, sa, fade_pow,
                                     fading, now, r, sigma, lead, tweak_d, tweak_h, k_sigma, tau_max, nx, wall_nb)
                lp[k] = psum
                if psum > best_p:
                    best_p = psum
                    best_k = k
            best_out[j, b] = best_k
            total += ob.close_reading(lp, n_lines, best_p, beams[b, ob.B_EPS], beams[b, ob.B_UNIFORM], robust,
                                      share, share_out, inlier_out, j, b)
            done += 1
        if culling:
            if total < bests[passes + p] - cull:
                return CULLED + total * n_beams / max(done, 1)
            if total > bests[passes + p]:
                bests[passes + p] = total
    return total
