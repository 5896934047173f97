"""Parameters of one SLAM job: a plain dataclass tree, overridable with ``group.name=value``.

Top level: ``particles``, ``resolution`` (m), ``prior`` ("auto" | "none" | a course file),
``seed``. Groups (``--set GROUP.NAME=VALUE``):

- ``motion``: the particles' motion model (proportional noise, like the simulator's).
- ``ir`` / ``sonar``: sensor models (raw value -> metres, which readings are used, noise).
- ``model``: the DP-SLAM observation model (opacity tweaks, likelihood window).
- ``map``: the prior map's weight (thesis C.2: a full cell = 7 observations, empty = 3),
  fading, grid margin.
- ``filter``: resampling threshold, likelihood tempering.
- ``output``: what result.mcap holds and the metrics' settings.

Units: metres, radians, seconds (``_deg`` in degrees).
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field

from fastmap_cli.errors import UserError
from fastmap_cli.overrides import apply_overrides
from fastmap_cli.slam.models.observation import WALLS_CONTINUE

LASER_SEGMENT = 40   # hierarchy.segment -1 on laser logs: DP-SLAM's LOW_DURATION
SIGNED = re.compile(r"odometry\.cdt_[cdt]_per_[dt]$")   # drift terms may be negative


def _one_of(key: str, value: str, options: tuple[str, ...]) -> None:
    """UserError unless the string parameter ``key`` is one of ``options``."""
    if value not in options:
        names = " or ".join(map(repr, options)) if len(options) == 2 else "one of " + ", ".join(map(repr, options))
        raise UserError("--set", f"{key}: must be {names} (got {value!r})")


@dataclass
class MotionParams:
    """Motion sampled per particle from the pot codes' body velocity (vx, vy, omega).

    Per motion tick: the translation is scaled by ``1 + translation_noise N`` and turned by
    ``translation_noise N`` rad; omega becomes ``omega (1 + rotation_noise N) +
    rotation_noise N |v| / base_radius`` (wheel-speed mismatch turns a robot that drives
    straight); ``noise_scale`` widens all of it (a proposal a bit wider than the true noise).
    """

    translation_noise: float = 0.05
    rotation_noise: float = 0.05
    noise_scale: float = 1.5
    min_translation_sigma: float = 0.002   # m per tick, even when standing still
    min_rotation_sigma: float = 0.002      # rad per tick
    stall_probability: float = 0.05        # share of particles that move only a uniform fraction (0..1)
                                           # of their velocity this tick: a robot pinned or slipping
    stall_prior: float = 0.001             # > 0: how often the robot really stalls; the stalled proposals
                                           # are weighted by stall_prior / stall_probability (the others by
                                           # (1 - stall_prior) / (1 - stall_probability)), so that proposing
                                           # many stalls keeps the pinned hypothesis alive without slowing
                                           # the estimate when the robot drives freely. 0: no weighting
    stall_persist: float = 0.8             # > 0: a particle's stall lasts: a stalled particle is still
                                           # stalled next tick with this probability (stall_probability and
                                           # stall_prior then start a stall). 0: each tick on its own
    stall_contact: float = 0.05            # > 0 (m): a particle stalls only where its rim, moved on as
                                           # commanded, comes within this distance of the prior map's outline
                                           # (a robot is pinned only against something); without a prior map
                                           # it never stalls. 0: anywhere


@dataclass
class IrParams:
    """Sharp GP2D12: distance_mm = a / (adc - b) (thesis fig. 2.6; robot calibration if 0)."""

    a: float = 0.0
    b: float = 0.0
    min_range: float = 0.08
    max_range: float = 0.60           # thesis 6.1: readings beyond 60 cm are dropped
    sigma_40: float = 0.012           # range noise at 40 cm (m)
    sigma_exponent: float = 1.71      # doubling from 40 to 60 cm (thesis fig. 2.9)
    sigma_min: float = 0.006
    free_weight: float = 1.0
    stop_weight: float = 1.0
    outlier: float = 0.05
    use: bool = True


@dataclass
class SonarParams:
    """Devantech SRF04: range = ticks * tick_s * speed_of_sound / 2; 0 ticks = time-out (unused).

    A reading is a fan of ``fan_lines`` lines across the part of the cone that reaches the
    measured range: reach(a) = cone_range cos(pi/2 a / cone_half_angle)^cone_exponent, the
    fan's half angle is where reach = range, capped at ``fan_max_half_deg``.
    """

    min_range: float = 0.10
    max_range: float = 3.5
    sigma: float = 0.03
    sigma_per_m: float = 0.01
    fan_lines: int = 7
    fan_max_half_deg: float = 25.0
    fan_min_half_deg: float = 3.0
    cone_range: float = 3.7
    cone_half_angle_deg: float = 40.0
    cone_exponent: float = 1.8
    free_weight: float = 1.0          # defs.h EMPTYCELL
    stop_weight: float = 1.0          # defs.h FULLCELL
    outlier: float = 0.15             # defs.h: 1 in 10 readings is random
    share_stops: bool = False         # False: the most probable line holds the object (thesis 4.4.2);
                                      # True: each line gets the stop in proportion to its likelihood
    use: bool = True


@dataclass
class ModelParams:
    """Opacity rho = (tweak_d + d) / (tweak_h + h) (defs.h TWEAK_d, TWEAK_h = 1/3)."""

    tweak_d: float = 0.30             # m: unknown cells have rho = tweak_d / tweak_h = 0.9 m
    tweak_h: float = 1.0 / 3.0
    k_sigma: float = 3.0
    tau_max: float = 40.0
    robust_update: bool = True        # write readings weighted by their inlier probability
    readings: str = "latest"          # latest: one reading per sensor per iteration; all: every new one
    walls_continue: str = "off"       # a reading that ends in a never-observed cell: "off" scores it with the
                                      # unseen cell's stop rate; "any" with that of its most opaque observed
                                      # neighbour of 8, "line" only of one with an observed cell beyond it in
                                      # the same direction: a mapped wall goes on (sonar / IR; a prior map
                                      # leaves no cell of its world unseen; ``scoring.wall_neighbour``)


@dataclass
class MapParams:
    """The prior (global) map and the grid."""

    prior_full: float = 7.0           # defs.h GLOBALMAPFULL: a full prior cell = 7 observations
    prior_empty: float = 3.0          # defs.h GLOBALMAPEMPTY
    fade: float = 1.0                 # per-iteration fade factor (defs.h FADEFACTOR 0.98); 1 = off
    margin: float = 1.0               # m of grid around the world / the path
    size: float = 15.0                # m, square grid centred on the start when no course is known
    occupied_threshold: float = 0.5
    prior_surfaces: bool = False      # a prior wall's stop expected where a line crosses it, not mid-cell
    align_prior: bool = False         # the grid's lines placed so that the prior's walls lie mid-cell


@dataclass
class FilterParams:
    """Resampling (``filters.particle``): the flat filter, or DP-SLAM's candidate over-sampling.

    ``candidates`` K: poses scored per particle each iteration (K N in all, each in its
    parent's map); ``resample``: "ess" (systematic, when ESS < ``resample_ess`` N, every
    iteration when K > 1) or "distinct" (DP-SLAM: draw until N distinct candidates).
    """

    resample_ess: float = 0.5         # resample when ESS < resample_ess * N
    likelihood_power: float = 1.0     # weights use loglik * power: < 1 tempers correlated, peaky readings
    candidates: int = 1
    resample: str = "ess"
    cull: float = 0.0                 # > 0 (candidates > 1): first score the lines only near their end
    cull_window: float = 0.175        # points (m before the measured range), drop candidates whose
                                      # tempered quick score is ``cull`` below the best, score the rest


@dataclass
class OutputParams:
    """What result.mcap and map.png hold, and the map metrics' region."""

    map_every: int = 25               # iterations between /slam/map messages (0: only at the end)
    map_update_every: int = 0         # iterations between /slam/map_update messages (0: every iteration up to
                                      # 200,000 cells, else every ceil(cells / 200,000)-th: loop5 every 3rd)
    particle_poses: int = 1000        # at most this many poses per /slam/particles message
    top_maps: int = 3
    metrics_range: float = 1.5        # m: map metrics over cells this close to the true path
    png: bool = True


