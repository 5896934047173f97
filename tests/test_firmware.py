"""The board firmware itself: the host build of firmware/ driven through ctypes.

Every command of PROTOCOL.md, the motor board's power-up and watchdog rules, the IR median
of 3 on the 8 ms virtual timer, sequential sonar polling with its time-outs, and random byte
streams checked against a small reference model of the command parsers.
"""

from __future__ import annotations

import re
import shutil
import struct
import subprocess

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fastmap_cli.devices import boards
from tests.fakes.firmware import FIRMWARE_DIR, FirmwareBoard, build_firmware

TICKS_PER_S = 10_000


@pytest.fixture(scope="module", autouse=True)
def _built():
    build_firmware()


def motor(**kw) -> FirmwareBoard:
    return FirmwareBoard("motor", **kw)


def sensor() -> FirmwareBoard:
    return FirmwareBoard("sensor")


# -- the contract ------------------------------------------------------------------------

def test_protocol_constants_match_the_driver():
    text = (FIRMWARE_DIR / "common" / "protocol.h").read_text()
    defines = {m[0]: int(m[1], 0) for m in re.findall(r"#define\s+(\w+)\s+(0x[0-9A-Fa-f]+|\d+)u?\b", text)}
    for name in ("SENSOR_REQUEST", "SENSOR_SEL_IR", "SENSOR_SEL_US", "SENSOR_SEL_UPTIME", "MOTOR_SET_POTS",
                 "MOTOR_STOP", "MOTOR_FULL_SPEED", "REPLY_UNKNOWN", "N_IR", "N_SONAR", "N_POTS",
                 "POT_STOP", "POT_MAX", "US_TIMEOUT_TICKS"):
        assert defines[name] == getattr(boards, name), name


