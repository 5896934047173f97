"""`fastmap bench`: time the SLAM filter on a fixed simulated log and print a table."""

from __future__ import annotations

import json
import os
from pathlib import Path

import click

from fastmap_cli.errors import UserError


def _numbers(option: str, text: str, kind):
    try:
        values = [kind(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise UserError(option, f"expected a comma-separated list of numbers (got {text!r})") from None
    if not values or any(v <= 0 for v in values):
        raise UserError(option, f"values must be > 0 (got {text!r})")
    return values


def _check_budget(ns: list[int], res: list[float]) -> None:
    """UserError for a grid or a particle count the machine cannot hold (slam/budget.py)."""
    from fastmap_cli.slam import budget
    from fastmap_cli.slam.benchmark import MAP_SIZE

    for r in res:
        if not r <= 1.0 or (MAP_SIZE / r) ** 2 > budget.MAX_CELLS:
            raise UserError("--resolution", f"{r:g} m: must be <= 1 m and give at most {budget.MAX_CELLS:,} cells "
                                            f"over the {MAP_SIZE:g} m grid")
    for n in ns:
        budget.check_memory(n, int((MAP_SIZE / min(res)) ** 2))


@click.command("bench")
@click.option("--particles", default="10,100,1000,10000", show_default=True, help="Particle counts (comma-separated).")
@click.option("--resolution", default="0.05,0.1", show_default=True, help="Cell sizes in metres (comma-separated).")
@click.option("--iterations", type=click.IntRange(min=0), default=0, show_default=True,
              help="Filter iterations timed per configuration, from the start of the log (0: the whole log).")
@click.option("--no-reference", is_flag=True, help="Skip the naive grid-per-particle reference.")
@click.option("--reference-max-gb", type=float, default=6.0, show_default=True,
              help="Skip reference runs whose grids would need more memory than this.")
@click.option("--log", "log", default=None, metavar="RUN.mcap",
              help="Benchmark on this raw log instead of the fixed simulated assault course.")
@click.option("--readings", type=click.Choice(["full", "latest", "all"]), default="full", show_default=True,
              help="Readings per iteration: full = one of every sensor (6 sonar + 6 IR, repeating the last "
                   "when a sensor has no new one); latest = the new ones, latest per sensor; all = every new one.")
@click.option("--json", "json_path", default=None, metavar="PATH", help="Also write the rows as JSON.")
def command(particles, resolution, iterations, no_reference, reference_max_gb, log, readings, json_path):
    """Seconds per DP-SLAM iteration (mean, p95), cells traced per second and peak memory.

    Runs the shared-grid filter and, at the same settings, the naive reference that keeps
    a grid per particle, on a fixed simulated assault-course log (5 % motion noise, 15 x
    15 m grid, one core). JIT compile time is excluded from the per-iteration figures and
    shown apart (numba caches it, so a second run does not pay it).
    """
    from fastmap_cli.slam.benchmark import format_table, run_table

    ns = _numbers("--particles", particles, int)
    res = _numbers("--resolution", resolution, float)
    _check_budget(ns, res)
    if log is not None and not Path(log).exists():
        raise UserError(log, "no such file")
    if json_path is not None and not Path(json_path).resolve().parent.is_dir():
        raise UserError(json_path, "directory does not exist")
    if iterations == 1:
        raise UserError("--iterations", "need at least 2 iterations (or 0 for the whole log)")
    each = "the whole log" if iterations == 0 else f"{iterations} iterations"
    click.echo(f"fastmap bench: {len(ns) * len(res)} configurations, {each} each", err=True)
    rows = run_table(ns, res, iterations, reference=not no_reference, reference_max_gb=reference_max_gb,
                     log=Path(log) if log else None, progress=lambda s: click.echo(s, err=True),
                     readings=readings)
    click.echo(format_table(rows))
    if json_path:
        tmp = Path(str(json_path) + ".partial")
        tmp.write_text(json.dumps(rows, indent=2) + "\n")
        os.replace(tmp, json_path)
