"""The sweep's summary table: ``summary.csv`` and ``summary.json``, one row per job.

Columns: ``job_id``, ``log``, ``status`` ("done" | "failed" | "pending"), every parameter
(swept axes first, in the order given, then fixed ones, then ``seed``), every metric
(flattened with dots: ``{"ate": {"mean_m": ..}}`` -> ``ate.mean_m``), ``seconds`` (wall
time of the job), ``peak_memory_mb`` (MiB, the job's own peak in its worker process),
``worker``, ``log_path``, ``error``. A metric that only repeats an input (``particles``,
``seed``, ``log``) is not repeated; one that clashes with a column but differs is kept as
``metrics.<name>``.
Both files are written to a temporary name and renamed, so a reader never sees half a table.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from pathlib import Path
from typing import Any, Iterable, Sequence

from fastmap_cli import atomic
from fastmap_cli.errors import UserError
from fastmap_cli.jsonfile import write_json
from fastmap_cli.sweep.spec import Job, SweepGrid

SUMMARY_CSV = "summary.csv"
SUMMARY_JSON = "summary.json"
FORMAT = "fastmap.sweep_summary"
VERSION = 1

HEAD = ("job_id", "log", "status")
TAIL = ("seconds", "peak_memory_mb", "worker", "log_path", "error")
MEASURED = ("seconds", "peak_memory_mb", "worker")
"""Columns that are measurements of the run, not results: they differ between reruns."""


def flatten(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested dicts -> one level with dotted keys; other values unchanged."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def build_rows(jobs: Sequence[Job], records: Sequence[dict[str, Any] | None],
               grid: SweepGrid) -> tuple[list[str], list[dict[str, Any]]]:
    """(columns, rows) for the jobs in grid order; a missing record is a "pending" row."""
    param_names = list(grid.axes) + [k for k in grid.fixed if k not in grid.axes]
    for job in jobs:
        for k in job.params:
            if k not in param_names and k != "seed":
                param_names.append(k)
    param_names.append("seed")
    reserved = set(HEAD) | set(TAIL) | set(param_names)

    metric_names: list[str] = []
    rows = []
    for job, rec in zip(jobs, records):
        row: dict[str, Any] = {"job_id": job.job_id, "log": job.log,
                               "status": rec.get("status", "failed") if rec else "pending"}
        for k in param_names:
            row[k] = job.params.get(k)
        metrics = flatten(rec.get("metrics") or {}) if rec else {}
        for k, v in metrics.items():
            if k in reserved and _echo(k, v, row, job):
                continue  # the run repeating its input (particles, seed, log, ...): one column is enough
            name = f"metrics.{k}" if k in reserved else k
            if name not in metric_names:
                metric_names.append(name)
            row[name] = v
        row["seconds"] = rec.get("seconds") if rec else None
        row["peak_memory_mb"] = rec.get("peak_memory_mb") if rec else None
        row["worker"] = rec.get("worker", "") if rec else ""
        row["log_path"] = job.log_path
        row["error"] = rec.get("error", "") if rec else ""
        rows.append(row)
    columns = list(HEAD) + param_names + sorted(metric_names) + list(TAIL)
    for row in rows:
        for c in columns:
            row.setdefault(c, None)
    return columns, [{c: row[c] for c in columns} for row in rows]


def _echo(key: str, value: Any, row: dict[str, Any], job: Job) -> bool:
    if key == "log":
        return value in (job.log, job.log_path) or os.path.abspath(str(value)) == job.log_path
    return key in row and row[key] == value


def write_summary(outdir: str | os.PathLike, columns: list[str], rows: list[dict[str, Any]],
                  sweep: dict[str, Any]) -> tuple[Path, Path]:
    """Write ``summary.csv`` and ``summary.json`` into ``outdir`` atomically; returns their paths."""
    outdir = Path(outdir)
    csv_path, json_path = outdir / SUMMARY_CSV, outdir / SUMMARY_JSON
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for row in rows:
        w.writerow([_csv_cell(row.get(c)) for c in columns])
    atomic.write_text(csv_path, buf.getvalue())
    write_json(json_path, {"format": FORMAT, "version": VERSION, "sweep": sweep, "columns": columns, "rows": rows})
    return csv_path, json_path


def read_summary(path: str | os.PathLike) -> tuple[list[str], list[dict[str, Any]], dict[str, Any]]:
    """(columns, rows, sweep) from a sweep folder or its ``summary.json``; UserError if unusable."""
    path = Path(path)
    if path.is_dir():
        path = path / SUMMARY_JSON
    if not path.exists():
        raise UserError(path, "no such file (is this a sweep folder? "
                              "`fastmap slam ... -o DIR` writes DIR/summary.json)")
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise UserError(path, f"not a readable sweep summary ({' '.join(str(exc).split())})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT or not isinstance(doc.get("rows"), list):
        raise UserError(path, "not a fastmap sweep summary")
    columns = [str(c) for c in doc.get("columns") or []]
    rows = [r for r in doc["rows"] if isinstance(r, dict)]
    return columns, rows, doc.get("sweep") or {}


def _csv_cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ("nan" if math.isnan(v) else ("inf" if v > 0 else "-inf"))
    if isinstance(v, (list, tuple, dict)):
        return json.dumps(v, separators=(",", ":"))
    return str(v)


def iter_numeric(rows: Iterable[dict[str, Any]], key: str) -> list[float | None]:
    """The ``key`` column as floats (None where missing or not a finite number)."""
    out = []
    for r in rows:
        v = r.get(key)
        out.append(float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) else None)
    return out
