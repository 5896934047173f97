"""The DP-SLAM observation model for lines (IR, laser) and fans of lines (sonar).

A cell holds the distance ``d`` (m) that beams travelled through it and the number ``h`` of
beams that stopped in it (both weighted). Its opacity is ``rho = (tweak_d + d) / (tweak_h + h)``
(thesis C.2: ``opacity = (TWEAK_d + d) / (TWEAK_h + h)``), so an unknown cell has
``rho = tweak_d / tweak_h``: the tunable prior for unknown cells. A beam travelling ``x`` m
through the cell stops there with probability ``1 - exp(-x / rho)`` (thesis eq. 4.1).

The likelihood of a reading ``r`` along a line of cells ``i`` is (thesis eq. 4.2)
``sum_i P(stop = i) * N(r; mid_i, sigma_i)`` with ``P(stop = i) = exp(-tau_i) (1 - exp(-x_i/rho_i))``,
``tau_i`` the optical depth before cell i and ``mid_i`` the distance to the middle of cell i's
piece of line; ``sigma_i^2 = sigma^2 + x_i^2 / 12`` spreads the stop over the piece. A
mixture with a uniform outlier density keeps one bad reading from killing a particle, and
(``robust``) a reading is written into the map weighted by its posterior probability of
not being an outlier. A
sonar reading is a fan of lines of which the most probable is taken to hold the object
(thesis 4.4.2): its likelihood is that line's, and only that line gets the stop when the
reading is written into the map (or, with ``share_stops``, every line gets the share of the
stop that its likelihood has among the fan's lines).

Everything here is a pure function, shared by the shared-grid kernels and the naive
reference so that both compute bit-identical numbers.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# Beam table columns (float64 array of shape (B, BEAM_FIELDS)), one row per reading.
B_KIND = 0       # 0 = single line (IR, laser), 1 = sonar fan, 2 = no-return line (free space only)
B_SLOT = 1       # index of the pose slot (time within the motion step) the reading was taken at
B_MX = 2         # sensor mount in the robot frame: x (m)
B_MY = 3         # y (m)
B_YAW = 4        # yaw (rad)
B_RANGE = 5      # measured range r (m)
B_SIGMA = 6      # range noise standard deviation at r (m)
B_HALF = 7       # fan half angle (rad); 0 for lines
B_LINES = 8      # number of lines of the fan (1 for lines)
B_FREE_W = 9     # weight of a free-space traversal (multiplies d)
B_STOP_W = 10    # weight of a stop (added to h; multiplies the stop cell's d)
B_EPS = 11       # outlier mixture weight
B_UNIFORM = 12   # outlier density (1 / max range, 1/m)
BEAM_FIELDS = 13

KIND_LINE = 0
KIND_FAN = 1
KIND_FREE = 2    # a laser beam that saw nothing: free space up to B_RANGE, no stop (DP-SLAM's no-returns)


def beam_rows(n: int, kind=KIND_LINE, slot=0, mount=0.0, rng=0.0, sigma=0.0, half=0.0, lines=1,
              free_w=0.0, stop_w=0.0, eps=0.0, uniform=0.0) -> np.ndarray:
    """A beam table (n, BEAM_FIELDS), float64: one keyword per column (``mount`` fills
    B_MX, B_MY, B_YAW; ``rng`` is the measured range B_RANGE); scalars and arrays broadcast
    to the n rows."""
    rows = np.zeros((n, BEAM_FIELDS))
    rows[:, B_KIND] = kind
    rows[:, B_SLOT] = slot
    rows[:, B_MX:B_YAW + 1] = mount
    rows[:, B_RANGE] = rng
    rows[:, B_SIGMA] = sigma
    rows[:, B_HALF] = half
    rows[:, B_LINES] = lines
    rows[:, B_FREE_W] = free_w
    rows[:, B_STOP_W] = stop_w
    rows[:, B_EPS] = eps
    rows[:, B_UNIFORM] = uniform
    return rows

# Model parameter vector (float64 array of shape (MODEL_FIELDS,)).
M_TWEAK_D = 0    # m
M_TWEAK_H = 1    # stops
M_K_SIGMA = 2    # the likelihood window is r +- k_sigma * sigma_i
M_TAU_MAX = 3    # optical depth beyond which a line is hopeless (its remaining terms are skipped)
M_ROBUST = 4     # > 0: a reading is written with the weight of its inlier posterior
M_SHARE = 5      # > 0: a sonar stop is shared by the fan's lines in proportion to their likelihood
M_PASSES = 6     # readings scored in this many interleaved passes (1: in order; ``scoring.score_particle``)
M_CULL = 7       # > 0: candidates this far (log likelihood) below the best after a pass are culled
M_QUICK_WINDOW = 8  # m: the quick pass scores only this much of each line before its range
M_WALLS_CONTINUE = 9  # 0 off; 1, 2: a never-observed cell at a reading's end stops it as an observed
                      # neighbour (1: any of 8, 2: one with an observed wall cell beyond; ``scoring.wall_neighbour``)
MODEL_FIELDS = 10
WALLS_CONTINUE = ("off", "any", "line")   # ``model.walls_continue``: its codes in M_WALLS_CONTINUE, 0, 1, 2

INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)


def model_vector(tweak_d: float, tweak_h: float, k_sigma: float = 3.0, tau_max: float = 40.0,
                 robust: bool = True, share_stops: bool = False, passes: int = 1, cull: float = 0.0,
                 quick_window: float = 0.175, walls_continue: int = 0) -> np.ndarray:
    m = np.zeros(MODEL_FIELDS, np.float64)
    m[M_WALLS_CONTINUE] = walls_continue
    m[M_PASSES] = passes
    m[M_CULL] = cull
    m[M_QUICK_WINDOW] = quick_window
    m[M_ROBUST] = 1.0 if robust else 0.0
    m[M_SHARE] = 1.0 if share_stops else 0.0
    m[M_TWEAK_D] = tweak_d
    m[M_TWEAK_H] = tweak_h
    m[M_K_SIGMA] = k_sigma
    m[M_TAU_MAX] = tau_max
    return m


def model_from_params(params, laser: bool = False) -> np.ndarray:
    """The model vector of a run's ``params.SlamParams``: ``params.model``'s values, and
    ``params.sonar.share_stops`` unless ``laser`` (a laser log has no fans). A laser log
    with candidates (``laser.candidates`` > 1) scores in ``laser.cull_passes`` passes and
    culls at ``laser.cull`` (tempered, so ``laser.cull / laser.likelihood_power`` in log
    likelihood); the flat filter never culls (its particles carry their weights on). A laser
    log's cell prior is ``laser_cell_prior``."""
    m = params.model
    if laser:
        lp = params.laser
        cands = lp.candidates > 1
        tweak_d, tweak_h = laser_cell_prior(params)
        return model_vector(tweak_d, tweak_h, m.k_sigma, m.tau_max, m.robust_update, False,
                            passes=lp.cull_passes if cands else 1, cull=lp.cull / lp.likelihood_power if cands else 0.0,
                            quick_window=lp.cull_window)
    return model_vector(m.tweak_d, m.tweak_h, m.k_sigma, m.tau_max, m.robust_update, params.sonar.share_stops,
                        walls_continue=WALLS_CONTINUE.index(m.walls_continue))


