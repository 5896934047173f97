"""Score one particle's readings against a dense map: the inner loop of every DP-SLAM step.

Both map implementations end here with a dense view of the particle's map: the naive
reference passes the particle's own grid; the shared grid passes its root arrays while a
depth-first walk (``walk``) has laid the particle's ancestors' entries over them. Sharing
this one function is what keeps the two bit-identical.

Dense map arguments, all of shape (ny * nx,): ``vd, vh`` float32
observed distance (m) and stops, ``vs`` int32 iteration stamp of the last write (for
fading); ``pd, ph`` float32 prior evidence, never faded.
"""

from __future__ import annotations

from numba import njit

from fastmap_cli.slam.models import observation as ob
from fastmap_cli.slam.models.raytrace import trace_line


@njit(cache=True, nogil=True, inline="always")
def line_stop_sum(n, cells, seg, s_in, vd, vh, vs, pd, ph, fade_pow, fading, now, r, sigma, lead,
                  tweak_d, tweak_h, k_sigma, tau_max):
    """The stop-sum of a traced line of n cells for a reading r (thesis eq. 4.2).

    ``lead`` is :func:`observation.window_lead` for this line: cells whose middle lies
    more than ``lead`` before r only add optical depth (no square root, no exponentials).
    Without ``fading`` the stamps are not read (every age gives the same value then).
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
            tau, p = ob.cell_term(tau, x, s_in[i], d, h, r, sigma, tweak_d, tweak_h, k_sigma)
            psum += p
        if tau > tau_max:
            break
    return psum


@njit(cache=True, nogil=True)
def score_particle(j, vd, vh, vs, pd, ph, fade_pow, now, grid, slot_poses, beams, model,
                   cells, seg, s_in, lp, best_out, inlier_out, share_out):
    """Log likelihood of particle j's readings in the dense map ``(vd, vh, vs)`` over the prior.

    Also writes ``best_out[j, b]`` (the fan line that best explains sonar beam b, 0 for
    lines), ``inlier_out[j, b]`` and, when stops are shared, ``share_out[j, b, :]``.
    ``cells, seg, s_in`` are trace buffers, ``lp`` (>= 64,) scratch for a fan's lines.
    """
    gx0, gy0, res, nx, ny = grid   # flat scalars for the probe loops
    tweak_d = model[ob.M_TWEAK_D]
    tweak_h = model[ob.M_TWEAK_H]
    k_sigma = model[ob.M_K_SIGMA]
    tau_max = model[ob.M_TAU_MAX]
    robust = model[ob.M_ROBUST] > 0.0
    share = model[ob.M_SHARE] > 0.0
    fading = fade_pow.shape[0] > 1 and fade_pow[1] != 1.0
    total = 0.0
    for b in range(beams.shape[0]):
        ox, oy, oyaw = ob.beam_origin(slot_poses, j, beams, b)
        r = beams[b, ob.B_RANGE]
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
            psum = line_stop_sum(n, cells, seg, s_in, vd, vh, vs, pd, ph, fade_pow, fading, now, r, sigma, lead,
                                 tweak_d, tweak_h, k_sigma, tau_max)
            lp[k] = psum
            if psum > best_p:
                best_p = psum
                best_k = k
        best_out[j, b] = best_k
        total += ob.close_reading(lp, n_lines, best_p, beams[b, ob.B_EPS], beams[b, ob.B_UNIFORM], robust,
                                  share, share_out, inlier_out, j, b)
    return total
