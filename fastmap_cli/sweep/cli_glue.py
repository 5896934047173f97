"""What ``fastmap slam`` calls to turn value lists into a sweep and run it.

The slam command declares ``--particles`` and ``--resolution`` as text (so they take
lists), ``--set KEY=V1,V2`` (multiple), ``--seed``, ``-o``, and adds ``--jobs`` and
``--scheduler`` with :func:`sweep_options`. Then::

    grid = parse_sweep_options(particles=particles, resolution=resolution, sets=sets,
                               fixed={"prior": prior})          # UserError on a bad list
    if is_sweep(logs, grid):
        run_sweep_command(logs, grid, output, jobs=jobs, scheduler=scheduler, seed=seed)
        return
    params = single_params(grid)      # {"particles": 1000, "resolution": 0.05, ...}

Every bad value is reported before any job starts.
"""

from __future__ import annotations

import os
import sys
from typing import Any, Callable, Sequence

import click

from fastmap_cli.errors import UserError
from fastmap_cli.sweep.spec import Scalar, SweepGrid, parse_float_list, parse_int_list, parse_set


def sweep_options(f: Callable) -> Callable:
    """Click decorator adding ``--jobs/-j`` and ``--scheduler`` (used only by a sweep)."""
    f = click.option("--scheduler", metavar="ADDRESS", default=None,
                     help="Run the sweep's jobs on this Dask distributed scheduler (e.g. tcp://host:8786; "
                          "needs the 'cluster' extra; logs and -o must be on a file system the workers share) "
                          "instead of local processes.")(f)
    f = click.option("--jobs", "-j", type=click.IntRange(min=1), default=None, metavar="J",
                     help="Local worker processes for a sweep [default: the number of cores].")(f)
    return f


def _values(option: str, value: Any, parse: Callable[[str, str], tuple]) -> tuple | None:
    if value is None:
        return None
    if isinstance(value, str):
        return parse(option, value)
    if isinstance(value, (list, tuple)):
        return parse(option, ",".join(str(v) for v in value))
    return parse(option, str(value))


def parse_sweep_options(*, particles: str | int | Sequence | None = None,
                        resolution: str | float | Sequence | None = None,
                        sets: Sequence[str] = (), fixed: dict[str, Any] | None = None) -> SweepGrid:
    """The grid of a ``fastmap slam`` command line.

    ``particles``: ``"10,100,1000"`` (whole numbers >= 1); ``resolution``: ``"0.05,0.1"``
    (metres per cell, > 0); ``sets``: ``["motion.translation_noise=0.03,0.05", ...]``;
    ``fixed``: parameters every job shares (None values are dropped; existing file paths
    are made absolute so workers in other folders find them). None means "the slam default".
    Raises UserError naming the option for any bad value.
    """
    axes: dict[str, tuple[Scalar, ...]] = {}
    p = _values("--particles", particles, lambda o, t: parse_int_list(o, t, minimum=1))
    if p is not None:
        axes["particles"] = p
    r = _values("--resolution", resolution, lambda o, t: parse_float_list(o, t, positive=True))
    if r is not None:
        axes["resolution"] = r
    for text in sets or ():
        key, values = parse_set(text)
        if key in axes:
            raise UserError("--set", f"{key!r} is given more than once")
        axes[key] = values
    fixed_clean = {}
    for k, v in (fixed or {}).items():
        if v is None:
            continue
        if k in axes:
            raise UserError(f"--{k}", f"is also given with --set {k}=...")
        if isinstance(v, os.PathLike) or (isinstance(v, str) and os.path.exists(v)):
            v = os.path.abspath(v)
        fixed_clean[k] = v
    return SweepGrid(axes, fixed_clean)


def is_sweep(logs: Sequence, grid: SweepGrid) -> bool:
    """More than one log or any list of values: run a sweep instead of a single run."""
    return grid.is_sweep(len(logs))


def single_params(grid: SweepGrid) -> dict[str, Any]:
    """The one parameter set of a grid that is not a sweep (no ``seed``: the command's own)."""
    combos = grid.combinations()
    if len(combos) != 1:
        raise UserError("slam", "this is a sweep, not a single run")
    return combos[0]


def run_sweep_command(logs: Sequence[str], grid: SweepGrid, outdir: str | os.PathLike | None, *,
                      jobs: int | None = None, scheduler: str | None = None, seed: int = 0,
                      validate: Callable[[dict[str, Any]], None] | None = None, job_fn=None,
                      progress: bool = True):
    """Run the sweep with a progress bar on stderr and a closing line (neither without
    ``progress``); returns the SweepResult.

    Raises UserError (exit 2) after writing the summary if any job failed, so scripts notice;
    rerunning the same command retries only the failed and missing jobs.
    """
    from fastmap_cli.sweep.runner import run_sweep

    if outdir is None:
        raise UserError("-o", "a sweep needs an output folder (-o sweep/)")
    if validate is None and job_fn is None:
        from fastmap_cli.sweep.job import validate_slam_params as validate
    result = run_sweep(logs, grid, outdir, jobs=jobs, scheduler=scheduler, seed=seed,
                       progress=progress, job_fn=job_fn, validate=validate)
    parts = [f"{result.done} run"]
    if result.skipped:
        parts.append(f"{result.skipped} already complete")
    if result.failed:
        parts.append(f"{result.failed} failed")
    if progress:  # -q: no closing line either
        click.echo(f"sweep: {result.total} jobs ({', '.join(parts)}) in {result.seconds:.1f} s; "
                   f"table: {result.summary_csv} (fastmap sweep-report {result.outdir})", err=True)
    sys.stderr.flush()
    if result.failed:
        first = next(r for r in result.rows if r["status"] == "failed")
        raise UserError(result.outdir, f"{result.failed} of {result.total} jobs failed (first: {first['job_id']}: "
                                       f"{first['error']}); rerun the same command to retry them")
    return result
