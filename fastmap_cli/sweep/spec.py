"""What a sweep runs: value lists from the command line, the grid of jobs, stable job ids.

``--particles 10,100,1000 --resolution 0.05,0.1 --set motion.translation_noise=0.03,0.05``
becomes a :class:`SweepGrid` (one axis per option, in the order given, plus fixed
parameters); :func:`expand_jobs` crosses it with the logs into :class:`Job` s. A job's id
depends only on its own log and parameters (never on its position in the grid), so adding
values to a sweep and rerunning it reuses every job already complete.
"""

from __future__ import annotations

import itertools
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

from fastmap_cli.errors import UserError
from fastmap_cli.sweep.seeds import derive_seed, short_digest

Scalar = int | float | str | bool | None

_KEY_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")
_INT_RE = re.compile(r"^[+-]?\d+$")
RESERVED_KEYS = ("seed",)
"""Parameters a sweep sets itself: each job's ``seed`` derives from the sweep seed."""


@dataclass(frozen=True)
class SweepGrid:
    """The parameter grid of a sweep.

    ``axes``: parameter name -> tuple of values (one job per combination, in axis order);
    ``fixed``: parameters every job shares (e.g. ``prior``). Names are the SLAM parameter
    names: ``particles``, ``resolution`` and dotted overrides such as ``motion.translation_noise``.
    """

    axes: dict[str, tuple[Scalar, ...]] = field(default_factory=dict)
    fixed: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        for name in self.axes:
            if name in self.fixed:
                raise UserError(name, "is both swept and fixed")
            if name in RESERVED_KEYS:
                raise UserError(name, "cannot be swept: each job's seed derives from --seed")
        if "seed" in self.fixed:
            raise UserError("seed", "is the sweep seed (run_sweep(seed=...)), not a fixed parameter")

    def n_combinations(self) -> int:
        return math.prod(len(v) for v in self.axes.values())

    def is_sweep(self, n_logs: int) -> bool:
        """True if this asks for more than one job (more than one log or any list)."""
        return n_logs > 1 or any(len(v) > 1 for v in self.axes.values())

    def combinations(self) -> list[dict[str, Any]]:
        """Every parameter set, fixed parameters first, then the axes in order."""
        names = list(self.axes)
        out = []
        for values in itertools.product(*(self.axes[n] for n in names)):
            params = dict(self.fixed)
            params.update(zip(names, values))
            out.append(params)
        return out