@dataclass
class LaserParams:
    """Laser scans (imported DP-SLAM logs): every ``beam_step``-th beam is a line like an IR beam.

    Readings >= the no-return threshold (``max_range``; 0 = the robot description's
    ``calibration.laser.max_range``) or < ``min_range`` are not used. Noise sigma =
    ``sigma + sigma_per_m * r``. ``likelihood_power`` replaces ``filter.likelihood_power`` for
    laser logs: a scan's ~90 beams are far from independent, and untempered weights collapse
    the particle set onto one lineage (loop5 then fails to close).

    Speed (issue 13; loop5, 50 particles, seeds 1-5): every 3rd beam, 4 candidates per
    particle, scored in 12 interleaved passes (quick ones over the last ``cull_window`` m of
    each beam, then full ones) with candidates ``cull`` (tempered log likelihood) below the
    best so far culled after each pass: 12 s of CPU per run instead of 26-32 s, scan
    consistency 0.979-0.981 (was 0.977-0.983), loop closure score 0.26-0.41 (was 0-0.46).

    ``prior_cells`` / ``prior_stop_distance`` (issue 13): DP-SLAM's cell prior. An unseen cell
    that stops a beam once per 0.9 m (sonar / IR's) pulls each scan onto the sector the earlier
    scans carved; at once per 8 m loop5 at 50 particles closes on 8 of seeds 1-20 with one
    level (was 0), 13 with two. ``prior_weight`` (with ``prior_cells`` 0): the sonar / IR prior,
    scaled; at full weight a laser wall cell stays half transparent and the scans' likelihood
    prefers poses behind the true one (6 cm per scan on loop5); at 0.01, 2 cm.
    """

    beam_step: int = 3
    min_range: float = 0.05
    max_range: float = 0.0
    sigma: float = 0.03
    sigma_per_m: float = 0.005
    outlier: float = 0.1
    outlier_density: float = 0.0      # 1/m; 0: uniform over the no-return threshold (1 / max_range)
    free_weight: float = 1.0
    stop_weight: float = 1.0
    likelihood_power: float = 0.3
    candidates: int = 4               # replace filter.candidates / resample for laser logs:
    resample: str = "distinct"        # candidates per particle (DP-SLAM: 10), N distinct survivors
    cull: float = 1.5                 # > 0 (candidates > 1): after each pass drop candidates whose tempered
                                      # score is this far below the best so far (DP-SLAM: 13 untempered); 0: off
    cull_passes: int = 12             # readings scored in this many interleaved passes, quick then full
    cull_window: float = 0.175        # m: the quick passes score each line only this far before its range
                                      # (DP-SLAM: 3.5 cells); 0: no quick passes
    no_return_range: float = 0.0      # m: no-return readings are free space this far (DP-SLAM: 7.95 m of its
                                      # 8.18 m laser), scored by the chance of passing; 0: not used
    rotate_beams: bool = False        # scan k uses the beams from k mod beam_step: over beam_step scans the map
                                      # gets every beam direction (fixed ones leave dotted walls)
    prior_cells: float = 4.0          # > 0: a laser cell's prior is DP-SLAM's: as if this many cells' length had
    prior_stop_distance: float = 8.0  # been seen with one stop per prior_stop_distance m (lowMap.c L_PRIOR_DIST,
                                      # L_PRIOR); 0: model.tweak_d / tweak_h weighted by prior_weight
    prior_weight: float = 0.01        # (prior_cells 0) the cells' prior (model.tweak_d, tweak_h) counts this much
                                      # on laser logs: unknown cells keep rho = tweak_d / tweak_h, but a cell's own
                                      # stops and distance decide it; 1: as sonar / IR