def test_pic_sources_pass_a_gcc_check():
    cc = shutil.which("gcc") or shutil.which("cc")
    assert cc, "gcc is needed for the firmware build"
    base = [cc, "-std=c99", "-Wall", "-Wextra", "-Werror", "-Wno-main", "-fsyntax-only", "-DFASTMAP_PIC_STUB"]
    for board, files in (("SENSOR", ["sensor_board/main_pic.c", "sensor_board/sensor_logic.c"]),
                         ("MOTOR", ["motor_board/main_pic.c", "motor_board/motor_logic.c"])):
        proc = subprocess.run([*base, f"-DBOARD_{board}", "pic/hal_pic.c", *files], cwd=FIRMWARE_DIR,
                              capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr


# -- motor board -------------------------------------------------------------------------

def test_motor_pots_go_to_stop_at_power_up():
    m = motor(boot=False)
    assert m.pots() == (0, 0, 0)          # AD7376 power-up code: full speed (thesis A.1)
    m.boot()
    assert m.pots() == (0x40, 0x40, 0x40)  # before the first tick
    assert m.ticks == 0
    assert m.pot_latches == 3


def test_motor_commands():
    m = motor()
    assert m.write(bytes([0x01, 1, 10, 2, 20, 3, 127])) == 7
    assert m.read() == b"\x01"
    assert m.pots() == (10, 20, 127)
    m.write(bytes([0x01, 3, 1, 1, 2, 3, 9]))  # pairs in any order; the last write of a pot wins
    assert m.read() == b"\x01" and m.pots() == (2, 20, 9)
    m.write(b"\x02")
    assert m.read() == b"\x02" and m.pots() == (0x40,) * 3
    m.write(b"\x90")
    assert m.read() == b"\x90" and m.pots() == (0, 0, 0)


@pytest.mark.parametrize("byte", [0x00, 0x03, 0x7F, 0x80, 0xEE, 0xFF])
def test_motor_unknown_command_gets_ff_and_changes_nothing(byte):
    m = motor()
    m.write(bytes([0x01, 1, 70, 2, 71, 3, 72]))
    assert m.read() == b"\x01"
    latches = m.pot_latches
    m.write(bytes([byte]))
    assert m.read() == b"\xff"
    assert m.pots() == (70, 71, 72) and m.pot_latches == latches


@pytest.mark.parametrize("cmd", [[0x01, 0, 5, 2, 5, 3, 5], [0x01, 1, 5, 4, 5, 3, 5], [0x01, 1, 5, 2, 128, 3, 5]])
def test_motor_invalid_set_pots_changes_no_pot(cmd):
    m = motor()
    m.write(bytes(cmd))
    assert m.read() == b"\xff"
    assert m.pots() == (0x40,) * 3


def test_motor_incomplete_command_times_out_after_50ms():
    m = motor()
    m.write(bytes([0x01, 1, 99]))
    m.run(490)
    assert m.read() == b"" and m.pots() == (0x40,) * 3   # still waiting for the rest
    m.run(20)
    assert m.read() == b"\xff"
    m.write(b"\x90")                                     # the next byte starts a new command
    assert m.read() == b"\x90"


def test_motor_watchdog_stops_after_one_second_without_a_command():
    m = motor()
    m.write(bytes([0x01, 1, 100, 2, 100, 3, 100]))
    m.read()
    m.run(TICKS_PER_S - 5)
    assert m.pots() == (100, 100, 100)
    m.write(b"\x00\x55")                                 # garbage does not feed the watchdog
    assert m.read() == b"\xff\xff"
    m.run(10)
    assert m.pots() == (0x40,) * 3
    m.write(b"\x90")                                     # a command takes over again
    assert m.read() == b"\x90" and m.pots() == (0, 0, 0)
    m.run(TICKS_PER_S // 2)
    m.write(b"\x90")                                     # and feeds the watchdog
    m.read()
    m.run(TICKS_PER_S - 10)
    assert m.pots() == (0, 0, 0)
    m.run(20)
    assert m.pots() == (0x40,) * 3


def _motor_model(stream: bytes, pots=(0x40, 0x40, 0x40)):
    """Reference parser of PROTOCOL.md for the motor board (no time passes)."""
    replies = bytearray()
    pots = list(pots)
    i = 0
    while i < len(stream):
        b = stream[i]
        if b == 0x01:
            if i + 7 > len(stream):
                break  # incomplete: still pending
            args = stream[i + 1:i + 7]
            if all(1 <= args[k] <= 3 and args[k + 1] <= 127 for k in (0, 2, 4)):
                for k in (0, 2, 4):
                    pots[args[k] - 1] = args[k + 1]
                replies.append(0x01)
            else:
                replies.append(0xFF)
            i += 7
            continue
        if b == 0x02:
            pots = [0x40] * 3
        elif b == 0x90:
            pots = [0, 0, 0]
        replies.append(b if b in (0x02, 0x90) else 0xFF)
        i += 1
    return bytes(replies), tuple(pots)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.sampled_from([0x01, 0x02, 0x90, 0x00, 1, 2, 3, 4, 64, 127, 128, 0xFF]), max_size=60))
def test_motor_random_streams_match_the_reference_model(symbols):
    stream = bytes(symbols)
    m = motor()
    m.write(stream)
    replies, pots = _motor_model(stream)
    assert m.read() == replies
    assert m.pots() == pots


# -- sensor board ------------------------------------------------------------------------

def _ir(s: FirmwareBoard) -> list[int]:
    s.write(b"\x02\x01")
    return list(struct.unpack("<6H", s.read()))


def _us(s: FirmwareBoard) -> list[int]:
    s.write(b"\x02\x02")
    return list(struct.unpack("<6H", s.read()))


def test_ir_is_the_median_of_the_last_three_8ms_samples():
    s = sensor()
    rng = np.random.default_rng(5)
    s.run(100)                   # past the first sampling round; then one round per 80 ticks
    history = []
    for step in range(12):
        values = rng.integers(0, 1024, size=6)
        for ch, v in enumerate(values):
            s.set_adc(ch, int(v))
        s.run(80)                # exactly one 8 ms IR timer period
        history.append(values)
        if step >= 2:
            expected = np.median(np.stack(history[-3:]), axis=0).astype(int).tolist()
            assert _ir(s) == expected


def test_ir_samples_every_8ms():
    s = sensor()
    s.run(100)
    for ch in range(6):
        s.set_adc(ch, 700)
    s.run(2 * 80)                # two of the three samples are 700: the median already is
    assert _ir(s) == [700] * 6
    for ch in range(6):
        s.set_adc(ch, 100)
    s.run(80)
    assert _ir(s) == [700] * 6   # one new sample of three
    s.run(80)
    assert _ir(s) == [100] * 6


