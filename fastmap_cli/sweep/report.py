"""Reading a sweep back: the summary table sorted by a metric, and a PNG plot.

The plot has two panels against the particle count: the trajectory error (ATE, m) and the
time per filter iteration (s), one line per combination of the other swept parameters
(and per log), so the thesis's trade-off -- more particles, better maps, slower -- is one
picture.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Sequence

from fastmap_cli import atomic
from fastmap_cli.errors import UserError
from fastmap_cli.sweep.summary import iter_numeric

ITERATION_SECONDS_KEYS = ("seconds_per_iteration_mean", "seconds_per_iteration")
ATE_KEYS = ("ate_m",)


def swept_names(sweep: dict[str, Any], rows: Sequence[dict[str, Any]]) -> list[str]:
    """The parameters that vary (in axis order), plus ``log`` first if there are several logs."""
    names = [k for k, v in (sweep.get("axes") or {}).items() if len(v) > 1]
    if len({r.get("log") for r in rows}) > 1:
        names.insert(0, "log")
    return names


def sort_rows(rows: Sequence[dict[str, Any]], key: str, columns: Sequence[str],
              descending: bool = False) -> list[dict[str, Any]]:
    """Rows sorted by column ``key``: numbers numerically, text as text; missing values last."""
    if key not in columns:
        raise UserError("--sort", f"no column {key!r} in this sweep (columns: {', '.join(columns)})")
    nums = iter_numeric(rows, key)
    present = [(n, r) for n, r in zip(nums, rows) if n is not None]
    if present and len(present) >= sum(r.get(key) not in (None, "") for r in rows):
        missing = [r for n, r in zip(nums, rows) if n is None]
        ordered = [r for _, r in sorted(present, key=lambda t: t[0], reverse=descending)]
        return ordered + missing
    keyed = [(str(r.get(key)), r) for r in rows if r.get(key) not in (None, "")]
    missing = [r for r in rows if r.get(key) in (None, "")]
    return [r for _, r in sorted(keyed, key=lambda t: t[0], reverse=descending)] + missing


TABLE_METRICS = ("ate_m", "dead_reckoning_ate_m", "final_pose_error_m", "map_f1", "iterations",
                 "seconds_per_iteration_mean")
"""The metrics the table shows by default when the runs report them (``--columns`` for others)."""


def default_columns(columns: Sequence[str], rows: Sequence[dict[str, Any]], sweep: dict[str, Any],
                    sort_key: str | None = None) -> list[str]:
    """What the table shows by default: the swept parameters, status, the main metrics (all
    of them if none of :data:`TABLE_METRICS` is there), the sort column, seconds, peak memory
    and the error (if any job failed); not fixed parameters, ids or paths."""
    params_end = columns.index("seed") if "seed" in columns else 3
    metrics = [c for c in columns[params_end + 1:]
               if c not in ("seconds", "peak_memory_mb", "worker", "log_path", "error")]
    main = [c for c in TABLE_METRICS if c in metrics]
    metrics = main or metrics
    if sort_key and sort_key not in metrics and sort_key in columns:
        metrics = metrics + [sort_key]
    shown = swept_names(sweep, rows) or ["log"]
    shown += ["status"] + metrics + ["seconds", "peak_memory_mb"]
    if any(r.get("error") for r in rows):
        shown.append("error")
    return [c for c in dict.fromkeys(shown) if c in columns]


def format_table(rows: Sequence[dict[str, Any]], columns: Sequence[str], max_width: int = 60) -> str:
    """A plain aligned text table (numbers right-aligned, 4 significant digits)."""
    cells = [[_cell(r.get(c), max_width) for c in columns] for r in rows]
    widths = [max([len(c)] + [len(row[i]) for row in cells]) for i, c in enumerate(columns)]
    numeric = [all(_is_num(r.get(c)) or r.get(c) is None for r in rows) for c in columns]

    def line(values):
        return "  ".join(v.rjust(w) if num else v.ljust(w) for v, w, num in zip(values, widths, numeric)).rstrip()

    out = [line(columns), line(["-" * w for w in widths])]
    out += [line(row) for row in cells]
    return "\n".join(out)


def iteration_seconds(row: dict[str, Any]) -> float | None:
    """Seconds per filter iteration of a row: a metric if the run reports one, else
    the job's seconds divided by its iteration count, if known."""
    for k in ITERATION_SECONDS_KEYS:
        v = iter_numeric([row], k)[0]
        if v is not None:
            return v
    secs, its = iter_numeric([row], "seconds")[0], iter_numeric([row], "iterations")[0]
    if secs is not None and its:
        return secs / its
    return None


def ate(row: dict[str, Any]) -> float | None:
    for k in ATE_KEYS:
        v = iter_numeric([row], k)[0]
        if v is not None:
            return v
    return None


def plot_sweep(rows: Sequence[dict[str, Any]], sweep: dict[str, Any], path: str | os.PathLike,
               x: str = "particles") -> Path:
    """Write the two-panel PNG (ATE and seconds per iteration against ``x``) to ``path``."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise UserError("--plot", "needs matplotlib: pip install matplotlib") from None
    done = [r for r in rows if r.get("status") == "done" and iter_numeric([r], x)[0] is not None]
    if not done:
        raise UserError("--plot", f"no complete job with a value for {x!r} to plot")
    group_by = [n for n in swept_names(sweep, rows) if n != x]
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for r in done:
        groups.setdefault(tuple(r.get(n) for n in group_by), []).append(r)

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    panels = ((axes[0], ate, "ATE (m)", "trajectory error"),
              (axes[1], iteration_seconds, "seconds per iteration (s)", "filter speed"))
    xs_all = [iter_numeric([r], x)[0] for r in done]
    log_x = min(xs_all) > 0 and max(xs_all) / min(xs_all) >= 10
    for ax, fn, ylabel, title in panels:
        plotted = False
        for key, grp in sorted(groups.items(), key=lambda kv: tuple(str(k) for k in kv[0])):
            pts = sorted((iter_numeric([r], x)[0], fn(r)) for r in grp)
            pts = [(a, b) for a, b in pts if b is not None]
            if not pts:
                continue
            label = ", ".join(f"{n}={v}" for n, v in zip(group_by, key)) or None
            ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", label=label)
            plotted = True
        if log_x:
            ax.set_xscale("log")
        ys = [y for line in ax.get_lines() for y in line.get_ydata() if y > 0]
        if fn is iteration_seconds and ys and max(ys) / min(ys) >= 20:
            ax.set_yscale("log")  # time grows with the particle count: a log scale keeps the small ones visible
        ax.set_xlabel(x)
        ax.set_ylabel(ylabel)
        ax.set_title(title if plotted else f"{title}: no data")
        ax.grid(True, alpha=0.3)
        if plotted and group_by:
            ax.legend(fontsize=8)
    path = Path(path)
    try:
        with atomic.replacing(path) as tmp:
            fig.savefig(tmp, dpi=110, format="png")
    finally:
        plt.close(fig)
    return path


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _cell(v: Any, max_width: int) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if not math.isfinite(v):
            return str(v)
        return f"{v:.4g}"
    s = str(v)
    return s if len(s) <= max_width else s[: max_width - 3] + "..."


__all__ = ["default_columns", "format_table", "iteration_seconds", "plot_sweep", "sort_rows",
           "swept_names"]
