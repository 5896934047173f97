"""Where sweep jobs run: a local process pool or a Dask distributed cluster.

Both backends offer the same three calls, so the runner has one code path:

- ``submit(fn, *args) -> future`` (a ``concurrent.futures.Future`` or a ``distributed.Future``;
  both have ``result()`` and ``add_done_callback()``);
- ``worker_death(exc) -> str | None``: a one-line description if ``exc`` (raised by
  ``future.result()``) means the worker process died, else None;
- ``close(cancel)``.

The local pool is J single-process ``ProcessPoolExecutor`` s driven by J threads. A plain
J-process pool would do the same work, but when one of its processes dies it breaks as a
whole and kills every job in flight; with one process per executor, a death fails exactly
the job that was running there, and that slot starts a fresh process for the next job.
Worker processes start with the ``spawn`` method (no fork of a threaded parent) and are
reused across jobs, so numba compiles (or loads its cache) once per worker; each exits when
its parent dies (``watchdog.exit_with_parent``), even of SIGKILL.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
import queue
import signal
import threading
import time
import uuid
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Callable

from fastmap_cli.errors import UserError
from fastmap_cli.sweep.watchdog import exit_with_parent


class WorkerDied(Exception):
    """The process running a job died (killed, out of memory, crashed in native code)."""


class LocalPool:
    """``workers`` worker processes on this machine (default: the number of cores)."""

    name = "local"

    def __init__(self, workers: int | None = None):
        self.workers = int(workers or os.cpu_count() or 1)
        if self.workers < 1:
            raise UserError("--jobs", f"must be at least 1, got {self.workers}")
        # last in, first out: a free warm worker is reused before an unstarted one is spawned
        self._slots: queue.LifoQueue[_Slot] = queue.LifoQueue()
        self._all_slots = [_Slot() for _ in range(self.workers)]
        for s in self._all_slots:
            self._slots.put(s)
        self._threads = cf.ThreadPoolExecutor(self.workers, thread_name_prefix="fastmap-sweep")
        self._closing = threading.Event()

    def describe(self) -> str:
        return f"{self.workers} local worker process{'es' if self.workers != 1 else ''}"

    def submit(self, fn: Callable, *args: Any) -> cf.Future:
        return self._threads.submit(self._run, fn, args)

    def _run(self, fn: Callable, args: tuple) -> Any:
        if self._closing.is_set():
            raise cf.CancelledError()
        slot = self._slots.get()
        try:
            return slot.run(fn, args)
        finally:
            self._slots.put(slot)

    def worker_death(self, exc: BaseException) -> str | None:
        return str(exc) if isinstance(exc, WorkerDied) else None

    def close(self, cancel: bool = False) -> None:
        if cancel:
            self._closing.set()
            self._threads.shutdown(wait=False, cancel_futures=True)
            for s in self._all_slots:
                s.kill()
        self._threads.shutdown(wait=True)
        for s in self._all_slots:
            s.close()


class _Slot:
    """One worker process (a single-process ProcessPoolExecutor), restarted after a death."""

    def __init__(self):
        self._executor: cf.ProcessPoolExecutor | None = None
        self._process = None  # multiprocessing.Process of the current worker, for its exit code
        self._killed = False
        self._lock = threading.Lock()

    def run(self, fn: Callable, args: tuple) -> Any:
        with self._lock:  # start + submit + capture under the lock, so kill() cannot miss a process
            if self._killed:
                raise cf.CancelledError()
            if self._executor is None:
                self._executor = cf.ProcessPoolExecutor(1, mp_context=mp.get_context("spawn"),
                                                        initializer=exit_with_parent, initargs=(os.getpid(),))
                self._process = None
            executor = self._executor
            future = executor.submit(fn, *args)
            if self._process is None:
                # the worker process exists once a task is submitted; keep it to read its exit code
                procs = list(getattr(executor, "_processes", {}).values())
                self._process = procs[0] if procs else None
            process = self._process
        try:
            return future.result()
        except BrokenProcessPool as exc:
            how = _how_it_died(process)
            self._discard(executor)
            raise WorkerDied(f"worker process died ({how}) while running the job") from exc

    def _discard(self, executor: cf.ProcessPoolExecutor) -> None:
        with self._lock:
            if self._executor is executor:
                self._executor = None
                self._process = None
        executor.shutdown(wait=False, cancel_futures=True)

    def kill(self) -> None:
        """Stop the worker now (Ctrl-C): its job fails, no new one starts in this slot."""
        with self._lock:
            self._killed = True
            p = self._process
        if p is not None and p.is_alive():
            p.kill()

    def close(self) -> None:
        with self._lock:
            executor, self._executor, self._process = self._executor, None, None
        if executor is not None:
            executor.shutdown(wait=True, cancel_futures=True)


def _how_it_died(process) -> str:
    if process is None:
        return "exit status unknown"
    process.join(timeout=5)
    code = process.exitcode
    # the executor's own thread may be reaping the same child: its status shows up a moment later
    deadline = time.monotonic() + 2.0
    while code is None and time.monotonic() < deadline:
        time.sleep(0.01)
        code = process.exitcode
    if code is None:
        return "exit status unknown"
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit status {code}"


class DaskCluster:
    """An existing Dask distributed scheduler (``tcp://host:8786``), the ``cluster`` extra.

    The workers must import fastmap and see the logs and the output folder at the same
    absolute paths (a shared file system). Run workers with one thread each
    (``dask worker --nthreads 1``) so a job's peak memory is its own.
    """

    name = "dask"

    def __init__(self, address: str):
        try:
            from distributed import Client
        except ImportError:
            raise UserError("--scheduler", "needs Dask distributed: pip install 'fastmap[cluster]'") from None
        try:
            self.client = Client(address, timeout=15, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise UserError("--scheduler", f"cannot connect to {address}: {' '.join(str(exc).split())}") from None
        self.address = address
        self._futures: list = []
        self._token = uuid.uuid4().hex[:8]

    def describe(self) -> str:
        try:
            n = len(self.client.scheduler_info().get("workers", {}))
        except Exception:  # noqa: BLE001 - only for the progress line
            n = "?"
        return f"Dask cluster {self.address} ({n} workers)"

    def submit(self, fn: Callable, *args: Any):
        job_id = args[1]["job_id"] if len(args) > 1 and isinstance(args[1], dict) else "job"
        # retries=0: a job that raises is already caught in execute_job; the scheduler itself
        # reschedules tasks whose worker died (distributed.scheduler.allowed-failures times).
        f = self.client.submit(fn, *args, key=f"fastmap-{job_id}-{self._token}", pure=False, retries=0)
        self._futures.append(f)
        return f

    def worker_death(self, exc: BaseException) -> str | None:
        from distributed.scheduler import KilledWorker

        if isinstance(exc, KilledWorker):
            return f"worker process died while running the job ({' '.join(str(exc).split())[:300]})"
        return None

    def close(self, cancel: bool = False) -> None:
        try:
            if cancel:
                self.client.cancel([f for f in self._futures if not f.done()], force=True)
        finally:
            self.client.close()


def make_backend(jobs: int | None, scheduler: str | None, n_jobs: int | None = None):
    """The local pool (``jobs`` workers, no more than ``n_jobs``), or the Dask cluster at
    ``scheduler`` if given."""
    if scheduler:
        if not str(scheduler).startswith(("tcp://", "tls://", "inproc://", "ws://", "wss://", "ucx://")):
            raise UserError("--scheduler", f"{scheduler!r} is not a scheduler address (e.g. tcp://host:8786)")
        return DaskCluster(str(scheduler))
    if jobs is not None and int(jobs) < 1:
        raise UserError("--jobs", f"must be at least 1, got {jobs}")
    workers = int(jobs or os.cpu_count() or 1)
    return LocalPool(min(workers, n_jobs) if n_jobs else workers)