def laser_cell_prior(params) -> tuple[float, float]:
    """(tweak_d m, tweak_h stops) of a laser log's cells: with ``laser.prior_cells`` > 0,
    DP-SLAM's (lowMap.c L_PRIOR, L_PRIOR_DIST): as if that many cells' length had been seen
    at one stop per ``laser.prior_stop_distance`` m, so an unseen cell stops a beam once in
    8 m and a cell's first stops decide it only gradually; 0: ``model.tweak_d``, ``tweak_h``
    weighted by ``laser.prior_weight``."""
    lp, m = params.laser, params.model
    if lp.prior_cells > 0:
        d = lp.prior_cells * params.resolution
        return d, d / lp.prior_stop_distance
    return m.tweak_d * lp.prior_weight, m.tweak_h * lp.prior_weight


@njit(cache=True, nogil=True, inline="always")
def beam_origin(slot_poses, j, beams, b):
    """World (x, y, yaw) of beam b's sensor for particle j (``slot_poses`` (N, S, 3))."""
    s = int(beams[b, B_SLOT])
    px = slot_poses[j, s, 0]
    py = slot_poses[j, s, 1]
    pt = slot_poses[j, s, 2]
    c = math.cos(pt)
    sn = math.sin(pt)
    mx = beams[b, B_MX]
    my = beams[b, B_MY]
    return px + c * mx - sn * my, py + sn * mx + c * my, pt + beams[b, B_YAW]


