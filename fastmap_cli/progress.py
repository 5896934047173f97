"""The one live status line of fastmap's commands (stderr by default).

On a terminal the line is redrawn in place, at most every ``every_s`` seconds; otherwise
(a log file, a pipe) it is printed as a plain line at most every ``log_every_s`` seconds
(``None``: not at all), so logs stay readable. :meth:`StatusLine.show` always writes.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

CLEAR_LINE = "\r\x1b[2K"


class StatusLine:
    """A throttled progress line: ``update(text)`` now and then, ``end()`` or ``clear()`` at the end."""

    def __init__(self, stream: TextIO | None = None, *, every_s: float = 0.25, log_every_s: float | None = 5.0):
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.interval = every_s if self.tty else log_every_s
        self._last = -float("inf")
        self.drawn = False  # a line stands on the terminal, not yet ended
        self.printed = False  # anything was written

    def due(self) -> bool:
        """True when the throttle would let the next :meth:`update` through."""
        return self.interval is not None and time.monotonic() - self._last >= self.interval

    def update(self, text: str, *, force: bool = False) -> None:
        """Show ``text`` if the line is due (or ``force``)."""
        if force or self.due():
            self.show(text)

    def show(self, text: str) -> None:
        """Show ``text`` now: redrawn in place on a terminal, a line of its own elsewhere."""
        self._last = time.monotonic()
        self.stream.write(CLEAR_LINE + text if self.tty else text + "\n")
        self.stream.flush()
        self.drawn = self.tty
        self.printed = True

    def message(self, text: str) -> None:
        """A line of its own above the status line."""
        self.stream.write((CLEAR_LINE if self.drawn else "") + text + "\n")
        self.stream.flush()
        self.drawn = False

    def end(self) -> None:
        """Leave the last status on the terminal and move below it."""
        if self.drawn:
            self.stream.write("\n")
            self.stream.flush()
        self.drawn = False

    def clear(self) -> None:
        """Erase the status line from the terminal."""
        if self.drawn:
            self.stream.write(CLEAR_LINE)
            self.stream.flush()
        self.drawn = False