@dataclass
class OdometryParams:
    """Differential-drive motion from odometry deltas (rot1, trans, rot2) (Thrun et al. 5.4).

    Standard deviations: rot1/rot2 get ``rot_per_rot |rot| + rot_per_trans |trans|``
    (+ ``min_rotation_sigma``), trans gets ``trans_per_trans |trans| + trans_per_rot
    (|rot1| + |rot2|)`` (+ ``min_translation_sigma``); rad and m per iteration.
    """

    rot_per_rot: float = 0.2          # loop5's odometry over-reports each 90-degree turn by ~5 degrees
    rot_per_trans: float = 0.2        # rad per m
    trans_per_trans: float = 0.05
    trans_per_rot: float = 0.01       # m per rad
    min_translation_sigma: float = 0.005
    min_rotation_sigma: float = 0.01
    model: str = "cdt"                # rtr: rot-trans-rot above; cdt: DP-SLAM's C/D/T model below
    # C/D/T (``odometry.sample_cdt``): the original DP-SLAM's constants for its ATRV Jr, the robot
    # of loop5 (low.c, converted from its 35 cells/m to metres): D along, C across the heading, T turn
    cdt_d_per_d: float = 0.9577
    cdt_d_per_t: float = -0.1731 / 35.0
    cdt_c_per_d: float = -0.0107
    cdt_c_per_t: float = 0.0061 / 35.0
    cdt_t_per_d: float = -0.0003 * 35.0
    cdt_t_per_t: float = 0.9437
    cdt_d_sigma_d: float = 0.1560
    cdt_d_sigma_t: float = 1.9924 / 35.0
    cdt_c_sigma_d: float = 0.0630
    cdt_c_sigma_t: float = 2.2992 / 35.0
    cdt_t_sigma_d: float = 0.0008 * 35.0
    cdt_t_sigma_t: float = 0.1405
    # a turn on the spot (cdt only; odometry |d| < 1 cm and |t| > 0.02 rad in the step): these floors
    # replace min_translation_sigma / min_rotation_sigma for that step (0 = the usual floors)
    spin_translation_sigma: float = 0.0
    spin_rotation_sigma: float = 0.0
    spin_t_per_t: float = 0.0          # > 0: replaces cdt_t_per_t on a turn on the spot
    drift_distance_sigma: float = 0.0  # per-particle calibration of d and t (cdt only; 0 = off)
    drift_turn_sigma: float = 0.0


