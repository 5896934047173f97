"""The sweep's progress bar on stderr: jobs done/total, failures, and the time left.

On a terminal the bar is redrawn in place (at most a few times a second); otherwise one
line is printed per finished job, so a log file stays readable.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TextIO

from fastmap_cli.progress import StatusLine


@dataclass(frozen=True)
class SweepProgress:
    """A snapshot of a running sweep. Times in seconds."""

    total: int
    skipped: int  # complete from an earlier run
    done: int  # finished in this run, successfully
    failed: int
    elapsed: float
    last_job: str = ""  # id of the job that just finished ("" for a timer tick)
    last_status: str = ""

    @property
    def finished(self) -> int:
        return self.skipped + self.done + self.failed

    @property
    def eta(self) -> float | None:
        """Estimated seconds left: the mean time per job finished in this run so far (which
        already accounts for the parallelism) times the jobs left; None before the first."""
        ran = self.done + self.failed
        left = self.total - self.finished
        if left == 0:
            return 0.0
        if ran == 0 or self.elapsed <= 0:
            return None
        return self.elapsed / ran * left


def format_duration(seconds: float | None) -> str:
    if seconds is None:
        return "--:--"
    s = int(round(seconds))
    h, rem = divmod(s, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


class ProgressBar:
    """Callable progress sink for :func:`fastmap_cli.sweep.runner.run_sweep`."""

    def __init__(self, stream: TextIO | None = None, width: int = 28, min_interval: float = 0.25):
        self.line = StatusLine(stream, every_s=min_interval, log_every_s=None)
        self.width = width

    def message(self, text: str) -> None:
        """A line above the bar (e.g. which backend runs the jobs)."""
        self.line.message(text)

    def __call__(self, p: SweepProgress) -> None:
        text = self.render(p)
        if self.line.tty:
            self.line.update(text, force=bool(p.last_job) or p.finished == p.total)
        elif p.last_job:
            self.line.show(f"{text}  {p.last_job}: {p.last_status}")

    def close(self) -> None:
        self.line.end()

    def render(self, p: SweepProgress) -> str:
        frac = p.finished / p.total if p.total else 1.0
        fill = int(round(frac * self.width))
        bar = "#" * fill + "-" * (self.width - fill)
        extra = []
        if p.skipped:
            extra.append(f"{p.skipped} already complete")
        if p.failed:
            extra.append(f"{p.failed} failed")
        tail = f" ({', '.join(extra)})" if extra else ""
        return (f"sweep [{bar}] {p.finished}/{p.total} jobs{tail}  "
                f"elapsed {format_duration(p.elapsed)}  left {format_duration(p.eta)}")