@njit(cache=True, inline="always")
def stop_rate(d, h, tweak_d, tweak_h):
    """1 / rho (stops per metre) of a cell with totals d (m) and h (stops)."""
    return (tweak_h + h) / (tweak_d + d)


@njit(cache=True, inline="always")
def fan_angle(yaw, half, n_lines, k):
    """Angle of line k of a fan of ``n_lines`` spread evenly over ``yaw +- half``."""
    if n_lines <= 1:
        return yaw
    return yaw - half + (2.0 * half) * k / (n_lines - 1)


@njit(cache=True, inline="always")
def trace_length(r, sigma, k_sigma, res):
    """How far a line must be traced to score a reading r: past the window, plus one cell."""
    return r + k_sigma * math.sqrt(sigma * sigma + res * res / 12.0) + res


@njit(cache=True, inline="always")
def window_lead(sigma, k_sigma, res):
    """An upper bound of ``k_sigma * sigma_i`` over every piece of a line in cells of ``res`` m.

    A piece is at most a cell's diagonal long (x^2 <= 2 res^2), so a cell whose middle
    lies more than this before r is surely before the window: its step is only the optical
    depth, and the square root of ``sigma_i`` can be skipped (the result is the same).
    """
    return k_sigma * math.sqrt(sigma * sigma + res * res / 6.0) * (1.0 + 1e-9) + 1e-12


@njit(cache=True, inline="always")
def past_window(s_enter, x, r, sigma, k_sigma):
    """True when this cell (and every later one) lies beyond the likelihood window."""
    mid = s_enter + 0.5 * x
    se = math.sqrt(sigma * sigma + x * x / 12.0)
    return mid - k_sigma * se > r


@njit(cache=True, inline="always")
def cell_term(tau, x, s_enter, d, h, r, sigma, tweak_d, tweak_h, k_sigma):
    """One cell's step of the line likelihood.

    Returns ``(tau_after, p)``: the optical depth after the cell and the cell's
    contribution ``P(stop here) * N(r; mid, sigma_eff)`` (0 before the window).
    """
    mid = s_enter + 0.5 * x
    se = math.sqrt(sigma * sigma + x * x / 12.0)
    return cell_term_at(tau, x, mid, se, d, h, r, tweak_d, tweak_h, k_sigma)


@njit(cache=True, inline="always")
def cell_term_at(tau, x, mid, se, d, h, r, tweak_d, tweak_h, k_sigma):
    """``cell_term`` with the stop expected at ``mid`` (m along the line) with spread ``se`` (m)."""
    a = x * stop_rate(d, h, tweak_d, tweak_h)
    if mid + k_sigma * se < r:
        return tau + a, 0.0
    z = (r - mid) / se
    p = math.exp(-tau) * (-math.expm1(-a)) * (INV_SQRT_2PI / se) * math.exp(-0.5 * z * z)
    return tau + a, p


@njit(cache=True, inline="always")
def surface_stop(na, nb, nc, ox, oy, ca, sa, s_enter, x):
    """Where (m along the line) a line from ``(ox, oy)`` heading ``(ca, sa)`` crosses the wall
    ``na * x + nb * y = nc`` (unit normal), kept within its piece ``[s_enter, s_enter + x]``
    of the cell (the middle of the piece when the line runs along the wall)."""
    den = na * ca + nb * sa
    if abs(den) < 1e-9:
        return s_enter + 0.5 * x
    t = (nc - na * ox - nb * oy) / den
    if t < s_enter:
        return s_enter
    if t > s_enter + x:
        return s_enter + x
    return t


@njit(cache=True, inline="always")
def reading_log_likelihood(psum, eps, uniform):
    """log of the outlier mixture for a line (or best fan line) with stop-sum ``psum``."""
    return math.log((1.0 - eps) * psum + eps * uniform)


@njit(cache=True, inline="always")
def close_free(tau, eps, robust, inlier_out, j, b):
    """Finish particle j's no-return reading b whose line has optical depth ``tau``.

    The beam saw nothing: its likelihood is the probability ``exp(-tau)`` that it passed
    every cell of its line, mixed with ``eps``, the chance of a spurious no-return (glass,
    a dark surface). Writes the reading's inlier weight (as ``inlier_weight``, so that a
    no-return through a wall the map is sure of does not wear the wall away) to
    ``inlier_out[j, b]``; returns the log likelihood. A no-return is mixed as a probability
    where a hit is mixed as a density, so the outlier term's ``uniform`` is 1.
    """
    p_pass = math.exp(-tau)
    inlier_out[j, b] = inlier_weight(p_pass, eps, 1.0, robust)
    return reading_log_likelihood(p_pass, eps, 1.0)


