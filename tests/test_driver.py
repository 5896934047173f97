"""The driver (pyftdi transport, board protocol, robot source) against the real firmware
behind the fake pyusb backend: discovery, every command, garbage, unplugging, the watchdog,
stopping on close, atexit and SIGTERM."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from fastmap_cli.devices.boards import (
    BoardAbsent,
    BoardError,
    BoardGarbage,
    BoardUnplugged,
    MotorBoard,
    SensorBoard,
    identify,
    open_boards,
)
from fastmap_cli.devices.robot import Robot
from fastmap_cli.devices.usb.transport import FtdiTransport, TransportError, list_devices
from fastmap_cli.errors import UserError
from fastmap_cli.paths import ROOT
from tests.fakes.usb_bus import (
    THESIS_MOTOR_SERIAL,
    THESIS_SENSOR_SERIAL,
    FakeUsbBus,
    ManualClock,
)

STOP = (0x40, 0x40, 0x40)


@pytest.fixture
def clock():
    return ManualClock(0.0)


@pytest.fixture
def bus(clock):
    b = FakeUsbBus(clock)
    b.sensor = b.add_board("sensor")
    b.motor = b.add_board("motor")
    with b.installed():
        yield b


def test_lists_the_fake_ftdi_devices(bus):
    bus.add_device("FT0XYZ", description="FT232R USB UART")
    infos = list_devices()
    assert [i.serial for i in infos] == sorted([THESIS_SENSOR_SERIAL, THESIS_MOTOR_SERIAL, "FT0XYZ"])
    assert {i.description for i in infos} == {"DLP-245PB", "FT232R USB UART"}


def test_identify_tells_the_boards_apart(bus):
    for dev, kind in ((bus.sensor, "sensor"), (bus.motor, "motor")):
        t = FtdiTransport(dev.serial)
        try:
            assert identify(t)[0] == kind
        finally:
            t.close()


def test_open_boards_finds_both_among_other_devices(clock):
    bus = FakeUsbBus(clock)
    bus.add_device("A0ECHO", description="FT232R USB UART")   # echoes what it gets
    bus.add_board("motor", serial="M7")
    bus.add_board("sensor", serial="S9")
    with bus.installed():
        s, m = open_boards()
        try:
            assert (s.serial, m.serial) == ("S9", "M7")
            assert isinstance(s, SensorBoard) and isinstance(m, MotorBoard)
        finally:
            s.close()
            m.close()


def test_open_boards_by_serial(bus):
    s, m = open_boards(THESIS_SENSOR_SERIAL, THESIS_MOTOR_SERIAL)
    s.close()
    m.close()


def test_wrong_serial_is_a_one_line_error(bus):
    with pytest.raises(BoardAbsent) as err:
        open_boards(sensor_serial="NOPE")
    assert err.value.source == "--sensor-board NOPE"
    assert THESIS_SENSOR_SERIAL in err.value.message and "\n" not in str(err.value)


def test_serial_of_the_other_board_is_refused(bus):
    with pytest.raises(BoardError, match="is a motor board"):
        open_boards(sensor_serial=THESIS_MOTOR_SERIAL)


def test_no_device_at_all(clock):
    with FakeUsbBus(clock).installed():
        with pytest.raises(BoardAbsent, match="no FTDI 0403:6001 device found"):
            open_boards()


def test_missing_motor_board(clock):
    bus = FakeUsbBus(clock)
    bus.add_board("sensor")
    bus.add_device("A0ECHO")
    with bus.installed():
        with pytest.raises(BoardAbsent) as err:
            open_boards()
    assert err.value.source == "motor board" and "A0ECHO" in err.value.message


def test_sensor_commands(bus, clock):
    s, m = open_boards()
    for i in range(6):
        bus.sensor.board.set_adc(i, 100 + 150 * i)
        bus.sensor.board.set_echo_us(i, 1000 * (i + 1))
    bus.sensor.board.set_echo_us(5, 0)
    clock.advance(62.0)
    assert s.read_ir() == [100 + 150 * i for i in range(6)]
    ticks = s.read_us()
    assert all(abs(t - 10 * (i + 1)) <= 1 for i, t in enumerate(ticks[:5])) and ticks[5] == 0
    assert s.uptime() == 2
    s.close()
    m.close()


def test_motor_commands(bus):
    s, m = open_boards()
    m.set_pots((10, 64, 127))
    assert bus.motor.board.pots() == (10, 64, 127)
    m.stop()
    assert bus.motor.board.pots() == STOP
    m.full_speed_test()
    assert bus.motor.board.pots() == (0, 0, 0)
    with pytest.raises(ValueError):
        m.set_pots((0, 128, 5))
    assert bus.motor.board.pots() == (0, 0, 0)
    s.close()
    m.close()


def test_garbage_replies_are_reported(bus):
    s, m = open_boards()
    bus.sensor.garbage = "noise"
    with pytest.raises(BoardGarbage) as err:
        s.read_ir()
    assert err.value.source == f"sensor board {THESIS_SENSOR_SERIAL}" and "garbage" in err.value.message
    bus.motor.garbage = "silent"
    with pytest.raises(BoardGarbage, match="0 of 1 bytes"):
        m.stop()
    s.close()
    m.close()


def test_a_stale_byte_is_drained_and_the_request_succeeds(bus):
    s, m = open_boards()
    bus.sensor.board.set_adc(0, 321)
    bus.clock.advance(0.05)
    bus.sensor._out.append((0.0, b"\x99\x98"))      # e.g. a late reply to an earlier request
    assert s.read_ir()[0] == 321
    assert s.stale_bytes == 2
    s.close()
    m.close()


def test_unplugged_board(bus):
    s, m = open_boards()
    bus.sensor.unplug()
    with pytest.raises(BoardUnplugged) as err:
        s.read_us()
    assert isinstance(err.value, UserError) and "unplugged" in err.value.message
    s.close()   # closing a vanished device is quiet
    m.close()
    assert [d.serial for d in list_devices()] == [THESIS_MOTOR_SERIAL]


def test_transport_reports_unplugged(bus):
    t = FtdiTransport(THESIS_MOTOR_SERIAL)
    bus.motor.unplug()
    with pytest.raises(TransportError) as err:
        t.write(b"\x02")
    assert err.value.unplugged
    t.close()


def test_robot_source_interface(bus, clock):
    bus.sensor.board.set_adc(2, 512)
    bus.sensor.board.set_echo_us(3, 2500)
    robot = Robot.open(clock=clock, sleep=clock.advance, handle_signals=False)
    try:
        assert robot.truth() is None
        robot.wait_until(0.5)
        assert robot.clock() == pytest.approx(0.5)
        t, adc = robot.read_ir()
        assert t == pytest.approx(0.5) and adc[2] == 512 and len(adc) == 6
        t, ticks, sample_t = robot.read_us()
        assert abs(ticks[3] - 25) <= 1
        assert all(0 <= st <= t for st in sample_t) and len(sample_t) == 6
        robot.set_pots((30, 40, 50))
        assert bus.motor.board.pots() == (30, 40, 50)
        robot.stop()
        assert bus.motor.board.pots() == STOP
    finally:
        robot.close()


def test_robot_keeps_the_watchdog_fed_while_waiting(bus, clock):
    robot = Robot.open(clock=clock, sleep=clock.advance, handle_signals=False)
    try:
        robot.set_pots((80, 80, 80))
        robot.wait_until(5.0)               # longer than the 1 s watchdog
        bus.sync()
        assert bus.motor.board.pots() == (80, 80, 80)
        last = robot.last_command_t
        assert 5.0 - last <= 0.4 + 1e-6
        clock.advance(last + 0.95 - robot.clock())   # the laptop hangs, no USB traffic ...
        bus.sync()
        assert bus.motor.board.pots() == (80, 80, 80)
        clock.advance(0.1)                  # ... for more than 1 s since the last command
        bus.sync()
        assert bus.motor.board.pots() == STOP
    finally:
        robot.close()


def test_motor_unplugged_mid_run_stops_by_watchdog(bus, clock):
    robot = Robot.open(clock=clock, sleep=clock.advance, handle_signals=False)
    robot.set_pots((100, 20, 100))
    clock.advance(0.3)
    bus.motor.unplug()
    with pytest.raises(BoardUnplugged):
        robot.set_pots((100, 20, 100))
    robot.close()                           # cannot reach the board: no error on close
    clock.advance(0.6)
    bus.sync()
    assert bus.motor.board.pots() == (100, 20, 100)
    clock.advance(0.2)                      # 1.1 s after the last command
    bus.sync()
    assert bus.motor.board.pots() == STOP


def test_robot_close_stops_the_motors(bus, clock):
    robot = Robot.open(clock=clock, sleep=clock.advance, handle_signals=False)
    robot.set_pots((1, 2, 3))
    robot.close()
    assert bus.motor.board.pots() == STOP
    robot.close()                           # idempotent


def test_robot_restores_signal_handlers(bus, clock):
    before = signal.getsignal(signal.SIGTERM)
    robot = Robot.open(clock=clock, sleep=clock.advance)
    assert signal.getsignal(signal.SIGTERM) is not before
    robot.close()
    assert signal.getsignal(signal.SIGTERM) is before


_CHILD = textwrap.dedent("""
    import atexit, json, os, sys, time
    from tests.fakes.usb_bus import FakeUsbBus
    from fastmap_cli.devices.robot import Robot
    bus = FakeUsbBus()
    bus.add_board("sensor")
    motor = bus.add_board("motor")
    # registered first, so it runs after the robot's own atexit hook
    atexit.register(lambda: print(json.dumps({"pots": motor.board.pots()}), flush=True))
    with bus.installed():
        robot = Robot.open()
        robot.set_pots((127, 0, 127))
        print("driving", flush=True)
        if sys.argv[1] == "atexit":
            sys.exit(0)                      # forgets robot.close(): atexit must stop
        try:
            robot.wait_until(30.0)           # SIGTERM arrives while waiting
        finally:
            robot.close()
