"""Run a sweep: every job of the grid, on the local pool or a Dask cluster, with resume.

One code path for both backends: jobs go out with ``backend.submit``, come back through
done-callbacks into one queue, and every outcome (a record, an exception, a dead worker)
becomes a row of the summary. A job whose folder holds a complete ``done.json`` for the
same parameters is not run again, so rerunning an interrupted or partly failed sweep
runs only what is missing.
"""

from __future__ import annotations

import os
import queue
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

from fastmap_cli import __version__
from fastmap_cli.errors import UserError
from fastmap_cli.jsonfile import write_json
from fastmap_cli.sweep.backends import make_backend
from fastmap_cli.sweep.job import FAILED, JobFn, error_line, execute_job, read_done
from fastmap_cli.sweep.progress import ProgressBar, SweepProgress
from fastmap_cli.sweep.spec import Job, SweepGrid, expand_jobs
from fastmap_cli.sweep.summary import build_rows, write_summary

SUMMARY_EVERY_S = 2.0  # rewrite the summary at most this often while jobs finish


@dataclass
class SweepResult:
    """What a sweep produced. ``rows``/``columns``: the summary table."""

    outdir: Path
    columns: list[str]
    rows: list[dict[str, Any]]
    skipped: int  # complete from an earlier run
    done: int  # run now, successfully
    failed: int
    summary_csv: Path
    summary_json: Path
    seconds: float

    @property
    def total(self) -> int:
        return len(self.rows)


def run_sweep(logs: Sequence[str | os.PathLike], grid: SweepGrid, outdir: str | os.PathLike, *,
              jobs: int | None = None, scheduler: str | None = None, seed: int = 0,
              progress: Callable[[SweepProgress], None] | bool | None = None,
              job_fn: JobFn | None = None,
              validate: Callable[[dict[str, Any]], None] | None = None) -> SweepResult:
    """Run every combination of ``logs`` and ``grid`` into ``outdir/<job-id>/``.

    ``jobs``: local worker processes (default: the number of cores); ``scheduler``: a Dask
    scheduler address, instead of the local pool; ``seed``: the sweep seed, from which every
    job's seed derives; ``progress``: a callable taking :class:`SweepProgress` snapshots, or
    True for the default bar on stderr; ``job_fn``: the job callable (default: ``run_slam``),
    importable by name; ``validate``: called with every job's parameters before any job
    starts, raises UserError on bad ones. Writes ``outdir/summary.csv`` and
    ``outdir/summary.json`` (also while running, so an interrupted sweep keeps its table).
    A failed job does not raise: it is a row with status "failed" and its error.
    """
    t_start = time.monotonic()
    job_list = expand_jobs(logs, grid, seed)
    for job in job_list:
        if not os.path.isfile(job.log_path):
            raise UserError(job.log_path, "no such log file")
    if validate is not None:
        for job in job_list:
            validate(dict(job.params))
    outdir = Path(outdir)
    if outdir.exists() and not outdir.is_dir():
        raise UserError(outdir, "exists and is not a folder")
    records: list[dict[str, Any] | None] = [None] * len(job_list)
    for job in job_list:
        records[job.index] = read_done(outdir / job.job_id, job.to_dict())
    skipped = sum(r is not None for r in records)
    todo = [j for j in job_list if records[j.index] is None]
    # connect (or fail: bad --scheduler) before anything is written
    backend = make_backend(jobs, scheduler, len(todo)) if todo else None
    sweep_info = {"seed": int(seed), "logs": [os.path.abspath(log) for log in logs],
                  "axes": {k: list(v) for k, v in grid.axes.items()}, "fixed": dict(grid.fixed),
                  "backend": f"dask {scheduler}" if scheduler else "local", "version": __version__}
    table = _Table(outdir, job_list, records, grid, sweep_info)
    try:
        outdir.mkdir(parents=True, exist_ok=True)
        table.write()
    except OSError as exc:
        if backend is not None:
            backend.close()
        raise UserError(outdir, f"cannot write the sweep folder: {exc.strerror or exc}") from None
    shared_outdir = str(outdir.resolve())  # workers may run in another folder (or on another host)
    sink = _progress_sink(progress)

    done = failed = 0

    def report(last_job: str = "", last_status: str = "") -> None:
        if sink is not None:
            sink(SweepProgress(len(job_list), skipped, done, failed, time.monotonic() - t_start, last_job, last_status))

    if backend is not None:
        if isinstance(sink, ProgressBar):
            sink.message(f"sweep: {len(todo)} of {len(job_list)} jobs to run on {backend.describe()}"
                         + (f" ({skipped} already complete)" if skipped else ""))
        events: queue.SimpleQueue = queue.SimpleQueue()
        cancel = True
        try:
            # biggest jobs first, so the last minutes of a sweep are not one long job on one worker
            for job in sorted(todo, key=_size_hint, reverse=True):
                fut = backend.submit(execute_job, job_fn, job.to_dict(), shared_outdir)
                fut.add_done_callback(lambda f, i=job.index: events.put((i, f)))
            report()
            left = len(todo)
            while left:
                try:
                    index, fut = events.get(timeout=1.0)
                except queue.Empty:
                    report()
                    continue
                left -= 1
                job = job_list[index]
                record = _outcome(backend, fut, job, outdir)
                records[index] = record
                if record["status"] == "done":
                    done += 1
                else:
                    failed += 1
                table.write(throttle=True)
                report(job.job_id, record["status"] if record["status"] == "done" else f"failed: {record['error']}")
            cancel = False
        finally:
            try:
                backend.close(cancel=cancel)
            finally:
                if cancel:  # interrupted: record what is complete on disk; the rest is "pending"
                    for job in todo:
                        if records[job.index] is None:
                            records[job.index] = read_done(outdir / job.job_id, job.to_dict())
                    table.write()
                if isinstance(sink, ProgressBar):
                    sink.close()
    else:
        report()
        if isinstance(sink, ProgressBar):
            sink.close()
    csv_path, json_path = table.write()
    return SweepResult(outdir, table.columns, table.rows, skipped, done, failed, csv_path, json_path,
                       time.monotonic() - t_start)


