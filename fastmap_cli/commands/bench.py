"""`fastmap bench`: time the SLAM filter on a fixed simulated log and print a table."""

from __future__ import annotations

from pathlib import Path

import click

from fastmap_cli.errors import UserError
from fastmap_cli.jsonfile import write_json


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
    from fastmap_cli.slam.benches.benchmark import MAP_SIZE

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
@click.option("--threads", default="1", show_default=True, metavar="T[,T...]",
              help="Thread counts of the shared grid's kernels: one row each, with the speed-up over 1 thread "
                   "(1 is always run when others are asked for). The counts take turns iteration by iteration in "
                   "one process, so that a shared machine's changing speed falls on all alike.")
@click.option("--separate", is_flag=True,
              help="With several --threads: time each count in its own process, one after the other (each row "
                   "then has its own peak memory).")
@click.option("--json", "json_path", default=None, metavar="PATH", help="Also write the rows as JSON.")
@click.option("--accuracy", is_flag=True,
              help="Run the accuracy benchmark instead: ATE, map scores and loop closure on a fixed suite.")
@click.option("--full", is_flag=True, help="With --accuracy: the whole grid (5 and 10 %% noise, 100 / 1,000 / "
              "10,000 particles, with and without prior); hours on one core.")
@click.option("--seeds", default="1,2,3,4,5", show_default=True, help="With --accuracy: seeds per row.")
@click.option("--loop5", "loop5", default=None, metavar="LOOP5.log",
              help="With --accuracy: the original DP-SLAM's loop5.log (its rows are left out without it).")
@click.option("--courses", default=None, metavar="A,B",
              help="With --accuracy: only these courses (default: all bundled).")
@click.option("--set", "sets", multiple=True, metavar="GROUP.NAME=VALUE",
              help="With --accuracy: SLAM parameter overrides for every run (repeatable).")
@click.option("--workdir", default="bench-accuracy", show_default=True, type=click.Path(file_okay=False),
              help="With --accuracy: where logs (reused between runs) and each run's output go.")
def command(particles, resolution, iterations, no_reference, reference_max_gb, log, readings, threads, separate,
            json_path, accuracy, full, seeds, loop5, courses, sets, workdir):
    """Seconds per DP-SLAM iteration (mean, p95), cells traced per second and peak memory.

    Runs the shared-grid filter and, at the same settings, the naive reference that keeps
    a grid per particle, on a fixed simulated assault-course log (5 % motion noise, 15 x
    15 m grid, one core; --threads 1,2 adds the shared grid on 2 threads). JIT compile time
    is excluded from the per-iteration figures and shown apart (numba caches it, so a
    second run does not pay it), and the shared grid is timed after an untimed run of the
    same iterations (a fresh process's first touch of its map's memory is paid once per run).

    With --accuracy: the accuracy suite (every bundled course, 5 seeds, 1,000 particles with
    the prior map; the long loop also without; loop5 at 50 and 1,000 particles when --loop5
    is given), a table of ATE / dead reckoning, map scores and loop closure, and one line per
    target, met or MISSED.
    """
    if json_path is not None and not Path(json_path).resolve().parent.is_dir():
        raise UserError(json_path, "directory does not exist")
    if accuracy:
        _accuracy(json_path, full, seeds, loop5, courses, sets, workdir)
        return
    from fastmap_cli.slam.benches.benchmark import format_table, run_table

    ns = _numbers("--particles", particles, int)
    res = _numbers("--resolution", resolution, float)
    ts = sorted(set(_numbers("--threads", threads, int)) | {1})
    _check_budget(ns, res)
    if log is not None and not Path(log).exists():
        raise UserError(log, "no such file")
    if iterations == 1:
        raise UserError("--iterations", "need at least 2 iterations (or 0 for the whole log)")
    each = "the whole log" if iterations == 0 else f"{iterations} iterations"
    click.echo(f"fastmap bench: {len(ns) * len(res)} configurations, {each} each (timed after an untimed run"
               f" of the same), threads {ts}", err=True)
    rows = run_table(ns, res, iterations, reference=not no_reference, reference_max_gb=reference_max_gb,
                     log=Path(log) if log else None, progress=lambda s: click.echo(s, err=True),
                     readings=readings, threads=tuple(ts), interleave=not separate)
    click.echo(format_table(rows))
    if json_path:
        write_json(json_path, rows, indent=2)


def _accuracy(json_path, full, seeds, loop5, courses, sets, workdir) -> None:
    from fastmap_cli.slam.benches.accuracy import bundled_courses, format_table, run_accuracy
    from fastmap_cli.slam.params import SlamParams

    seed_list = tuple(_numbers("--seeds", seeds, int))
    if loop5 is not None and not Path(loop5).is_file():
        raise UserError(loop5, "no such file (the original DP-SLAM's loop5.log)")
    names = bundled_courses()
    chosen = names if courses is None else [c.strip() for c in courses.split(",") if c.strip()]
    unknown = [c for c in chosen if c not in names]
    if unknown:
        raise UserError("--courses", f"not bundled: {', '.join(unknown)} (bundled: {', '.join(names)})")
    SlamParams().with_overrides(sets)  # a bad --set fails now, not an hour in
    rows, lines = run_accuracy(Path(workdir), seed_list, full, Path(loop5) if loop5 else None, chosen, tuple(sets),
                               progress=lambda s: click.echo(s, err=True))
    click.echo(format_table(rows))
    for line in lines:
        click.echo(line)
    if json_path:
        write_json(json_path, {"rows": rows, "targets": lines}, indent=2)