def test_uptime_is_seconds_mod_60():
    s = sensor()
    for seconds, expected in ((0.5, 0), (1.0, 1), (59.0, 59), (60.0, 0), (125.3, 5)):
        s.run_to(seconds)
        s.write(b"\x02\xee")
        assert s.read() == bytes([expected]), seconds


def test_sonar_echo_times_in_100us_ticks():
    s = sensor()
    widths = [580, 2000, 5000, 12000, 21600, 30000]  # us: 10 cm .. 5 m of sound path
    for i, w in enumerate(widths):
        s.set_echo_us(i, w)
    s.run_to(0.3)                                    # > one full polling cycle (>= 132 ms)
    ticks = _us(s)
    for t, w in zip(ticks, widths):
        assert abs(t - w / 100) <= 1, (ticks, widths)


def test_sonar_no_echo_and_no_sensor_read_zero():
    s = sensor()
    for i in range(6):
        s.set_echo_us(i, 3000)
    s.set_echo_us(1, 0)          # nothing in range: the SRF04 holds its line 36 ms
    s.set_echo_us(4, -1)         # no sensor on channel 4: the line never rises
    s.set_echo_us(5, 36500)      # longer than the 36 ms time-out
    s.run_to(0.5)
    ticks = _us(s)
    assert ticks[1] == 0 and ticks[4] == 0 and ticks[5] == 0
    assert all(abs(ticks[i] - 30) <= 1 for i in (0, 2, 3))


def test_sonars_fire_one_after_the_other_at_least_22ms_apart():
    s = sensor()
    s.set_echo_us(2, 0)          # one long (time-out) slot in the cycle
    s.run_to(1.0)
    log = s.take_trigger_log()
    order = [k for k, _ in log]
    assert order == [i % 6 for i in range(len(order))]
    gaps = np.diff([t for _, t in log])
    assert gaps.min() >= 220                         # 22 ms: a sonar hears only its own burst
    slow = [g for (k, _), g in zip(log, gaps) if k == 2]
    assert min(slow) >= 360                          # waits out the 36 ms echo line
    cycles = np.diff([t for k, t in log if k == 0])
    assert cycles.min() >= 1320                      # a full cycle is >= 132 ms (thesis 2.3.1)


def test_sensor_unknown_bytes_get_ff():
    s = sensor()
    s.write(b"\x00\x01\xee\x90")
    assert s.read() == b"\xff" * 4
    s.write(b"\x02\x03")                             # request with an unknown selector
    assert s.read() == b"\xff"
    s.write(b"\x02\xee\x00\x00\x00\x00\x00")        # the thesis test application's 7 bytes
    assert s.read() == b"\x00" + b"\xff" * 5


def test_sensor_request_without_selector_times_out():
    s = sensor()
    s.write(b"\x02")
    s.run(400)
    assert s.read() == b""
    s.run(200)
    assert s.read() == b"\xff"
    s.write(b"\x02\xee")
    assert len(s.read()) == 1


def _sensor_reply_lengths(stream: bytes) -> list[int]:
    out, i = [], 0
    while i < len(stream):
        if stream[i] != 0x02:
            out.append(1)
            i += 1
        elif i + 1 < len(stream):
            out.append({0x01: 12, 0x02: 12, 0xEE: 1}.get(stream[i + 1], 1))
            i += 2
        else:
            break
    return out


@settings(max_examples=60, deadline=None)
@given(st.lists(st.sampled_from([0x01, 0x02, 0xEE, 0x00, 0x90, 0xFF]), max_size=40))
def test_sensor_random_streams_match_the_reference_model(symbols):
    stream = bytes(symbols)
    s = sensor()
    s.write(stream)
    assert len(s.read()) == sum(_sensor_reply_lengths(stream))


def test_boards_are_independent():
    a, b = sensor(), sensor()
    a.set_adc(0, 900)
    a.run(400)
    b.run(400)
    assert _ir(a)[0] == 900 and _ir(b)[0] == 0
    assert a.ticks == b.ticks == 400
