"""`fastmap import`: convert other robots' logs to fastmap raw logs."""

from __future__ import annotations

import math
from pathlib import Path

import click

from fastmap_cli.errors import UserError
from fastmap_cli.importers.dpslam import DEFAULT_FOV_DEG, DEFAULT_MAX_RANGE, LAYOUTS, import_dpslam

_MAX_SHOWN = 5  # bad lines listed by --skip-bad


@click.group("import", help="Convert other log formats (DP-SLAM laser logs) to fastmap raw logs.")
def command() -> None:
    pass


@command.command("dpslam", short_help="Convert a DP-SLAM laser log (Odometry/Laser lines).")
@click.argument("log", type=click.Path(path_type=Path))
@click.option("-o", "--output", type=click.Path(path_type=Path), required=True,
              help="Raw log to write (MCAP), e.g. run.mcap.")
@click.option("--max-range", type=float, default=DEFAULT_MAX_RANGE, show_default=True,
              help="Laser maximum range in metres: readings >= this mean no return "
                   "(kept in the ranges, marked by the robot description's laser max_range).")
@click.option("--skip-bad", is_flag=True,
              help="Skip malformed lines (and report how many) instead of stopping at the first.")
@click.option("--fov", "fov_deg", type=float, default=DEFAULT_FOV_DEG, show_default=True, metavar="DEG",
              help="The beams' field of view in degrees, centred on the robot's heading.")
@click.option("--layout", type=click.Choice(LAYOUTS), default="auto", show_default=True,
              help="ends: first and last beam on the field's edges (181 beams: -90..+90); step: FOV/N apart "
                   "from the first edge (180 beams: -90..+89); auto: ends for an odd beam count, step for an even one.")
def dpslam(log: Path, output: Path, max_range: float, skip_bad: bool, fov_deg: float, layout: str) -> None:
    """Convert a DP-SLAM laser log (`Odometry x y theta` / `Laser N r1..rN` lines) to a raw log.

    Writes `/odom/pose` and `/laser/scan` (foxglove.LaserScan) with a robot description
    holding the laser mount and the beam layout. Any beam count works (all scans of a file
    have the same); by default 181 beams span -90..+90 degrees and 180 beams -90..+89 in
    1-degree steps (the original DP-SLAM's convention). The log has no timestamps: scan k
    is put at t = k * 0.1 s.

    \b
      fastmap import dpslam loop5.log -o loop5.mcap
      fastmap import dpslam other.log --fov 270 --layout ends -o other.mcap
    """
    if not (math.isfinite(max_range) and max_range > 0.0):
        raise UserError("--max-range", f"must be a positive number of metres, got {max_range}")

    summary = import_dpslam(log, output, max_range=max_range, skip_bad=skip_bad, fov_deg=fov_deg, layout=layout)

    if summary.bad_lines:
        n = len(summary.bad_lines)
        click.echo(f"fastmap import: skipped {n} bad line{'s' if n != 1 else ''}:", err=True)
        for bad in summary.bad_lines[:_MAX_SHOWN]:
            click.echo(f"  {log}: {bad}", err=True)
        if n > _MAX_SHOWN:
            click.echo(f"  ... and {n - _MAX_SHOWN} more", err=True)
    elif skip_bad:
        click.echo("fastmap import: skipped 0 bad lines", err=True)
    share = 100.0 * summary.no_return / summary.readings
    click.echo(
        f"fastmap import: {summary.scans} scans -> {summary.output} "
        f"({summary.no_return} of {summary.readings} readings, {share:.1f}%, are no-return >= {summary.max_range:g} m)",
        err=True,
    )
