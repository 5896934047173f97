"""One simulated recording: course file -> simulated robot -> record loop -> raw log.

The log is written to ``OUTPUT.partial`` and renamed at the end, so a file under the
requested name is always complete. Same course, parameters and seed -> byte-identical log
(attachment times are fixed and the writer flushes at fixed simulated times, not on the
wall clock).
"""

from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path

from fastmap_cli import __version__, atomic
from fastmap_cli.course import load_course
from fastmap_cli.devices.controllers import course_controller, course_time_limit
from fastmap_cli.devices.record_loop import record
from fastmap_cli.devices.sim.params import SimParams
from fastmap_cli.devices.sim.robot import SimulatedRobot
from fastmap_cli.errors import UserError
from fastmap_cli.log import LogWriter
from fastmap_cli.progress import StatusLine

FLUSH_EVERY_SIM_S = 60.0
MAX_DURATION_S = 36000.0  # s simulated (10 h)


def sim_params(noise_free: bool = False, ideal: bool = False, overrides=()) -> SimParams:
    p = SimParams()
    if ideal:
        p = p.ideal()
    elif noise_free:
        p = p.noise_free()
    return p.with_overrides(list(overrides))


def source_metadata(course, params: SimParams, seed: int, mode: str) -> dict:
    return {"kind": "simulator", "course": course.name, "seed": int(seed), "version": __version__,
            "mode": mode, "params": params.to_dict()}


def warm_up(course, params: SimParams) -> None:
    """Load (or compile) the numba kernels, so that timing measures the simulation only."""
    r = SimulatedRobot(course, params, seed=0)
    r.set_pots((70, 70, 70))
    r.wait_until(0.2)
    r.read_ir()
    r.read_us()


def run_sim(course_path, output, *, seed: int = 0, noise_free: bool = False, ideal: bool = False,
            overrides=(), duration: float | None = None, progress: str | None = "stderr") -> dict:
    """Simulate ``course_path`` and write the raw log ``output``; returns a summary dict."""
    course = load_course(course_path)
    params = sim_params(noise_free, ideal, overrides)
    if duration is not None and not 0 < duration <= MAX_DURATION_S:
        raise UserError("--duration", f"must be > 0 and <= {MAX_DURATION_S:g} s (got {duration})")
    out = Path(output)
    if out.is_dir():
        raise UserError(out, "is a directory; give the log file name, e.g. run.mcap")
    if not out.parent.exists():
        raise UserError(out, f"directory {out.parent} does not exist")
    mode = "ideal" if ideal else ("noise-free" if noise_free else "default")
    limit = duration if duration is not None else course_time_limit(course)

    warm_up(course, params)
    robot = SimulatedRobot(course, params, seed=seed)
    controller = course_controller(course)
    tmp = atomic.partial_path(out)
    show = _Progress(limit) if progress == "stderr" else None
    try:
        writer = LogWriter(tmp, metadata={"robot": course.robot, "source": source_metadata(course, params, seed, mode)},
                           attachments={"course.yaml": course.raw_text}, flush_interval_s=math.inf,
                           attachment_time_ns=0)
    except OSError as exc:
        raise UserError(out, f"cannot write: {exc.strerror or exc}") from None
    wall0 = time.perf_counter()
    try:
        result = record(robot, writer, controller, duration=limit, progress=show, flush_every=FLUSH_EVERY_SIM_S)
    except BaseException:
        if show:
            show.clear()
        if tmp.exists():
            click_echo(f"fastmap sim: partial log kept at {tmp}")
        raise
    wall = time.perf_counter() - wall0
    os.replace(tmp, out)
    x, y, th = robot.truth()
    goal = course.waypoints[-1]
    summary = {
        "output": str(out),
        "simulated_s": result.duration,
        "wall_s": wall,
        "ratio": result.duration / wall if wall > 0 else math.inf,
        "measure_ticks": result.measure_ticks,
        "motion_ticks": result.motion_ticks,
        "finished": result.finished,
        "collisions": robot.collisions,
        "final_pose": (x, y, th),
        "goal_error": math.hypot(x - goal[0], y - goal[1]),
    }
    if show:
        show.clear()
        end = "last waypoint reached" if result.finished else f"stopped at {result.duration:.1f} s"
        click_echo(
            f"fastmap sim: wrote {out}: {summary['simulated_s']:.1f} s simulated in {wall:.3f} s wall "
            f"({summary['ratio']:.0f}x real time), {result.measure_ticks} measurement ticks, {end} "
            f"(true pose {summary['goal_error']:.2f} m from it), {robot.collisions} collision steps")
    return summary


def click_echo(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


class _Progress:
    """A progress line on a terminal's stderr: simulated time done / limit."""

    def __init__(self, limit: float):
        self.limit = limit
        self.wall0 = time.perf_counter()
        self.line = StatusLine(log_every_s=None)

    def __call__(self, t: float, result) -> None:
        if self.line.due():
            wall = time.perf_counter() - self.wall0
            self.line.show(f"fastmap sim: t = {t:6.1f} s of at most {self.limit:.0f} s, "
                           f"{t / max(wall, 1e-9):.0f}x real time")

    def clear(self) -> None:
        self.line.clear()
