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
# `fastmap sim` warns when the robot was pinned against an object for longer than this (s of
# refused motion substeps) or ended farther than this (m) from its last waypoint.
PINNED_WARN_S = 0.0
FAR_WARN_M = 0.5
SIM_FACTS_RECORD = "sim"          # metadata record name; schema schemas/fastmap.SimFacts.json
SIM_FACTS_SCHEMA = "fastmap.SimFacts"


def sim_params(noise_free: bool = False, ideal: bool = False, overrides=()) -> SimParams:
    p = SimParams()
    if ideal:
        p = p.ideal()
    elif noise_free:
        p = p.noise_free()
    return p.with_overrides(list(overrides))


def source_metadata(course, params: SimParams, seed: int, mode: str, steer: str = "estimate") -> dict:
    meta = {"kind": "simulator", "course": course.name, "seed": int(seed), "version": __version__,
            "mode": mode, "params": params.to_dict()}
    if steer != "estimate":
        meta["steer"] = steer  # absent: dead reckoning (logs from before --steer are unchanged)
    return meta


def sim_facts(robot: SimulatedRobot, course, controller) -> dict:
    """What went wrong (or not) in a run: the ``sim`` metadata record of the log.

    ``collision_steps``: motion substeps refused because the robot would have hit an object;
    ``pinned_seconds``: the simulated time they cover; ``first_collision_t``: when the first
    happened (None: never); ``final_pose``: the true pose at the end;
    ``final_waypoint_distance_m``: its distance to the last waypoint;
    ``waypoints_reached`` of ``waypoints`` (by the controller's dead-reckoning estimate).
    """
    x, y, th = robot.truth()
    goal = course.waypoints[-1]
    first = robot.first_collision_t
    return {
        "collision_steps": robot.collisions,
        "pinned_seconds": round(robot.pinned_seconds, 6),
        "first_collision_t": None if first is None else round(first, 6),
        "final_pose": [round(x, 6), round(y, 6), round(th, 6)],
        "final_waypoint_distance_m": round(math.hypot(x - goal[0], y - goal[1]), 6),
        "waypoints_reached": int(controller.index),
        "waypoints": len(course.waypoints),
    }


def sim_warnings(facts: dict, *, cut_by_duration: bool = False, steer: str = "estimate") -> list[str]:
    """The ``sim: warning: ...`` lines for ``facts`` (empty when the run went as planned).

    The far-from-waypoint warning is left out when the user cut the run with --duration.
    """
    out = []
    if facts["collision_steps"] > 0 and facts["pinned_seconds"] > PINNED_WARN_S:
        why = ("the course's waypoints pass too close to an object" if steer == "truth" else
               "it steers on dead reckoning: its drift (or waypoints too close to an object) drove it into one; "
               "--steer truth follows the waypoints")
        out.append(f"sim: warning: the robot was pinned against an object for {facts['pinned_seconds']:.2f} s "
                   f"({facts['collision_steps']} collision steps, the first at "
                   f"t = {facts['first_collision_t']:.1f} s); " + why)
    d = facts["final_waypoint_distance_m"]
    if d > FAR_WARN_M and not cut_by_duration:
        out.append(f"sim: warning: the robot ended {d:.2f} m from its last waypoint "
                   f"(more than {FAR_WARN_M:g} m; {facts['waypoints_reached']} of {facts['waypoints']} "
                   "waypoints reached by dead reckoning)")
    return out


STEER_MODES = ("estimate", "truth")


class SteerOnTruth:
    """A controller wrapper that steers on the simulated robot's true pose instead of dead reckoning.

    The robot has no encoders, so by default (``--steer estimate``) it follows its waypoints
    by dead reckoning and, with 5 % motion noise, ends metres off a long course (and into
    its walls). With ``--steer truth`` the commands are computed from the true pose, as an
    operator watching the robot would; the log is unchanged in kind (the commands are still
    what the robot was told, so dead reckoning from them drifts from the truth as before),
    but the true path follows the waypoints.
    """

    def __init__(self, controller, robot: SimulatedRobot):
        self._controller = controller
        self._robot = robot
        self.start_pose = controller.start_pose

    def __getattr__(self, name):
        return getattr(self._controller, name)

    def command(self, t: float, pose_estimate):
        return self._controller.command(t, self._robot.truth())


class _FactsOnClose:
    """A LogWriter whose close() first adds the run's ``sim`` metadata record."""

    def __init__(self, writer: LogWriter, facts):
        self._writer = writer
        self._facts = facts
        self.facts: dict | None = None

    def __getattr__(self, name):
        return getattr(self._writer, name)

    def close(self) -> None:
        if self.facts is None:
            self.facts = self._facts()
            self._writer.add_metadata(SIM_FACTS_RECORD, self.facts)
        self._writer.close()


def warm_up(course, params: SimParams) -> None:
    """Load (or compile) the numba kernels, so that timing measures the simulation only."""
    r = SimulatedRobot(course, params, seed=0)
    r.set_pots((70, 70, 70))
    r.wait_until(0.2)
    r.read_ir()
    r.read_us()


def run_sim(course_path, output, *, seed: int = 0, noise_free: bool = False, ideal: bool = False,
            overrides=(), duration: float | None = None, progress: str | None = "stderr",
            steer: str = "estimate") -> dict:
    """Simulate ``course_path`` and write the raw log ``output``; returns a summary dict.

    ``steer``: ``"estimate"`` (the robot follows its waypoints by dead reckoning) or
    ``"truth"`` (by its true pose, see :class:`SteerOnTruth`). The summary has the run's
    ``sim_facts`` (also the log's ``sim`` metadata record) and its ``warnings`` lines.
    """
    course = load_course(course_path)
    params = sim_params(noise_free, ideal, overrides)
    if steer not in STEER_MODES:
        raise UserError("--steer", f"must be one of {', '.join(STEER_MODES)} (got {steer!r})")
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
    if steer == "truth":
        controller = SteerOnTruth(controller, robot)
    tmp = atomic.partial_path(out)
    show = _Progress(limit) if progress == "stderr" else None
    try:
        meta = {"robot": course.robot, "source": source_metadata(course, params, seed, mode, steer)}
        raw_writer = LogWriter(tmp, metadata=meta,
                               attachments={"course.yaml": course.raw_text}, flush_interval_s=math.inf,
                               attachment_time_ns=0)
    except OSError as exc:
        raise UserError(out, f"cannot write: {exc.strerror or exc}") from None
    writer = _FactsOnClose(raw_writer, lambda: sim_facts(robot, course, controller))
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
    facts = writer.facts
    x, y, th = robot.truth()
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
        "goal_error": facts["final_waypoint_distance_m"],
        "sim_facts": facts,
        "warnings": sim_warnings(facts, cut_by_duration=duration is not None and not result.finished, steer=steer),
    }
    if show:
        show.clear()
        end = "last waypoint reached" if result.finished else f"stopped at {result.duration:.1f} s"
        click_echo(
            f"fastmap sim: wrote {out}: {summary['simulated_s']:.1f} s simulated in {wall:.3f} s wall "
            f"({summary['ratio']:.0f}x real time), {result.measure_ticks} measurement ticks, {end} "
            f"(true pose {summary['goal_error']:.2f} m from it), {robot.collisions} collision steps")
    for line in summary["warnings"]:
        click_echo(line)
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
