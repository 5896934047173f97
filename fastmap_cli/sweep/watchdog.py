"""Sweep workers end with their parent: a pool initializer that watches ``os.getppid()``.

A worker blocked on the pool's call queue never notices that the main process was killed
(SIGKILL runs no clean-up), and would live on for good holding its memory. The watchdog
thread polls the parent pid every ``period_s`` seconds and ends the worker when it changes.
"""

from __future__ import annotations

import os
import threading
import time

EXIT_STATUS = 3  # the worker's exit status when it ends because its parent is gone


def exit_with_parent(parent_pid: int, period_s: float = 1.0) -> None:
    """Start a daemon thread that ends this process once ``parent_pid`` is no longer its parent."""

    def watch() -> None:
        while True:
            time.sleep(period_s)
            if os.getppid() != parent_pid:
                os._exit(EXIT_STATUS)

    threading.Thread(target=watch, name="fastmap-parent-watch", daemon=True).start()
