"""The online SLAM job: the offline filter loop over iterations made while the log is written.

``run_online(source, log_path, params, outdir, ...)`` is ``slam.run.run_slam`` for a log being
recorded: the same map, filter, random streams and ``ResultWriter`` (``live``: result.mcap is
written in place and flushed after every iteration), fed by an :class:`IterationBuilder` over
``source`` (a ``FeedReceiver`` or a ``FileTail``). Every motion tick is processed, in order;
when the filter is slower than the robot the completed iterations queue up and it catches up
at its own pace. metrics.json is rewritten (atomically) every few seconds while it runs and
gains ``online``: the lag of every iteration (wall time its result was written minus the wall
time its last input was recorded, or read from the file when following one) and how many
iterations were waiting when the log ended.
"""

from __future__ import annotations

import collections
import gc
import time
from pathlib import Path
from typing import Callable

import numpy as np

from fastmap_cli.errors import UserError
from fastmap_cli.kinematics import integrate_pose
from fastmap_cli.online.builder import IterationBuilder
from fastmap_cli.slam import outputs
from fastmap_cli.slam.filters.particle import ParticleFilter
from fastmap_cli.slam.inputs import omni_frame, omni_job
from fastmap_cli.slam.params import SlamParams
from fastmap_cli.slam.run import Loop, new_map, settle_memory, warm_up

METRICS_EVERY_S = 2.0


class GrowingIterations:
    """The iterations of a job still being recorded: ``len()`` counts one more than those
    handed out until the last one is (so ``ResultWriter`` knows which is the final iteration)."""

    def __init__(self):
        self.items: list = []
        self.final = False

    def __len__(self) -> int:
        return len(self.items) + (0 if self.final else 1)

    def __getitem__(self, k):
        return self.items[k]


class OnlineStats:
    """Lag and backlog bookkeeping of an online run (seconds, wall clock)."""

    def __init__(self, lag_from: str):
        self.lag_from = lag_from
        self.lags: list[float] = []
        self.behind_max = 0
        self.behind_at_end: int | None = None
        self.end_wall: float | None = None
        self.last_written: float | None = None
        self.unprocessed = 0
        self.stopped = False

    def summary(self, late_readings: int) -> dict:
        lags = np.asarray(self.lags, np.float64)
        pct = (lambda q: float(np.percentile(lags, q))) if len(lags) else (lambda q: None)
        catch_up = (self.last_written - self.end_wall
                    if self.end_wall is not None and self.last_written is not None else None)
        return {
            "lag_p50_s": pct(50), "lag_p95_s": pct(95), "lag_max_s": float(lags.max()) if len(lags) else None,
            "lag_from": self.lag_from,
            "iterations_behind_at_end": self.behind_at_end,
            "iterations_behind_max": self.behind_max,
            "catch_up_seconds": max(catch_up, 0.0) if catch_up is not None else None,
            "iterations_unprocessed": self.unprocessed,
            "stopped_early": self.stopped,
            "late_readings": late_readings,
        }