@dataclass
class HierarchyParams:
    """DP-SLAM 2.0's two levels (``filters.hierarchy``); ``segment`` 0 (or longer than the log): one level.

    ``segment``: low-level iterations per high-level step (DP-SLAM's LOW_DURATION is 40);
    -1 (the default): 40 on laser logs, one level on robot and simulator logs (sonar / IR:
    the two levels were not found to help there);
    ``particles`` / ``candidates``: the high level's; ``likelihood_power``: its tempering (a
    step scores a whole segment's readings); ``beam_step``: every k-th reading of the segment
    is scored at the high level; ``sigma_xy`` (m), ``sigma_theta`` (rad): the random rigid
    error each candidate path gets, the drift between segments; ``replay``: the share of the
    last segment's readings written into a new segment's low-level map first.
    """

    segment: int = -1
    particles: int = 50
    candidates: int = 10
    # DP-SLAM's high level (high.c): untempered, every reading, its motion noise and broad range noise
    likelihood_power: float = 1.0
    beam_step: int = 1
    sigma_xy: float = 0.023
    sigma_theta: float = 0.025
    laser_sigma: float = 0.41  # m: > 0 replaces the range noise of the readings the high level scores
    replay: float = 0.5       # share of the last segment's readings a new segment's map starts with
                              # (at the high level's best path, as DP-SLAM's LowSlam); 0: an empty map


