"""`fastmap record`: record a raw log from the real robot (or the simulator) through the record loop."""

from __future__ import annotations

import collections
import os
import time
from pathlib import Path

import click

from fastmap_cli import atomic, progress
from fastmap_cli.errors import UserError

EPILOG = """\b
Examples:
  fastmap record -o run.mcap                          # both boards, arrow keys (q ends)
  fastmap record -o run.mcap --course courses/assault.yaml
  fastmap record -o run.mcap --sensor-board DPCUMKY4 --motor-board DPBQMCX1 --duration 60
  fastmap record -o sim.mcap --sim assault            # the simulated robot, same loop
  fastmap record -o sim.mcap --sim assault --keys     # drive the simulator by hand, in real time

\b
Arrow keys move the robot (up/down: forward/back, left/right: sideways) until another
key is pressed; any other key stops it, q stops it and ends the recording, so does Ctrl-C.
The log is written to RUN.mcap.partial (flushed to disk every 0.5 s) and renamed to
RUN.mcap when the recording ends, also when it ends on an error; after a hard crash,
`fastmap info RUN.mcap.partial --recover -o RUN.mcap` restores what was recorded.
The motors are stopped on every exit; if the laptop dies, the motor board stops them
after 1 s without a command.
"""


@click.command("record", epilog=EPILOG)
@click.option("-o", "--output", required=True, metavar="RUN.mcap", help="Raw log to write.")
@click.option("--sensor-board", metavar="SERIAL", help="Serial number of the sensor board (default: find it).")
@click.option("--motor-board", metavar="SERIAL", help="Serial number of the motor board (default: find it).")
@click.option("--course", metavar="COURSE.yaml",
              help="Drive along this course's waypoints from its start pose instead of by arrow keys.")
@click.option("--sim", metavar="COURSE.yaml",
              help="Record the simulated robot on this course instead of the real one "
                   "(it follows the course's waypoints unless --course or --keys).")
@click.option("--keys", is_flag=True, help="Drive by arrow keys (the default for the real robot without --course).")
@click.option("--speed", type=float, default=0.15, show_default=True, metavar="M/S", help="Arrow-key speed.")
@click.option("--duration", type=float, default=None, metavar="S", help="Stop after S seconds.")
@click.option("--seed", type=int, default=0, show_default=True, help="Simulator seed (with --sim).")
@click.option("-q", "--quiet", is_flag=True, help="No live status line.")
def command(output, sensor_board, motor_board, course, sim, keys, speed, duration, seed, quiet):
    """Record /ir/adc, /us/ticks and /motor/pots from the robot into RUN.mcap.

    Finds the sensor and the motor board (DLP-245PB, USB 0403:6001) or uses the given
    serial numbers, then measures every 0.1 s and sends motor commands every 0.3 s
    (thesis defaults), showing the tick rate and the last readings on one live line.
    """
    run_record(Path(output), sensor_serial=sensor_board, motor_serial=motor_board, course=course,
               sim=sim, keys=keys, speed=speed, duration=duration, seed=seed, quiet=quiet)


# -- orchestration --------------------------------------------------------------------------

class _Watched:
    """A source wrapper that remembers the last readings for the status line."""

    def __init__(self, source):
        self._source = source
        self.ir = self.us = self.pots = None

    def __getattr__(self, name):
        return getattr(self._source, name)

    def read_ir(self):
        r = self._source.read_ir()
        self.ir = r[1]
        return r

    def read_us(self):
        r = self._source.read_us()
        self.us = r[1]
        return r

    def set_pots(self, pots):
        self._source.set_pots(pots)
        self.pots = tuple(int(p) for p in pots)


class _RealTime:
    """Paces a simulated source to the wall clock (for driving it by hand)."""

    def __init__(self, source):
        self._source = source
        self._t0 = time.monotonic()

    def __getattr__(self, name):
        return getattr(self._source, name)

    def wait_until(self, t: float) -> None:
        delay = self._t0 + t - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        self._source.wait_until(t)


class StatusLine:
    """One live line on stderr: time, measurement tick rate, last IR / sonar / pot values."""

    def __init__(self, watched: _Watched, stream=None, min_interval_s: float = 0.25):
        self.watched = watched
        self.line = progress.StatusLine(stream, every_s=min_interval_s)
        self._ticks: collections.deque[float] = collections.deque(maxlen=21)

    def rate(self) -> float:
        if len(self._ticks) < 2 or self._ticks[-1] <= self._ticks[0]:
            return 0.0
        return (len(self._ticks) - 1) / (self._ticks[-1] - self._ticks[0])

    def update(self, t: float, result) -> None:
        self._ticks.append(time.monotonic())
        if not self.line.due():
            return
        w = self.watched
        fmt = lambda v: " ".join(str(x) for x in v) if v is not None else "-"  # noqa: E731
        self.line.show(f"t={t:7.1f} s  {self.rate():6.1f} ticks/s  "
                       f"ir [{fmt(w.ir)}]  us [{fmt(w.us)}]  pots [{fmt(w.pots)}]")

    def done(self) -> None:
        self.line.end()


def _source_meta(kind: str, course_name, seed, control: str, **extra) -> dict:
    from fastmap_cli import __version__

    meta = {"kind": kind, "course": course_name, "seed": seed, "version": __version__, "control": control}
    meta.update(extra)
    return meta


