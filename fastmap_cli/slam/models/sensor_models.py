"""Raw sensor values to metres, noise models, and the beam table rows the kernels read.

- IR (Sharp GP2D12): ``distance_mm = a / (adc - b)`` (thesis fig. 2.6); readings outside
  ``[ir.min_range, ir.max_range]`` (60 cm by default, thesis 6.1) are dropped, so a max
  reading ("nothing seen") is never used as free space. Noise sigma grows as
  ``sigma_40 (r / 0.4)^sigma_exponent`` (doubling from 40 to 60 cm, thesis fig. 2.9).
- Sonar (SRF04): ``range = ticks * tick_s * speed_of_sound / 2``; 0 ticks is a time-out and
  is dropped (never free space). A reading becomes a fan of lines over the part of the cone
  whose reach covers the range.
"""

from __future__ import annotations

import math

import numpy as np

from fastmap_cli.conversions import ir_adc_to_metres, sonar_ticks_to_metres
from fastmap_cli.slam.models import observation as ob
from fastmap_cli.slam.params import IrParams, SonarParams


def ir_calibration(description: dict, p: IrParams) -> tuple[float, float]:
    cal = description.get("calibration", {}).get("ir", {})
    a = p.a if p.a > 0 else float(cal.get("a", 50000.0))
    b = p.b if p.b > 0 else float(cal.get("b", 15.0))
    return a, b


def ir_ranges(adc, a: float, b: float, p: IrParams) -> np.ndarray:
    """Metres per IR reading (float64), NaN where the reading is not used."""
    r = ir_adc_to_metres(adc, a, b)
    r[(r < p.min_range) | (r > p.max_range)] = np.nan
    return r


def ir_sigma(r, p: IrParams):
    r = np.asarray(r, np.float64)
    return np.maximum(p.sigma_min, p.sigma_40 * (np.maximum(r, 0.0) / 0.4) ** p.sigma_exponent)


def sonar_calibration(description: dict) -> tuple[float, float]:
    cal = description.get("calibration", {}).get("sonar", {})
    return float(cal.get("tick_s", 1e-4)), float(cal.get("speed_of_sound", 343.0))


def sonar_ranges(ticks, tick_s: float, speed_of_sound: float, p: SonarParams) -> np.ndarray:
    """Metres per sonar reading (float64), NaN for time-outs and out-of-range readings."""
    r = sonar_ticks_to_metres(ticks, tick_s, speed_of_sound)
    r[(r < p.min_range) | (r > p.max_range)] = np.nan
    return r


def sonar_sigma(r, p: SonarParams):
    return p.sigma + p.sigma_per_m * np.asarray(r, np.float64)


def fan_half_angle(r, p: SonarParams):
    """Half angle (rad) of the fan for range r: where the cone's reach equals r."""
    r = np.asarray(r, np.float64)
    A = math.radians(p.cone_half_angle_deg)
    ratio = np.clip(r / p.cone_range, 0.0, 1.0) ** (1.0 / p.cone_exponent)
    half = (2.0 / math.pi) * A * np.arccos(ratio)
    return np.clip(half, math.radians(p.fan_min_half_deg), math.radians(p.fan_max_half_deg))


def ir_rows(sensor_idx, ranges, slots, ir_mounts: np.ndarray, p: IrParams) -> np.ndarray:
    """Beam table rows (k, BEAM_FIELDS) for IR readings ``ranges`` of sensors ``sensor_idx``."""
    sensor_idx = np.asarray(sensor_idx, np.int64)
    ranges = np.asarray(ranges, np.float64)
    return ob.beam_rows(len(ranges), kind=ob.KIND_LINE, slot=slots, mount=ir_mounts[sensor_idx], rng=ranges,
                        sigma=ir_sigma(ranges, p), half=0.0, lines=1, free_w=p.free_weight,
                        stop_w=p.stop_weight, eps=p.outlier, uniform=1.0 / p.max_range)


def sonar_rows(sensor_idx, ranges, slots, us_mounts: np.ndarray, p: SonarParams) -> np.ndarray:
    """Beam table rows (k, BEAM_FIELDS) for sonar readings (fans of lines)."""
    sensor_idx = np.asarray(sensor_idx, np.int64)
    ranges = np.asarray(ranges, np.float64)
    fan = p.fan_lines > 1
    return ob.beam_rows(len(ranges), kind=ob.KIND_FAN if fan else ob.KIND_LINE, slot=slots,
                        mount=us_mounts[sensor_idx], rng=ranges, sigma=sonar_sigma(ranges, p),
                        half=fan_half_angle(ranges, p) if fan else 0.0, lines=p.fan_lines,
                        free_w=p.free_weight, stop_w=p.stop_weight, eps=p.outlier, uniform=1.0 / p.max_range)
