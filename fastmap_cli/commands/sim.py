"""`fastmap sim`: drive the simulated robot along a course's waypoints and record a raw log."""

from __future__ import annotations

import click

from fastmap_cli.param_list import list_params_option

EPILOG = """\b
Examples:
  fastmap sim courses/assault.yaml -o run.mcap --seed 3
  fastmap sim assault -o clean.mcap --noise-free
  fastmap sim alternative -o run.mcap --set sonar.outlier_rate=0.05 --set motion.drift_omega_per_m=-0.08
Parameter groups for --set: ir, sonar, motion (`fastmap sim --list-params` lists every parameter).
"""


@click.command("sim", epilog=EPILOG)
@click.argument("course", metavar="COURSE.yaml")
@click.option("-o", "--output", required=True, metavar="RUN.mcap", help="Raw log to write.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of every random effect.")
@click.option("--noise-free", is_flag=True,
              help="No random effects (sensor noise, outliers, crosstalk, multipath, motion noise, drift).")
@click.option("--ideal", is_flag=True,
              help="Like --noise-free, and no sensor artefacts (IR fall-off, fold-back, refresh lag, "
                   "black/specular surfaces).")
@click.option("--set", "overrides", multiple=True, metavar="GROUP.NAME=VALUE",
              help="Override a simulator parameter, e.g. sonar.outlier_rate=0.05 (repeatable).")
@click.option("--duration", type=float, default=None, metavar="S",
              help="Stop after S simulated seconds (default: when the last waypoint is reached).")
@click.option("--steer", type=click.Choice(["estimate", "truth"]), default="estimate", show_default=True,
              help="Follow the waypoints by dead reckoning (the robot's own estimate) or by the true pose "
                   "(an operator watching it: the true path stays on the course; the commands still drift "
                   "from the truth).")
@click.option("-q", "--quiet", is_flag=True, help="No progress output.")
@list_params_option(lambda: _sim_params_table(), "sim")
def command(course, output, seed, noise_free, ideal, overrides, duration, steer, quiet):
    """Drive the simulated thesis robot along COURSE's waypoints and record a raw log.

    COURSE is a course file or the name of a bundled one (assault, alternative,
    assault_misplaced_bin, corridor, long_loop, rooms, cluttered). The log holds /ir/adc, /us/ticks, /motor/pots and
    /truth/pose, the robot description, the source (course, seed, parameters) and the course
    file as attachment, and at the end a `sim` record: collision steps, seconds pinned
    against objects, distance of the end to the last waypoint (a `sim: warning: ...` line on
    stderr when the robot was pinned or ended more than 0.5 m from its last waypoint). The
    same seed gives a byte-identical file.
    """
    from fastmap_cli.devices.sim.run import run_sim

    if not quiet:
        from fastmap_cli.jit_notice import SIM_KERNELS, notice

        notice("sim", SIM_KERNELS, "10")
    run_sim(course, output, seed=seed, noise_free=noise_free, ideal=ideal, overrides=list(overrides),
            duration=duration, progress=None if quiet else "stderr", steer=steer)


def _sim_params_table():
    from fastmap_cli.devices.sim.params import SimParams

    return SimParams(), ("ir", "sonar", "motion")