def run_online(source, log_path, params: SlamParams, outdir, *, lag_from: str = "recorded",
               status: Callable[[dict], None] | None = None, ready: Callable[[], None] | None = None,
               warn: Callable[[str], None] | None = None, stop: Callable[[], bool] = lambda: False,
               view=None, poll_s: float = 0.05, threads: int = 1) -> dict:
    """Map the log ``source`` delivers while it is written; OUTDIR/result.mcap, metrics.json, map.png.

    ``ready()`` once the kernels are loaded (before the first event is read); ``status(dict)``
    after every iteration (iteration, behind, lag_s, seconds); ``stop()`` is asked between
    iterations (True: finish now with what was processed); ``view``: an object with
    ``iteration(k, it, pf, dpmap, best_pose, lag_s)`` (the live view); ``threads``: the map
    kernels' threads (the same results with any number). Returns the metrics.
    """
    params.validate()
    if params.hierarchy.segment > 0:
        raise UserError("--set", "hierarchy.segment: the two-level filter runs offline only "
                                 "(fastmap slam LOG without --follow)")
    outdir = Path(outdir)
    if outdir.exists() and not outdir.is_dir():
        raise UserError(outdir, "output exists and is not a directory")
    outdir.mkdir(parents=True, exist_ok=True)
    jit_s = warm_up(threads)
    settle_memory()
    if ready is not None:
        ready()

    builder = IterationBuilder(params, log_path)
    stats = OnlineStats(lag_from)
    queue: collections.deque = collections.deque()

    def pump() -> None:
        # builder.ready() before an end event returns what was complete; keep it in order
        for event in source.poll():
            if event[0] == "end" and not builder.ended:
                queue.extend(builder.ready())
                stats.behind_at_end = len(queue)
                stats.end_wall = event[1]
            builder.add(event)
        queue.extend(builder.ready())
        stats.behind_max = max(stats.behind_max, len(queue))

    while not queue and not builder.ended:
        if stop():
            raise UserError(log_path, "stopped before the first iteration: nothing mapped")
        source.wait(poll_s)
        pump()
    if not queue:
        raise UserError(log_path, "log has no motion ticks to iterate over")

    data0 = builder.log_data()
    prior_course, frame, start = omni_frame(data0, params)
    if frame is None and warn is not None:
        warn("the log has no course and no map_frame record: the grid is a map.size square around the start "
             "(offline, the grid covers the whole path, so the results differ)")
    iterations = GrowingIterations()
    times: list[float] = []
    reference: list[np.ndarray] = []
    job = omni_job(data0, params, iterations, prior_course, frame, start, reference, start[None, :2].copy(),
                   times=times)
    loop = Loop(job, params, None, warn, threads)
    dpmap = new_map(job, params.particles, params, threads)
    pf = ParticleFilter(dpmap, job.start, loop.rng, job.motion, job.filter_params)
    last_metrics = [time.monotonic()]

    def feed(out):
        pose = np.asarray(start, np.float64)
        while True:
            if stop():
                stats.stopped = True
                return
            pump()
            while not queue:
                if builder.done or stop():
                    stats.stopped = not builder.done
                    return
                source.wait(poll_s)
                pump()
            it, wall_in = queue.popleft()
            if builder.done and not queue:
                iterations.final = True
            pose = integrate_pose(pose, it.motion, it.t1 - it.t0)
            reference.append(pose)
            times.append(float(it.t1))
            iterations.items.append(it)
            yield it
            out.w.flush()
            gc.freeze()  # what the run keeps (the log so far) stays out of later collections (see settle_memory)
            k = len(iterations.items) - 1
            now = time.time()
            lag = now - wall_in
            stats.lags.append(lag)
            stats.last_written = now
            if view is not None:
                view.iteration(k, it, pf, dpmap, loop.online[-1], lag)
            if status is not None:
                status({"iteration": k, "behind": len(queue), "lag_s": lag, "seconds": loop.seconds[-1],
                        "t": float(it.t1)})
            if time.monotonic() - last_metrics[0] >= METRICS_EVERY_S:
                outputs.write_json(outdir / "metrics.json", _running_metrics(log_path, params, loop, stats, builder))
                last_metrics[0] = time.monotonic()

    with outputs.ResultWriter(outdir, job, params, live=True, data_now=builder.readings_since) as out:
        loop.run(pf, dpmap, feed(out), 0, out)
        stats.unprocessed = len(queue)
        best, best_occ = out.final_maps(pf, dpmap)
        lineage = pf.lineage(best)
        out.trajectory(lineage)
    final = _final_job(job, builder, iterations, times, reference)
    result = outputs.metrics(final, params, log_path, out.rows, loop.seconds, np.asarray(loop.online), lineage,
                             best_occ, dpmap, jit_s)
    result.update(loop.guard.report())
    result["segment"] = 0   # one level: the two-level filter runs offline only
    result["online"] = stats.summary(builder.late_readings)
    if params.output.png:
        outputs.write_png(outdir / "map.png", final, best_occ, lineage, params)
    outputs.write_json(outdir / "metrics.json", result)
    return result


def _final_job(job, builder: IterationBuilder, iterations: GrowingIterations, times, reference):
    """The job as offline metrics need it: the whole log's data, arrays of what was processed."""
    import dataclasses

    return dataclasses.replace(job, data=builder.log_data(), iterations=list(iterations.items),
                               times=np.asarray(times, np.float64), reference=np.asarray(reference, np.float64))


def _running_metrics(log_path, params: SlamParams, loop: Loop, stats: OnlineStats, builder) -> dict:
    """metrics.json while the run goes: the iterations so far and the online figures."""
    return {"log": str(log_path), "particles": params.particles, "resolution": params.resolution,
            "seed": params.seed, "complete": False, "iterations": len(loop.seconds),
            "seconds_per_iteration_mean": float(np.mean(loop.seconds)) if loop.seconds else None,
            "online": stats.summary(builder.late_readings)}