def _outcome(backend, fut, job: Job, outdir: Path) -> dict[str, Any]:
    """The record of a finished future: its result, or a failed record for an exception."""
    try:
        record = fut.result()
        if isinstance(record, dict) and record.get("job_id") == job.job_id:
            return record
        exc: BaseException = TypeError(f"the worker returned {type(record).__name__} instead of a job record")
    except BaseException as e:  # noqa: BLE001 - a worker's death, CancelledError, a worker's Ctrl-C
        exc = e
    death = backend.worker_death(exc)
    if death is not None:
        # the job may have completed just before its worker died
        complete = read_done(outdir / job.job_id, job.to_dict())
        if complete is not None:
            return complete
    record = {**job.to_dict(), "status": "failed", "metrics": {}, "seconds": None, "peak_memory_mb": None,
              "worker": "", "error": death or error_line(exc)}
    try:
        jobdir = outdir / job.job_id
        jobdir.mkdir(parents=True, exist_ok=True)
        (jobdir / "running.json").unlink(missing_ok=True)
        write_json(jobdir / FAILED, record)
    except OSError:
        pass  # the summary still records the failure
    return record


def _size_hint(job: Job) -> float:
    """A job's expected cost, for ordering only: particles x cells per beam (~1/resolution)."""
    p = job.params.get("particles")
    r = job.params.get("resolution")
    p = float(p) if isinstance(p, (int, float)) and not isinstance(p, bool) else 1.0
    r = float(r) if isinstance(r, (int, float)) and not isinstance(r, bool) and r > 0 else 1.0
    return p / r


class _Table:
    """The summary table, rewritten as records arrive."""

    def __init__(self, outdir: Path, jobs: list[Job], records: list, grid: SweepGrid, sweep: dict):
        self.outdir, self.jobs, self.records, self.grid, self.sweep = outdir, jobs, records, grid, sweep
        self.columns: list[str] = []
        self.rows: list[dict[str, Any]] = []
        self._last = 0.0

    def write(self, throttle: bool = False):
        now = time.monotonic()
        if throttle and now - self._last < SUMMARY_EVERY_S:
            return None
        self._last = now
        self.columns, self.rows = build_rows(self.jobs, self.records, self.grid)
        return write_summary(self.outdir, self.columns, self.rows, self.sweep)


def _progress_sink(progress):
    if progress is True:
        return ProgressBar()
    if progress in (None, False):
        return None
    return progress