@njit(cache=True, inline="always")
def inlier_weight(psum, eps, uniform, robust):
    """Posterior probability that a reading is not an outlier (1 when not robust), float32.

    Writing a reading with this weight keeps outliers (random readings, multipath) from
    punching free space through objects the map already holds.
    """
    if not robust:
        return np.float32(1.0)
    a = (1.0 - eps) * psum
    return np.float32(a / (a + eps * uniform))


@njit(cache=True, inline="always")
def close_reading(lp, n_lines, best_p, eps, uniform, robust, share, share_out, inlier_out, j, b):
    """Finish particle j's reading b once its fan lines are scored.

    ``lp`` (>= n_lines,) holds each line's stop-sum and ``best_p`` the largest. Writes the
    reading's inlier weight to ``inlier_out[j, b]`` and, when stops are shared across the fan,
    each line's share to ``share_out[j, b, :]``. Returns the reading's log likelihood.
    """
    inlier_out[j, b] = inlier_weight(best_p, eps, uniform, robust)
    if share and n_lines > 1:
        tot = 0.0
        for k in range(n_lines):
            tot += lp[k]
        for k in range(n_lines):
            share_out[j, b, k] = np.float32(lp[k] / tot) if tot > 0.0 else np.float32(1.0 / n_lines)
    return reading_log_likelihood(best_p, eps, uniform)


@njit(cache=True, inline="always")
def update_deltas(x, is_stop, free_w, stop_w):
    """(dd, dh) to add to a cell a line travelled x m through; the stop cell gets a stop."""
    if is_stop:
        return x * stop_w, stop_w
    return x * free_w, 0.0


@njit(cache=True, inline="always")
def accumulate(old, delta):
    """float32 cell value plus a float64 increment, rounded to float32 (one rounding)."""
    return np.float32(np.float64(old) + delta)


@njit(cache=True, inline="always")
def add_update(od, oh, age, dd, dh, fade_pow):
    """A cell's stored float32 ``(d, h)`` after ``age`` iterations of fading, plus the
    increments ``dd`` (m) and ``dh`` (stops): the one write rule of both map implementations."""
    return accumulate(faded(od, age, fade_pow), dd), accumulate(faded(oh, age, fade_pow), dh)


@njit(cache=True, inline="always")
def faded(value, age, fade_pow):
    """A stored float32 value after ``age`` iterations of fading (fade_pow[k] = f**k)."""
    if age <= 0:
        return value
    k = age if age < fade_pow.shape[0] else fade_pow.shape[0] - 1
    return np.float32(np.float64(value) * fade_pow[k])


def fade_table(factor: float, n: int = 4096) -> np.ndarray:
    """fade_pow[k] = factor**k (float64); factor 1 disables fading."""
    return np.power(float(factor), np.arange(n, dtype=np.float64))


@njit(cache=True, inline="always")
def line_reaches(s_enter_last, x_last, r):
    """True when the traced line reached its end r (was not cut by the grid's edge)."""
    return s_enter_last + x_last >= r - 1e-9


def line_likelihood(cells_d, cells_h, seg, s_enter, r, sigma, model) -> float:
    """Python helper: the stop-sum of one line given per-cell totals (for tests)."""
    tau = 0.0
    psum = 0.0
    td, th, k = model[M_TWEAK_D], model[M_TWEAK_H], model[M_K_SIGMA]
    for i in range(len(seg)):
        x = float(seg[i])
        if x <= 0.0:
            continue
        if past_window(float(s_enter[i]), x, r, sigma, k):
            break
        tau, p = cell_term(tau, x, float(s_enter[i]), float(cells_d[i]), float(cells_h[i]), r, sigma, td, th, k)
        psum += p
        if tau > model[M_TAU_MAX]:
            break
    return psum


@njit(cache=True, inline="always")
def cell_totals(pd, ph, od, oh, age, fade_pow):
    """(d, h) of a cell as float64: prior evidence plus the (faded) observed values."""
    return (np.float64(pd) + np.float64(faded(od, age, fade_pow)),
            np.float64(ph) + np.float64(faded(oh, age, fade_pow)))
