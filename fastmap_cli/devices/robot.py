"""The real robot as a source for the record loop (interface in docs/internals.md).

Same interface as the simulated robot: ``description``, ``clock()``, ``wait_until(t)``,
``set_pots``, ``stop``, ``read_ir``, ``read_us``, ``truth`` (None), ``close``.

Safety: while a :class:`Robot` is open, SIGTERM and SIGHUP raise ``SystemExit`` in the main
thread (so ``finally`` blocks run and stop the motors), an ``atexit`` hook sends stop as a
last resort, and :meth:`close` always tries to stop first. A caller that owns the signals
itself (``fastmap record``, around the whole recording) opens it with ``handle_signals=False``.
:meth:`wait_until` repeats the last motor command every ``keepalive_s`` so the board's 1 s
watchdog only fires when the
laptop side has really stopped talking (crash, hang, unplugged cable).
"""

from __future__ import annotations

import atexit
import signal
import threading
import time
from typing import Callable, Sequence

from fastmap_cli.devices.boards import POT_STOP, BoardError, MotorBoard, SensorBoard, open_boards
from fastmap_cli.robot_description import thesis_robot

KEEPALIVE_S = 0.4  # well inside the motor board's 1 s watchdog
_SIGNALS = tuple(s for s in (getattr(signal, "SIGTERM", None), getattr(signal, "SIGHUP", None)) if s is not None)


def _raise_exit(signum, frame):  # noqa: ARG001 - signal handler signature
    raise SystemExit(128 + signum)


def install_exit_signals() -> dict:
    """Make SIGTERM/SIGHUP raise ``SystemExit(128 + signum)`` so cleanup code runs.

    Returns the previous handlers for :func:`restore_signals`; does nothing outside the
    main thread (Python only delivers signals there).
    """
    saved: dict = {}
    if threading.current_thread() is threading.main_thread():
        for sig in _SIGNALS:
            saved[sig] = signal.signal(sig, _raise_exit)
    return saved


def restore_signals(saved: dict) -> None:
    if threading.current_thread() is threading.main_thread():
        for sig, handler in saved.items():
            signal.signal(sig, handler)
    saved.clear()


class Robot:
    """The thesis robot: a sensor board and a motor board on the laptop's USB."""

    def __init__(
        self,
        sensor: SensorBoard,
        motor: MotorBoard,
        description: dict | None = None,
        *,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
        keepalive_s: float = KEEPALIVE_S,
        handle_signals: bool = True,
    ):
        self.sensor = sensor
        self.motor = motor
        self.description = description if description is not None else thesis_robot()
        self._clock = clock
        self._sleep = sleep
        self._t0 = clock()
        self._keepalive_s = keepalive_s
        self._last_pots: tuple[int, int, int] = (POT_STOP,) * 3
        self._last_motor_t = self.clock()
        self._closed = False
        self._saved_handlers: dict[int, object] = {}
        timing = self.description.get("timing", {})
        sensors = self.description.get("sensors", [])
        # A description with fewer sensors (the 4-IR robot of thesis 6.1) uses the first channels.
        self.n_ir = min(6, sum(1 for s in sensors if s.get("kind") == "ir") or 6)
        n_sonar = self.n_sonar = min(6, sum(1 for s in sensors if s.get("kind") == "sonar") or 6)
        # The board does not say when each sonar fired; on average a reading is half a
        # polling cycle (n_sonar slots of sonar_slot seconds) old when it is fetched.
        self.sonar_age_s = 0.5 * n_sonar * float(timing.get("sonar_slot", 0.022))
        self.motor.stop()  # whatever the pots were, start from standstill
        atexit.register(self._emergency_stop)
        if handle_signals:
            self._saved_handlers = install_exit_signals()

    @classmethod
    def open(cls, sensor_serial: str | None = None, motor_serial: str | None = None,
             description: dict | None = None, **kwargs) -> "Robot":
        """Find both boards (by serial, or by asking every 0403:6001 device) and stop the motors."""
        sensor, motor = open_boards(sensor_serial, motor_serial)
        try:
            return cls(sensor, motor, description, **kwargs)
        except BaseException:
            sensor.close()
            motor.close()
            raise

    # the source interface
    def clock(self) -> float:
        """Seconds since the robot was opened."""
        return self._clock() - self._t0

    def wait_until(self, t: float) -> None:
        """Sleep until ``clock() >= t``, keeping the motor watchdog fed with the last command."""
        while True:
            now = self.clock()
            if now >= t - 1e-6:  # 1 us early is on time (and a float sum may never reach t)
                return
            due = self._last_motor_t + self._keepalive_s
            if now >= due - 1e-6:
                self._send_pots(self._last_pots)
                continue
            self._sleep(min(t, due) - now)

    @property
    def last_command_t(self) -> float:
        """Clock time (s) of the last command sent to the motor board."""
        return self._last_motor_t

    def _send_pots(self, pots: tuple[int, int, int]) -> None:
        if pots == (POT_STOP,) * 3:
            self.motor.stop()
        else:
            self.motor.set_pots(pots)
        self._last_pots = pots
        self._last_motor_t = self.clock()

    def set_pots(self, pots: Sequence[int]) -> None:
        self._send_pots(tuple(int(p) for p in pots))  # type: ignore[arg-type]

    def stop(self) -> None:
        self._send_pots((POT_STOP,) * 3)

    def read_ir(self) -> tuple[float, list[int]]:
        t = self.clock()
        return t, self.sensor.read_ir()[: self.n_ir]

    def read_us(self) -> tuple[float, list[int], list[float]]:
        t = self.clock()
        ticks = self.sensor.read_us()[: self.n_sonar]
        sample_t = max(0.0, t - self.sonar_age_s)
        return t, ticks, [sample_t] * len(ticks)

    def truth(self):
        return None

    # shutting down
    def _emergency_stop(self) -> None:
        if self._closed:
            return
        try:
            self.motor.stop()
        except (BoardError, OSError, ValueError):
            pass  # the board's watchdog stops the motors within 1 s

    def close(self) -> None:
        """Stop the motors (if the board is still there) and release both boards."""
        if self._closed:
            return
        try:
            self._emergency_stop()
        finally:
            self._closed = True
            atexit.unregister(self._emergency_stop)
            restore_signals(self._saved_handlers)
            self.sensor.close()
            self.motor.close()

    def __enter__(self) -> "Robot":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close()
