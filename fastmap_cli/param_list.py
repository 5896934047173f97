"""``--list-params``: every ``--set`` parameter of a dataclass tree with its default and unit.

Both ``SimParams`` and ``SlamParams`` are a dataclass whose group fields are dataclasses of
scalars; the table is derived from them, so it cannot drift from the code. Units follow the
field-name conventions of the parameter modules (metres, radians, seconds; ``_deg`` degrees,
``_adc`` ADC steps, ``_rate`` / ``_prob`` probabilities); :data:`UNITS` names the rest.
"""

from __future__ import annotations

import dataclasses

# Fields whose unit the name alone does not tell ("GROUP.NAME" -> unit).
UNITS: dict[str, str] = {
    # simulator
    "ir.fit_a": "mm x ADC steps", "ir.fit_b": "ADC steps", "ir.beam_rays": "rays", "ir.median_of": "samples",
    "ir.falloff_strength": "fraction per 40 cm", "ir.foldback_floor": "fraction of peak",
    "sonar.speed_of_sound": "m/s", "sonar.tick_s": "s", "sonar.tick_phase": "ticks (0.5: unbiased)",
    "motion.substep": "s",
    "motion.drift_omega_per_m": "rad per m driven", "motion.drift_lateral_per_m": "m per m driven",
    # slam
    "ir.a": "mm x ADC steps (0: robot calibration)", "ir.b": "ADC steps (0: robot calibration)",
    "motion.noise_scale": "factor", "motion.min_translation_sigma": "m per tick",
    "motion.min_rotation_sigma": "rad per tick", "sonar.fan_lines": "lines",
    "model.tweak_h": "observations", "model.k_sigma": "sigmas", "model.tau_max": "optical depth",
    "model.readings": "latest | all", "model.walls_continue": "off | any | line",
    "map.prior_full": "observations", "map.prior_empty": "observations",
    "map.fade": "factor per iteration (1: off)", "map.occupied_threshold": "probability",
    "filter.resample_ess": "fraction of particles", "filter.likelihood_power": "exponent",
    "laser.likelihood_power": "exponent", "laser.beam_step": "beams", "laser.max_range": "m (0: from the log)",
    "output.map_every": "iterations (0: only at the end)",
    "output.map_update_every": "iterations (0: by grid size)", "output.particle_poses": "poses",
    "output.top_maps": "maps", "odometry.rot_per_rot": "rad per rad", "odometry.rot_per_trans": "rad per m",
    "odometry.trans_per_trans": "m per m", "odometry.trans_per_rot": "m per rad",
    "odometry.min_rotation_sigma": "rad",
    "motion.stall_probability": "probability", "motion.stall_prior": "probability (0: no weighting)",
    "motion.stall_persist": "probability per tick (0: ticks independent)",
    "motion.stall_contact": "m from the prior's outline (0: anywhere)", "filter.candidates": "poses per particle",
    "filter.resample": "ess | distinct", "filter.cull": "log likelihood", "filter.cull_window": "m",
    "laser.outlier_density": "1/m (0: 1 / max range)", "laser.candidates": "poses per particle",
    "laser.resample": "ess | distinct", "laser.cull": "log likelihood (tempered)",
    "laser.cull_passes": "passes", "laser.cull_window": "m", "laser.no_return_range": "m (0: no-returns unused)",
    "laser.prior_weight": "factor on model.tweak_d / tweak_h (prior_cells 0)",
    "laser.prior_cells": "cells (0: model.tweak_d / tweak_h x prior_weight)",
    "laser.prior_stop_distance": "m per stop", "laser.rotate_beams": "true | false",
    "odometry.model": "rtr | cdt",
    "odometry.cdt_d_per_d": "m per m", "odometry.cdt_d_per_t": "m per rad", "odometry.cdt_c_per_d": "m per m",
    "odometry.cdt_c_per_t": "m per rad", "odometry.cdt_t_per_d": "rad per m", "odometry.cdt_t_per_t": "rad per rad",
    "odometry.cdt_d_sigma_d": "m per m", "odometry.cdt_d_sigma_t": "m per rad", "odometry.cdt_c_sigma_d": "m per m",
    "odometry.cdt_c_sigma_t": "m per rad", "odometry.cdt_t_sigma_d": "rad per m",
    "odometry.cdt_t_sigma_t": "rad per rad", "odometry.drift_distance_sigma": "fraction",
    "odometry.drift_turn_sigma": "fraction", "odometry.spin_translation_sigma": "m per step",
    "odometry.spin_rotation_sigma": "rad per step", "odometry.spin_t_per_t": "rad per rad (0: cdt_t_per_t)",
    "hierarchy.segment": "iterations (0: one level; -1: 40 on laser logs, else 0)", "hierarchy.particles": "particles",
    "hierarchy.candidates": "poses per particle", "hierarchy.likelihood_power": "exponent",
    "hierarchy.beam_step": "readings", "hierarchy.sigma_xy": "m per segment",
    "hierarchy.sigma_theta": "rad per segment", "hierarchy.replay": "share of a segment",
    "hierarchy.laser_sigma": "m (0: the readings' own)",
}

