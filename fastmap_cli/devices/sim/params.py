"""Parameters of the simulated sensors and motion: every effect can be switched and tuned.

Defaults follow the thesis (chapter 2 measurements, appendix C.2 defs.h). ``--set
group.name=value`` overrides any field (``fastmap sim ... --set sonar.outlier_rate=0.05``);
:meth:`SimParams.noise_free` turns off every random effect, :meth:`SimParams.ideal` also the
systematic sensor artefacts. Units: metres, radians, seconds (``_deg`` fields in degrees).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from fastmap_cli.errors import UserError
from fastmap_cli.overrides import apply_overrides


@dataclass
class SimIrParams:
    """Sharp GP2D12 model (thesis 2.2).

    ADC from distance: the inverse of the thesis fit ``distance_mm = fit_a / (adc - fit_b)``;
    beyond ``falloff_start`` the curve flattens like the datasheet's (slope reduced by
    ``falloff_strength`` per 40 cm), so the fit underestimates far distances. Below
    ``foldback_distance`` the output folds back (drops towards ``foldback_floor`` x its peak).
    Distance noise (held for one 25 Hz refresh): sigma = ``noise_sigma_40`` at 40 cm, growing as
    d^``noise_exponent`` (1.71: doubling from 40 to 60 cm), as d^``noise_far_exponent`` beyond
    ``noise_far_start``. Electric noise (per 8 ms board sample) in ADC steps. The board returns
    the median of its last ``median_of`` samples polled every ``poll_period``; the sensor refreshes
    every ``refresh_period``. Nothing within ``max_detect_range`` -> ``no_detection_adc``.
    """

    fit_a: float = 50000.0
    fit_b: float = 15.0
    beam_width: float = 0.08
    beam_rays: int = 5
    max_detect_range: float = 0.80
    no_detection_adc: float = 60.0
    falloff: bool = True
    falloff_start: float = 0.40
    falloff_strength: float = 0.15
    foldback: bool = True
    foldback_distance: float = 0.08
    foldback_floor: float = 0.30
    noise: bool = True
    noise_sigma_40: float = 0.010
    noise_exponent: float = 1.71
    noise_far_start: float = 0.60
    noise_far_exponent: float = 4.0
    electric_noise: bool = True
    electric_sigma_adc: float = 1.0
    refresh: bool = True
    refresh_period: float = 0.040
    poll_period: float = 0.008
    median_of: int = 3
    black: bool = True
    specular: bool = True


@dataclass
class SimSonarParams:
    """Devantech SRF04 model (thesis 2.3).

    The cone's reach at off-axis angle a is ``max_range * cos(pi/2 * a / half_angle)^cone_exponent``
    (3.7 m on axis, 3.21 m at 10 deg, 1.29 m at 25 deg, 0 at 40 deg); the nearest visible surface
    point in the cone gives the echo, ``floor(2 d / speed_of_sound / tick_s + tick_phase)`` ticks:
    the firmware polls the echo line every tick and counts the polls that see it high, and the
    SRF04 raises it ``tick_phase`` of a tick before a poll (0.5: the host HAL's 250 us rise; the
    count is then unbiased; 0 = the model before 2026-12-22, half a tick short). A point whose
    incidence exceeds its material's ``sonar_specular_max_incidence`` reflects the burst away:
    lost, or (probability ``multipath_prob``) returned via the next surface (range = path / 2).
    No echo within ``timeout`` -> 0 ticks; the board then waits ``timeout + reset`` before the next
    sonar. Sonars fire in sequence, ``slot`` apart at least (the board moves on as soon as an
    echo is back); a sonar fired less than ``crosstalk_window`` after its predecessor hears,
    with ``crosstalk_prob``, an echo of the predecessor's burst off a distant surface (at a
    time uniform in the rest of the window). ``outlier_rate`` of the readings are uniform random (defs.h: 1 in 10).
    Surfaces are searched in ``angle_step_deg`` steps (as seen from the sensor), refined by bisection.
    """

    max_range: float = 3.7
    half_angle_deg: float = 40.0
    cone_exponent: float = 1.8
    cone: bool = True
    min_range: float = 0.03
    angle_step_deg: float = 2.0
    speed_of_sound: float = 343.0
    tick_s: float = 1e-4
    tick_phase: float = 0.5
    timeout: float = 0.036
    reset: float = 0.010
    slot: float = 0.022
    range_noise: bool = True
    range_sigma: float = 0.01
    specular: bool = True
    multipath: bool = True
    multipath_prob: float = 0.5
    crosstalk: bool = True
    crosstalk_window: float = 0.022
    crosstalk_prob: float = 0.5
    outliers: bool = True
    outlier_rate: float = 0.1


@dataclass
class SimMotionParams:
    """Omni-wheel motion (thesis 5.2, defs.h ROBOT_MOVE_DEV_SIM / ROBOT_TURN_DEV_SIM = 5 %).

    Each motion command is executed with its own error, drawn once per command: the
    translation (vx, vy) is scaled by ``1 + translation_noise * N`` and turned by
    ``translation_noise * N`` rad; the rotation is ``omega * (1 + rotation_noise * N) +
    rotation_noise * N * |v| / wheels.base_radius`` (wheel-speed mismatch turns a robot that
    drives straight). Systematic drift adds ``drift_omega_per_m`` rad and
    ``drift_lateral_per_m`` m (to the left) per metre driven (the real robot drifted 19 cm
    right and -15 deg on a short course). With ``collisions`` a step that would make the
    robot disc overlap an object is not taken (the robot stops there).
    """

    noise: bool = True
    translation_noise: float = 0.05
    rotation_noise: float = 0.05
    drift: bool = True
    drift_omega_per_m: float = 0.0
    drift_lateral_per_m: float = 0.0
    collisions: bool = True
    substep: float = 0.01


@dataclass
class SimParams:
    ir: SimIrParams = field(default_factory=SimIrParams)
    sonar: SimSonarParams = field(default_factory=SimSonarParams)
    motion: SimMotionParams = field(default_factory=SimMotionParams)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def noise_free(self) -> "SimParams":
        """A copy without random effects (noise, outliers, crosstalk, multipath choice, drift)."""
        p = dataclasses.replace(
            self,
            ir=dataclasses.replace(self.ir, noise=False, electric_noise=False),
            sonar=dataclasses.replace(self.sonar, range_noise=False, outliers=False, crosstalk=False, multipath=False),
            motion=dataclasses.replace(self.motion, noise=False, drift=False),
        )
        return p

    def ideal(self) -> "SimParams":
        """Noise-free and without sensor artefacts: exact distances in the beam / cone."""
        p = self.noise_free()
        p.ir = dataclasses.replace(p.ir, falloff=False, foldback=False, refresh=False, black=False, specular=False)
        p.sonar = dataclasses.replace(p.sonar, specular=False)
        return p

    def with_overrides(self, assignments: list[str] | tuple[str, ...]) -> "SimParams":
        """A copy with ``group.name=value`` assignments applied (UserError on a bad one)."""
        out = dataclasses.replace(self, ir=dataclasses.replace(self.ir), sonar=dataclasses.replace(self.sonar),
                                  motion=dataclasses.replace(self.motion))
        apply_overrides(out, ("ir", "sonar", "motion"), assignments, "sonar.outlier_rate=0.05")
        out.validate()
        return out

    def validate(self) -> None:
        """UserError for values that make no sense (negative noise, rates outside 0..1, ...)."""
        for group_name in ("ir", "sonar", "motion"):
            group = getattr(self, group_name)
            for f in dataclasses.fields(group):
                v = getattr(group, f.name)
                key = f"{group_name}.{f.name}"
                if isinstance(v, bool):
                    continue
                if not math.isfinite(v):
                    raise UserError("--set", f"{key}: must be finite (got {v})")
                if f.name.endswith(("_rate", "_prob")) and not 0.0 <= v <= 1.0:
                    raise UserError("--set", f"{key}: must be between 0 and 1 (got {v})")
                if f.name.startswith("drift_"):
                    continue
                if v < 0:
                    raise UserError("--set", f"{key}: must be >= 0 (got {v})")
        positive = {"ir.beam_rays": self.ir.beam_rays, "ir.refresh_period": self.ir.refresh_period,
                    "ir.poll_period": self.ir.poll_period, "ir.median_of": self.ir.median_of,
                    "sonar.max_range": self.sonar.max_range, "sonar.half_angle_deg": self.sonar.half_angle_deg,
                    "sonar.angle_step_deg": self.sonar.angle_step_deg,
                    "sonar.speed_of_sound": self.sonar.speed_of_sound,
                    "sonar.tick_s": self.sonar.tick_s, "sonar.timeout": self.sonar.timeout,
                    "motion.substep": self.motion.substep, "ir.fit_a": self.ir.fit_a}
        for key, v in positive.items():
            if not v > 0:
                raise UserError("--set", f"{key}: must be > 0 (got {v})")
        # Bounds that keep a run's cost sane (each is a loop count or a time step of the physics).
        bounds = {"ir.beam_rays": (self.ir.beam_rays, 1, 64), "ir.median_of": (self.ir.median_of, 1, 15),
                  "ir.poll_period": (self.ir.poll_period, 1e-3, 1.0),
                  "ir.refresh_period": (self.ir.refresh_period, 1e-3, 1.0),
                  "sonar.angle_step_deg": (self.sonar.angle_step_deg, 0.1, 20.0),
                  "sonar.timeout": (self.sonar.timeout, 1e-3, 1.0), "sonar.tick_s": (self.sonar.tick_s, 1e-6, 1e-2),
                  "sonar.tick_phase": (self.sonar.tick_phase, 0.0, 1.0),
                  "sonar.slot": (self.sonar.slot, 0.0, 1.0), "sonar.reset": (self.sonar.reset, 0.0, 1.0),
                  "sonar.max_range": (self.sonar.max_range, 0.0, 20.0),
                  "sonar.speed_of_sound": (self.sonar.speed_of_sound, 100.0, 2000.0),
                  "motion.substep": (self.motion.substep, 1e-4, 0.1)}
        for key, (v, lo, hi) in bounds.items():
            if not lo <= v <= hi:
                raise UserError("--set", f"{key}: must be between {lo:g} and {hi:g} (got {v:g})")
        if self.sonar.half_angle_deg >= 89.0:
            raise UserError("--set", f"sonar.half_angle_deg: must be < 89 (got {self.sonar.half_angle_deg})")
        if self.ir.median_of > 15:
            raise UserError("--set", f"ir.median_of: must be <= 15 (got {self.ir.median_of})")


# Packed float64 arrays handed to the numba kernels (indices below).
IR_FIT_A, IR_FIT_B, IR_BEAM_WIDTH, IR_BEAM_RAYS, IR_MAX_DETECT, IR_NO_DET_ADC = 0, 1, 2, 3, 4, 5
IR_FALLOFF, IR_FALLOFF_START, IR_FALLOFF_STRENGTH = 6, 7, 8
IR_FOLDBACK, IR_FOLDBACK_DIST, IR_FOLDBACK_FLOOR = 9, 10, 11
IR_NOISE, IR_SIGMA40, IR_NOISE_EXP, IR_FAR_START, IR_FAR_EXP = 12, 13, 14, 15, 16
IR_ELECTRIC, IR_ELECTRIC_SIGMA = 17, 18
IR_REFRESH, IR_REFRESH_PERIOD, IR_POLL_PERIOD, IR_MEDIAN_OF = 19, 20, 21, 22
IR_BLACK, IR_SPECULAR = 23, 24
IR_NPARAMS = 25

US_MAX_RANGE, US_HALF_ANGLE, US_CONE_EXP, US_CONE, US_MIN_RANGE, US_ANGLE_STEP = 0, 1, 2, 3, 4, 5
US_SOUND, US_TICK, US_TIMEOUT, US_RESET, US_SLOT = 6, 7, 8, 9, 10
US_RANGE_NOISE, US_RANGE_SIGMA, US_SPECULAR, US_MULTIPATH, US_MULTIPATH_PROB = 11, 12, 13, 14, 15
US_CROSSTALK, US_CROSSTALK_WINDOW, US_CROSSTALK_PROB, US_OUTLIERS, US_OUTLIER_RATE = 16, 17, 18, 19, 20
US_TICK_PHASE = 21
US_NPARAMS = 22

(MO_NOISE, MO_TRANS, MO_ROT, MO_DRIFT, MO_DRIFT_OMEGA, MO_DRIFT_LAT, MO_COLLISIONS, MO_SUBSTEP, MO_BASE_RADIUS,
 MO_RADIUS) = range(10)
MO_NPARAMS = 10


def pack_ir(p: SimIrParams) -> np.ndarray:
    a = np.zeros(IR_NPARAMS)
    a[[IR_FIT_A, IR_FIT_B, IR_BEAM_WIDTH, IR_BEAM_RAYS, IR_MAX_DETECT, IR_NO_DET_ADC]] = (
        p.fit_a, p.fit_b, p.beam_width, p.beam_rays, p.max_detect_range, p.no_detection_adc)
    a[[IR_FALLOFF, IR_FALLOFF_START, IR_FALLOFF_STRENGTH]] = (p.falloff, p.falloff_start, p.falloff_strength)
    a[[IR_FOLDBACK, IR_FOLDBACK_DIST, IR_FOLDBACK_FLOOR]] = (p.foldback, p.foldback_distance, p.foldback_floor)
    a[[IR_NOISE, IR_SIGMA40, IR_NOISE_EXP, IR_FAR_START, IR_FAR_EXP]] = (
        p.noise, p.noise_sigma_40, p.noise_exponent, p.noise_far_start, p.noise_far_exponent)
    a[[IR_ELECTRIC, IR_ELECTRIC_SIGMA]] = (p.electric_noise, p.electric_sigma_adc)
    a[[IR_REFRESH, IR_REFRESH_PERIOD, IR_POLL_PERIOD, IR_MEDIAN_OF]] = (
        p.refresh, p.refresh_period, p.poll_period, p.median_of)
    a[[IR_BLACK, IR_SPECULAR]] = (p.black, p.specular)
    return a


def pack_sonar(p: SimSonarParams) -> np.ndarray:
    a = np.zeros(US_NPARAMS)
    a[[US_MAX_RANGE, US_HALF_ANGLE, US_CONE_EXP, US_CONE, US_MIN_RANGE, US_ANGLE_STEP]] = (
        p.max_range, math.radians(p.half_angle_deg), p.cone_exponent, p.cone, p.min_range,
        math.radians(p.angle_step_deg))
    a[[US_SOUND, US_TICK, US_TIMEOUT, US_RESET, US_SLOT]] = (p.speed_of_sound, p.tick_s, p.timeout, p.reset, p.slot)
    a[[US_RANGE_NOISE, US_RANGE_SIGMA, US_SPECULAR, US_MULTIPATH, US_MULTIPATH_PROB]] = (
        p.range_noise, p.range_sigma, p.specular, p.multipath, p.multipath_prob)
    a[[US_CROSSTALK, US_CROSSTALK_WINDOW, US_CROSSTALK_PROB, US_OUTLIERS, US_OUTLIER_RATE]] = (
        p.crosstalk, p.crosstalk_window, p.crosstalk_prob, p.outliers, p.outlier_rate)
    a[US_TICK_PHASE] = p.tick_phase
    return a


def pack_motion(p: SimMotionParams, base_radius: float, robot_radius: float) -> np.ndarray:
    a = np.zeros(MO_NPARAMS)
    a[:] = (p.noise, p.translation_noise, p.rotation_noise, p.drift, p.drift_omega_per_m,
            p.drift_lateral_per_m, p.collisions, p.substep, base_radius, robot_radius)
    return a
