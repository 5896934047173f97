"""Numba kernels of the Sharp GP2D12 infrared model (thesis 2.2; parameters in params.SimIrParams).

Distances in metres, ADC in 10-bit steps (0..1023). ``p`` is the packed parameter array
(:func:`fastmap_cli.devices.sim.params.pack_ir`); ``mtab`` the per-material table
``[ir_max_range, specular, ir_specular_max_incidence, sonar_specular_max_incidence]`` (M, 4).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from fastmap_cli.devices.sim import params as P
from fastmap_cli.devices.sim.geometry import incidence_cos, ray_cast_groups
from fastmap_cli.devices.sim.poses import pose_at
from fastmap_cli.devices.sim.rng import normal


@njit(cache=True)
def fit_adc(d, p):
    """ADC of the thesis fit's inverse: adc = b + a / d_mm."""
    return p[P.IR_FIT_B] + p[P.IR_FIT_A] / (d * 1000.0)


@njit(cache=True)
def adc_from_distance(d, p):
    """Noise-free sensor output (unrounded ADC) for an object at ``d`` m."""
    if p[P.IR_FOLDBACK] > 0.0 and d < p[P.IR_FOLDBACK_DIST]:
        peak = fit_adc(p[P.IR_FOLDBACK_DIST], p)
        floor = p[P.IR_FOLDBACK_FLOOR]
        return peak * (floor + (1.0 - floor) * max(d, 0.0) / p[P.IR_FOLDBACK_DIST])
    if d < 1e-3:
        d = 1e-3
    a = fit_adc(d, p)
    d0 = p[P.IR_FALLOFF_START]
    if p[P.IR_FALLOFF] > 0.0 and d > d0:
        a0 = fit_adc(d0, p)
        # The curve flattens: its drop below a0 shrinks by falloff_strength per 0.4 m.
        shrink = 1.0 - p[P.IR_FALLOFF_STRENGTH] * (d - d0) / 0.4
        if shrink < 0.0:
            shrink = 0.0
        a = a0 + (a - a0) * shrink
    return a


@njit(cache=True)
def distance_sigma(d, p):
    """Standard deviation (m) of the distance noise at ``d`` m."""
    s = p[P.IR_SIGMA40] * (d / 0.4) ** p[P.IR_NOISE_EXP]
    far = p[P.IR_FAR_START]
    if d > far:
        s = p[P.IR_SIGMA40] * (far / 0.4) ** p[P.IR_NOISE_EXP] * (d / far) ** p[P.IR_FAR_EXP]
    return s


@njit(cache=True)
def beam_distance(x, y, th, segs, groups, mats, mtab, p):
    """Distance (m) the sensor at ``(x, y)`` facing ``th`` detects, ``inf`` for nothing.

    The beam is a fan of ``beam_rays`` rays over ``beam_width``; the nearest visible hit
    counts. A hit is invisible beyond its material's ``ir_max_range`` (black) or, on a
    specular material, beyond ``ir_specular_max_incidence``.
    """
    n = int(p[P.IR_BEAM_RAYS])
    width = p[P.IR_BEAM_WIDTH]
    max_d = p[P.IR_MAX_DETECT]
    best = math.inf
    for j in range(n):
        a = th
        if n > 1:
            a = th + (j / (n - 1) - 0.5) * width
        dx = math.cos(a)
        dy = math.sin(a)
        s, k = ray_cast_groups(x, y, dx, dy, segs, groups, max_d, -1)
        if k < 0 or s >= best:
            continue
        m = mats[k]
        if p[P.IR_BLACK] > 0.0 and s > mtab[m, 0]:
            continue
        if p[P.IR_SPECULAR] > 0.0 and mtab[m, 1] > 0.0:
            if incidence_cos(dx, dy, segs, k) < math.cos(mtab[m, 2]):
                continue
        best = s
    return best


@njit(cache=True)
def refresh_output(x, y, th, segs, groups, mats, mtab, p, rng):
    """The sensor's output (unrounded ADC) for one 25 Hz refresh, distance noise included."""
    d = beam_distance(x, y, th, segs, groups, mats, mtab, p)
    if d == math.inf:
        return p[P.IR_NO_DET_ADC]
    if p[P.IR_NOISE] > 0.0:
        d = d + distance_sigma(d, p) * normal(rng)
        if d < 0.0:
            d = 0.0
    return adc_from_distance(d, p)


@njit(cache=True)
def _median(a):
    """Median of a small array (sorted in place; odd lengths give a sample value)."""
    for i in range(1, a.shape[0]):
        v = a[i]
        j = i - 1
        while j >= 0 and a[j] > v:
            a[j + 1] = a[j]
            j -= 1
        a[j + 1] = v
    n = a.shape[0]
    if n % 2 == 1:
        return a[n // 2]
    return 0.5 * (a[n // 2 - 1] + a[n // 2])


@njit(cache=True)
def _sensor_pose(hist, t, mount):
    x, y, th = pose_at(hist, t)
    c = math.cos(th)
    s = math.sin(th)
    return x + c * mount[0] - s * mount[1], y + s * mount[0] + c * mount[1], th + mount[2]


@njit(cache=True)
def read_all(t, hist, mounts, phases, segs, groups, mats, mtab, p, rng, out):
    """Fill ``out`` (n_ir,) int64 with what the board returns at time ``t``.

    With ``refresh``: the median of the last ``median_of`` board samples (polled every
    ``poll_period``), each sample showing the sensor output of the 25 Hz refresh it fell in
    (sensor i refreshes at ``phases[i] + k * refresh_period``, from the pose at that time)
    plus electric noise. Without: one sample from the pose at ``t``.
    """
    n_med = int(p[P.IR_MEDIAN_OF])
    poll = p[P.IR_POLL_PERIOD]
    period = p[P.IR_REFRESH_PERIOD]
    samples = np.empty(n_med)
    for i in range(mounts.shape[0]):
        if p[P.IR_REFRESH] <= 0.0:
            x, y, th = _sensor_pose(hist, t, mounts[i])
            v = refresh_output(x, y, th, segs, groups, mats, mtab, p, rng)
            if p[P.IR_ELECTRIC] > 0.0:
                v += p[P.IR_ELECTRIC_SIGMA] * normal(rng)
            out[i] = min(1023, max(0, int(round(v))))
            continue
        last_poll = math.floor(t / poll + 1e-9) * poll
        cached_k = -(1 << 62)
        cached_v = 0.0
        for j in range(n_med):
            tp = last_poll - (n_med - 1 - j) * poll  # oldest first
            k = math.floor((tp - phases[i]) / period + 1e-9)
            if k != cached_k:
                tr = phases[i] + k * period
                x, y, th = _sensor_pose(hist, tr, mounts[i])
                cached_v = refresh_output(x, y, th, segs, groups, mats, mtab, p, rng)
                cached_k = k
            v = cached_v
            if p[P.IR_ELECTRIC] > 0.0:
                v += p[P.IR_ELECTRIC_SIGMA] * normal(rng)
            samples[j] = min(1023.0, max(0.0, float(round(v))))
        out[i] = int(_median(samples))