""")


@pytest.mark.parametrize("how", ["sigterm", "atexit"])
def test_motors_stop_when_the_process_ends(how):
    proc = subprocess.Popen([sys.executable, "-c", _CHILD, how], cwd=ROOT,  # the child imports tests.fakes
                            stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "driving"
        if how == "sigterm":
            time.sleep(0.2)
            proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=20)
        out, err = proc.stdout.read(), proc.stderr.read()  # not communicate(): readline buffered some
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.stdout.close()
        proc.stderr.close()
    assert proc.returncode == (128 + signal.SIGTERM if how == "sigterm" else 0), err
    assert json.loads(out.strip().splitlines()[-1])["pots"] == list(STOP)
    assert "Traceback" not in err


def test_fake_backend_is_uninstalled_after_use(clock):
    from pyftdi.usbtools import UsbTools

    before = tuple(UsbTools.BACKENDS)
    with FakeUsbBus(clock).installed():
        assert UsbTools.BACKENDS != before
    assert tuple(UsbTools.BACKENDS) == before


def test_robot_with_fewer_sensors_uses_the_first_channels(bus, clock):
    from fastmap_cli.robot_description import alternative_robot

    for i in range(6):
        bus.sensor.board.set_adc(i, 10 * (i + 1))
    clock.advance(0.2)
    robot = Robot.open(description=alternative_robot(), clock=clock, sleep=clock.advance, handle_signals=False)
    try:
        assert robot.read_ir()[1] == [10, 20, 30, 40]     # the 4-IR robot of thesis 6.1
        assert len(robot.read_us()[1]) == 6
    finally:
        robot.close()