def run_record(output: Path, *, sensor_serial=None, motor_serial=None, course=None, sim=None, keys=False,
               speed=0.15, duration=None, seed=0, quiet=False) -> None:
    """Open the source, pick the controller, run the record loop, leave a complete log at ``output``."""
    from fastmap_cli.course import load_course
    from fastmap_cli.devices.boards import BoardError
    from fastmap_cli.devices.controllers import GoToTarget, course_controller
    from fastmap_cli.devices.record_loop import record
    from fastmap_cli.devices.robot import Robot, install_exit_signals, restore_signals
    from fastmap_cli.devices.teleop import TeleopController, TerminalKeys
    from fastmap_cli.log import LogWriter

    if duration is not None and not duration > 0:
        raise UserError("--duration", f"must be > 0 seconds, got {duration:g}")
    if not speed > 0:
        raise UserError("--speed", f"must be > 0 m/s, got {speed:g}")
    if keys and course:
        raise UserError("--keys", "drive either by arrow keys or along --course waypoints, not both")
    if sim and (sensor_serial or motor_serial):
        raise UserError("--sim", "records the simulator: --sensor-board/--motor-board do not apply")
    if output.is_dir():
        raise UserError(output, "is a directory; give a file name for the log")
    if not output.parent.is_dir():
        raise UserError(output, f"directory {output.parent} does not exist")

    drive_course = load_course(course) if course else None
    sim_course = load_course(sim) if sim else None
    use_keys = keys or (drive_course is None and sim_course is None)
    if use_keys and not TerminalKeys.available():
        raise UserError("arrow keys",
                        "standard input is not a terminal: use --course COURSE.yaml to drive along waypoints")

    # the controller
    if drive_course is not None:
        start = sim_course.start if sim_course is not None else drive_course.start
        controller = GoToTarget(drive_course.waypoints, drive_course.speed, start_pose=start,
                                motion_tick=drive_course.robot["timing"]["motion_tick"])
    elif sim_course is not None and not use_keys:
        controller = course_controller(sim_course)
    else:
        start = sim_course.start if sim_course is not None else (0.0, 0.0, 0.0)
        controller = None  # built below, inside the terminal's cbreak mode
    control = "keys" if use_keys else "waypoints"

    # the source and the log's metadata
    attachments = {}
    if sim_course is not None:
        from fastmap_cli.devices.sim import SimulatedRobot

        if not quiet:
            from fastmap_cli.jit_notice import SIM_KERNELS, notice

            notice("record", SIM_KERNELS, "10")

        source = SimulatedRobot(sim_course, seed=seed)
        meta = _source_meta("simulator", sim_course.name, int(seed), control)
        attachments["course.yaml"] = sim_course.raw_text
        if use_keys:
            source = _RealTime(source)
    else:
        description = drive_course.robot if drive_course is not None else None
        # This command owns SIGTERM/SIGHUP for both kinds of source (installed below).
        source = Robot.open(sensor_serial, motor_serial, description, handle_signals=False)
        meta = _source_meta("robot", drive_course.name if drive_course else None, None, control,
                            sensor_board=source.sensor.serial, motor_board=source.motor.serial)
    if drive_course is not None and sim_course is None:
        attachments["course.yaml"] = drive_course.raw_text

    partial = atomic.partial_path(output)
    watched = _Watched(source)
    status = StatusLine(watched)
    saved_signals = install_exit_signals()
    writer = None
    result = None
    failure: BaseException | None = None
    try:
        try:
            writer = LogWriter(partial, metadata={"robot": source.description, "source": meta},
                               attachments=attachments)
        except OSError as exc:
            raise UserError(output, f"cannot write the log: {exc.strerror or exc}") from None
        keys_ctx = TerminalKeys() if use_keys else None
        if keys_ctx is not None:
            with keys_ctx:
                controller = TeleopController(keys_ctx, speed, start_pose=start)
                if not quiet:
                    click.echo("arrow keys drive, any other key stops, q ends the recording", err=True)
                result = record(watched, writer, controller, duration=duration,
                                progress=None if quiet else status.update)
        else:
            result = record(watched, writer, controller, duration=duration,
                            progress=None if quiet else status.update)
    except (BoardError, KeyboardInterrupt, SystemExit) as exc:
        failure = exc
    finally:
        status.done()
        try:
            source.close()
        except BoardError as exc:
            failure = failure or exc
        finally:
            restore_signals(saved_signals)
            if writer is not None:
                writer.close()  # no-op when the record loop closed it
                os.replace(partial, output)

    seconds = f"{watched.clock():.1f} s" if writer is not None else "nothing"
    if failure is None:
        if not quiet:
            how = "course finished" if result is not None and result.finished else "stopped"
            click.echo(f"{output}: {seconds} recorded ({how}, {result.measure_ticks} measurements)", err=True)
        return
    if isinstance(failure, BoardError):
        from fastmap_cli.devices.boards import BoardUnplugged

        motors = ("the motor board's watchdog stops the motors within 1 s"
                  if isinstance(failure, BoardUnplugged) and "motor" in failure.source else "motors stopped")
        raise UserError(failure.source, f"{failure.message}; {motors}; the log {output} holds the {seconds} recorded")
    if isinstance(failure, KeyboardInterrupt):
        if not quiet:
            click.echo(f"{output}: {seconds} recorded (stopped by Ctrl-C), motors stopped", err=True)
        if use_keys:
            return  # Ctrl-C is a normal way to end a hand-driven recording
    elif not quiet:
        click.echo(f"{output}: {seconds} recorded (terminated by a signal), motors stopped", err=True)
    raise failure