@dataclass(frozen=True)
class Job:
    """One SLAM run of a sweep.

    ``log``: the log's short key (shortest trailing path that tells the sweep's logs apart);
    ``log_path``: absolute path; ``params``: every parameter including the derived ``seed``.
    """

    index: int
    job_id: str
    log: str
    log_path: str
    params: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        return {"index": self.index, "job_id": self.job_id, "log": self.log, "log_path": self.log_path,
                "params": dict(self.params)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Job":
        return cls(int(d["index"]), str(d["job_id"]), str(d["log"]), str(d["log_path"]), dict(d["params"]))


# ---------------------------------------------------------------------------------------------
# value lists


def _split(option: str, text: str) -> list[str]:
    text = str(text).strip()
    if not text:
        raise UserError(option, "needs at least one value")
    parts = [p.strip() for p in text.split(",")]
    if any(p == "" for p in parts):
        raise UserError(option, f"empty value in list {text!r} (write values separated by commas: 10,100,1000)")
    return parts


def _no_repeats(option: str, parts: list[str], values: list[Scalar]) -> tuple[Scalar, ...]:
    seen: dict[Any, str] = {}
    for part, value in zip(parts, values):
        kind = type(value).__name__ if isinstance(value, bool) else "n" if isinstance(value, (int, float)) else "s"
        key = (kind, value)
        if key in seen:
            raise UserError(option, f"value {part!r} repeats {seen[key]!r}")
        seen[key] = part
    return tuple(values)


def parse_int_list(option: str, text: str, minimum: int | None = None) -> tuple[int, ...]:
    """``"10,100,1000"`` -> ``(10, 100, 1000)``; UserError naming ``option`` on any bad item."""
    parts = _split(option, text)
    values = []
    for p in parts:
        if not _INT_RE.match(p):
            raise UserError(option, f"{p!r} is not a whole number (expected e.g. 10,100,1000)")
        v = int(p)
        if minimum is not None and v < minimum:
            raise UserError(option, f"{p} is below the minimum {minimum}")
        values.append(v)
    return _no_repeats(option, parts, values)


def parse_float_list(option: str, text: str, positive: bool = False) -> tuple[float, ...]:
    """``"0.05,0.1"`` -> ``(0.05, 0.1)``; UserError naming ``option`` on any bad item."""
    parts = _split(option, text)
    values = []
    for p in parts:
        v = _as_float(p)
        if v is None:
            raise UserError(option, f"{p!r} is not a number (expected e.g. 0.05,0.1)")
        if positive and v <= 0:
            raise UserError(option, f"{p} must be greater than 0")
        values.append(v)
    return _no_repeats(option, parts, values)


def parse_scalar(text: str) -> Scalar:
    """One ``--set`` value: an int, a finite float, true/false, null/none, or else the text."""
    t = text.strip()
    if _INT_RE.match(t):
        return int(t)
    f = _as_float(t)
    if f is not None:
        return f
    low = t.lower()
    if low in ("true", "false"):
        return low == "true"
    if low in ("null", "none"):
        return None
    return t


def parse_set(text: str, option: str = "--set") -> tuple[str, tuple[Scalar, ...]]:
    """``"motion.translation_noise=0.03,0.05"`` -> ``("motion.translation_noise", (0.03, 0.05))``."""
    if "=" not in text:
        raise UserError(option, f"{text!r} is not KEY=VALUE[,VALUE...] (e.g. motion.translation_noise=0.03,0.05)")
    key, _, values = text.partition("=")
    key = key.strip()
    if not _KEY_RE.match(key):
        raise UserError(option, f"{key!r} is not a parameter name "
                                "(letters, digits, _ and dots, e.g. motion.translation_noise)")
    if key in RESERVED_KEYS:
        raise UserError(option, f"{key!r} cannot be set per job: each job's seed derives from --seed")
    opt = f"{option} {key}"
    parts = _split(opt, values)
    return key, _no_repeats(opt, parts, [parse_scalar(p) for p in parts])


def _as_float(text: str) -> float | None:
    try:
        v = float(text)
    except ValueError:
        return None
    return v if math.isfinite(v) else None


# ---------------------------------------------------------------------------------------------
# jobs


def log_keys(paths: Sequence[str | os.PathLike]) -> list[str]:
    """Short, distinct names for logs: the shortest trailing part of each path that is unique.

    ``["a/run.mcap", "b/run.mcap", "c/x.mcap"]`` -> ``["a/run.mcap", "b/run.mcap", "x.mcap"]``.
    The key (not the full path) enters job ids and seeds, so a sweep can be resumed from
    another working directory or after moving the logs together.
    """
    parts = [Path(os.path.abspath(p)).parts for p in paths]
    if len(set(parts)) != len(parts):
        dup = next(p for p in paths if parts.count(Path(os.path.abspath(p)).parts) > 1)
        raise UserError(dup, "is given more than once")
    depth = [1] * len(parts)
    while True:
        keys = ["/".join(p[-d:]) for p, d in zip(parts, depth)]
        clash = {k for k in keys if keys.count(k) > 1}
        if not clash:
            return keys
        for i, k in enumerate(keys):
            if k in clash:
                depth[i] += 1


def job_id_for(log_key: str, params: dict[str, Any]) -> str:
    """A readable, filesystem-safe, stable id: ``<log>-p<particles>-r<resolution>-<digest>``.

    The digest covers the log key and every parameter (seed included), so two jobs share
    an id only if they are the same job.
    """
    stem = log_key[:-5] if log_key.endswith(".mcap") else log_key
    pieces = [stem]
    if "particles" in params:
        pieces.append(f"p{params['particles']}")
    if "resolution" in params:
        pieces.append(f"r{params['resolution']}")
    safe = [re.sub(r"[^A-Za-z0-9.]+", "_", piece).strip("._") for piece in pieces]
    readable = "-".join(p for p in safe if p)[:80] or "job"
    return f"{readable}-{short_digest({'log': log_key, 'params': params})}"


def expand_jobs(logs: Sequence[str | os.PathLike], grid: SweepGrid, sweep_seed: int) -> list[Job]:
    """Cross the logs with the grid: logs outermost, then the axes in their order."""
    if not logs:
        raise UserError("LOG", "a sweep needs at least one log")
    keys = log_keys(logs)
    jobs: list[Job] = []
    for log, key in zip(logs, keys):
        for params in grid.combinations():
            params = dict(params)
            params["seed"] = derive_seed(sweep_seed, key, params)
            jobs.append(Job(len(jobs), job_id_for(key, params), key, os.path.abspath(log), params))
    return jobs