@dataclass
class SlamParams:
    particles: int = 100
    resolution: float = 0.05
    prior: str = "auto"
    seed: int = 0
    motion: MotionParams = field(default_factory=MotionParams)
    ir: IrParams = field(default_factory=IrParams)
    sonar: SonarParams = field(default_factory=SonarParams)
    model: ModelParams = field(default_factory=ModelParams)
    map: MapParams = field(default_factory=MapParams)
    filter: FilterParams = field(default_factory=FilterParams)
    output: OutputParams = field(default_factory=OutputParams)
    laser: LaserParams = field(default_factory=LaserParams)
    odometry: OdometryParams = field(default_factory=OdometryParams)
    hierarchy: HierarchyParams = field(default_factory=HierarchyParams)

    GROUPS = ("motion", "ir", "sonar", "model", "map", "filter", "output", "laser", "odometry", "hierarchy")

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def copy(self) -> "SlamParams":
        return SlamParams.from_dict(self.to_dict())

    @staticmethod
    def from_dict(d: dict) -> "SlamParams":
        p = SlamParams()
        for k, v in d.items():
            if k in SlamParams.GROUPS:
                group = getattr(p, k)
                for name, value in v.items():
                    if hasattr(group, name):
                        setattr(group, name, value)
            elif hasattr(p, k):
                setattr(p, k, v)
        return p

    def with_overrides(self, assignments) -> "SlamParams":
        """A copy with ``group.name=value`` assignments applied (UserError on a bad one)."""
        out = self.copy()
        apply_overrides(out, self.GROUPS, assignments, "motion.translation_noise=0.05")
        out.validate()
        return out

    def segment_for(self, kind: str) -> int:
        """``hierarchy.segment`` for a job of ``kind`` ("laser" or "omni"): -1 resolved (40 on laser logs)."""
        seg = self.hierarchy.segment
        return seg if seg >= 0 else (LASER_SEGMENT if kind == "laser" else 0)

    def validate(self) -> None:
        if not isinstance(self.particles, int) or self.particles < 1:
            raise UserError("--particles", f"must be an integer >= 1 (got {self.particles})")
        if not isinstance(self.seed, int) or not 0 <= self.seed < 2**63 - 1:
            raise UserError("--seed", f"must be a whole number >= 0 (got {self.seed})")
        if not (self.resolution > 0 and math.isfinite(self.resolution)) or self.resolution > 1.0:
            raise UserError("--resolution", f"must be > 0 and <= 1 m (got {self.resolution})")
        for gname in self.GROUPS:
            group = getattr(self, gname)
            for f in dataclasses.fields(group):
                v = getattr(group, f.name)
                key = f"{gname}.{f.name}"
                if isinstance(v, (bool, str)):
                    continue
                if not math.isfinite(v):
                    raise UserError("--set", f"{key}: must be finite (got {v})")
                if v < 0 and not SIGNED.match(key) and key != "hierarchy.segment":
                    raise UserError("--set", f"{key}: must be >= 0 (got {v})")
        h = self.hierarchy
        for key, v, lo in (("segment", h.segment, -1), ("particles", h.particles, 1), ("candidates", h.candidates, 1),
                           ("beam_step", h.beam_step, 1)):
            if not isinstance(v, int) or v < lo:
                raise UserError("--set", f"hierarchy.{key}: must be an integer >= {lo} (got {v})")
        if not isinstance(self.laser.cull_passes, int) or not 1 <= self.laser.cull_passes <= 12:
            raise UserError("--set", f"laser.cull_passes: must be an integer in 1..12 (got {self.laser.cull_passes})")
        for g in ("filter", "laser"):
            k = getattr(self, g).candidates
            if not isinstance(k, int) or not 1 <= k <= 1000:
                raise UserError("--set", f"{g}.candidates: must be an integer in 1..1000 (got {k})")
            _one_of(f"{g}.resample", getattr(self, g).resample, ("ess", "distinct"))
        _one_of("odometry.model", self.odometry.model, ("rtr", "cdt"))
        _one_of("model.walls_continue", self.model.walls_continue, WALLS_CONTINUE)
        _one_of("model.readings", self.model.readings, ("latest", "all"))
        checks = {
            "model.tweak_d": self.model.tweak_d > 0, "model.tweak_h": self.model.tweak_h > 0,
            "laser.prior_weight": self.laser.prior_weight > 0,
            "laser.prior_stop_distance": self.laser.prior_stop_distance > 0,
            "hierarchy.replay": self.hierarchy.replay <= 1,
            "model.k_sigma": self.model.k_sigma > 0, "sonar.fan_lines": 1 <= self.sonar.fan_lines <= 64,
            "map.fade": 0 < self.map.fade <= 1,
            "motion.stall_probability": self.motion.stall_probability <= 1,
            "motion.stall_prior": self.motion.stall_prior <= 1, "motion.stall_persist": self.motion.stall_persist < 1,
            "motion.stall_contact": self.motion.stall_contact <= 1,
            "filter.resample_ess": self.filter.resample_ess <= 1,
            "filter.likelihood_power": self.filter.likelihood_power > 0, "ir.max_range": self.ir.max_range > 0,
            "sonar.max_range": self.sonar.max_range > 0, "ir.outlier": self.ir.outlier < 1,
            "sonar.outlier": self.sonar.outlier < 1,
            "sonar.cone_half_angle_deg": 0 < self.sonar.cone_half_angle_deg < 89,
            "map.size": self.map.size > 0, "output.top_maps": self.output.top_maps >= 1,
        }
        for key, ok in checks.items():
            if not ok:
                group, name = key.split(".")
                raise UserError("--set", f"{key}: value {getattr(getattr(self, group), name)} is out of range")