# Name conventions, tried in order: (suffix or word in the name, unit).
_SUFFIXES = (("_deg", "deg"), ("_adc", "ADC steps"), ("_rate", "probability"), ("_prob", "probability"),
             ("_per_m", "m per m"), ("_exponent", "exponent"), ("_weight", "observations"), ("_noise", "fraction"),
             ("_period", "s"), ("outlier", "probability"))
_WORDS = (("rotation_sigma", "rad"), ("sigma", "m"), ("range", "m"), ("distance", "m"), ("start", "m"),
          ("width", "m"), ("margin", "m"), ("size", "m"), ("tweak_d", "m"), ("timeout", "s"), ("reset", "s"),
          ("slot", "s"), ("window", "s"))


def unit_of(group: str, name: str, value) -> str:
    """The unit of parameter ``group.name`` (whose default is ``value``)."""
    key = f"{group}.{name}"
    if key in UNITS:
        return UNITS[key]
    if isinstance(value, bool):
        return "true | false"
    for suffix, unit in _SUFFIXES:
        if name.endswith(suffix):
            return unit
    for word, unit in _WORDS:
        if word in name:
            return unit
    return "-"


def param_rows(params, groups: tuple[str, ...]) -> list[tuple[str, str, str, str]]:
    """``[(group, "group.name", default, unit)]`` for every field of every group of ``params``."""
    rows = []
    for g in groups:
        group = getattr(params, g)
        for f in dataclasses.fields(group):
            value = getattr(group, f.name)
            if isinstance(value, bool):
                shown = str(value).lower()
            else:
                shown = f"{value:g}" if isinstance(value, float) else str(value)
            rows.append((g, f"{g}.{f.name}", shown, unit_of(g, f.name, value)))
    return rows


def format_params(params, groups: tuple[str, ...], command: str) -> str:
    """The ``--list-params`` text: one block per group (its docstring's first line), aligned columns."""
    rows = param_rows(params, groups)
    w_name = max(len(r[1]) for r in rows)
    w_val = max(len(r[2]) for r in rows)
    lines = [f"Parameters of `fastmap {command}` (override with --set GROUP.NAME=VALUE):"]
    for g in groups:
        doc = (type(getattr(params, g)).__doc__ or "").strip().splitlines()
        lines.append("")
        lines.append(f"{g}: {doc[0]}" if doc and not doc[0].startswith(type(getattr(params, g)).__name__) else f"{g}:")
        lines += [f"  {name:<{w_name}}  {val:>{w_val}}  {unit}" for gg, name, val, unit in rows if gg == g]
    return "\n".join(lines)


def list_params_option(load, command: str):
    """A click ``--list-params`` flag that prints the table of ``load()`` (params, groups) and exits."""
    import click

    def show(ctx, _param, value):
        if not value or ctx.resilient_parsing:
            return
        params, groups = load()
        click.echo(format_params(params, groups, command))
        ctx.exit(0)

    return click.option("--list-params", is_flag=True, expose_value=False, is_eager=True, callback=show,
                        help="List every --set parameter (group, name, default, unit) and exit.")
