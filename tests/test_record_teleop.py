"""Arrow-key driving (thesis appendix A.2: arrows drive, any other key stops): key parsing,
the controller, a real pseudo-terminal, and `fastmap record --sim ... --keys` driven by keys."""

from __future__ import annotations

import contextlib
import os
import pty
import subprocess
import sys
import time

import pytest

from fastmap_cli.devices.teleop import TeleopController, TerminalKeys, key_velocity, parse_keys
from fastmap_cli.log import LogReader

UP, DOWN, RIGHT, LEFT = b"\x1b[A", b"\x1b[B", b"\x1b[C", b"\x1b[D"


def test_parse_arrows_and_other_keys():
    keys, rest = parse_keys(UP + b"x" + LEFT + b"\x1bOB" + b"q" + b"\x1b[15~" + RIGHT + b" ")
    assert keys == ["up", "other", "left", "down", "quit", "other", "right", "other"]
    assert rest == b""


def test_parse_keeps_an_unfinished_escape_sequence():
    keys, rest = parse_keys(DOWN + b"\x1b[")
    assert keys == ["down"] and rest == b"\x1b["
    keys, rest = parse_keys(rest + b"C")
    assert keys == ["right"] and rest == b""


def test_key_velocities():
    assert key_velocity("up", 0.2) == (0.2, 0.0, 0.0)
    assert key_velocity("down", 0.2) == (-0.2, 0.0, 0.0)
    assert key_velocity("left", 0.2) == (0.0, 0.2, 0.0)
    assert key_velocity("right", 0.2) == (0.0, -0.2, 0.0)
    assert key_velocity("other", 0.2) == (0.0, 0.0, 0.0)


class ScriptedKeys:
    def __init__(self, script):
        self.script = list(script)

    def poll(self):
        return self.script.pop(0) if self.script else []


def test_controller_keeps_going_until_another_key():
    c = TeleopController(ScriptedKeys([["up"], [], [], ["a"], ["left"], ["quit"]]), speed=0.1)
    out = [c.command(0.3 * k, (0, 0, 0)) for k in range(6)]
    assert out[:3] == [(0.1, 0.0, 0.0)] * 3          # the robot keeps going ...
    assert out[3] == (0.0, 0.0, 0.0)                 # ... until any other key stops it
    assert out[4] == (0.0, 0.1, 0.0)
    assert out[5] is None and c.finished             # q ends the run


def test_terminal_keys_on_a_pseudo_terminal():
    master, slave = pty.openpty()
    try:
        with os.fdopen(slave, "rb", buffering=0, closefd=False) as stream:
            assert TerminalKeys.available(stream)
            with TerminalKeys(stream) as keys:
                os.write(master, UP + b"z" + b"\x1b")
                time.sleep(0.05)
                assert keys.poll() == ["up", "other"]
                assert keys.poll() == []             # a lone ESC may still become an arrow
                assert keys.poll() == ["other"]      # ... it did not
                os.write(master, b"\x1b[")
                time.sleep(0.05)
                assert keys.poll() == []
                os.write(master, b"D")
                time.sleep(0.05)
                assert keys.poll() == ["left"]
    finally:
        os.close(master)
        os.close(slave)


def test_pipes_are_not_terminals():
    r, w = os.pipe()
    try:
        with os.fdopen(r, "rb", closefd=False) as stream:
            assert not TerminalKeys.available(stream)
    finally:
        os.close(r)
        os.close(w)


def _wait_for(stream_fd, needle: bytes, timeout: float) -> bytes:
    seen = b""
    deadline = time.monotonic() + timeout
    os.set_blocking(stream_fd, False)
    while needle not in seen and time.monotonic() < deadline:
        try:
            seen += os.read(stream_fd, 4096)
        except BlockingIOError:
            time.sleep(0.02)
    return seen


@contextlib.contextmanager
def keys_recording(args: list[str], prompt_timeout: float, cwd=None):
    """``fastmap record ... --keys`` with a pseudo-terminal for stdin, once it says the arrow
    keys drive: yields (process, the terminal's master fd, stderr so far); kills the process
    if it still runs, closes the terminal and stderr."""
    master, slave = pty.openpty()
    proc = subprocess.Popen([sys.executable, "-m", "fastmap_cli", "record", *args], cwd=cwd, stdin=slave,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    os.close(slave)
    try:
        seen = _wait_for(proc.stderr.fileno(), b"arrow keys drive", prompt_timeout)
        assert b"arrow keys drive" in seen, seen
        yield proc, master, seen
    finally:
        if proc.poll() is None:
            proc.kill()
        os.close(master)
        proc.stderr.close()


def test_record_the_simulator_by_arrow_keys(tmp_path):
    out = tmp_path / "keys.mcap"
    with keys_recording(["-o", str(out), "--sim", "corridor", "--keys", "--speed", "0.1", "--duration", "20"],
                        60) as (proc, master, _):
        os.write(master, UP)
        time.sleep(0.9)
        os.write(master, b"s")       # any other key stops
        time.sleep(0.7)
        os.write(master, b"q")       # stop and end
        proc.wait(timeout=30)
    assert proc.returncode == 0
    r = LogReader(out)
    assert r.metadata["source"]["control"] == "keys"
    vx = [m["velocity"]["vx"] for _, m in r.read_topic("/motor/pots")]
    assert max(vx) == pytest.approx(0.1, abs=0.01)   # drove forward at --speed
    assert vx[-1] == pytest.approx(0.0, abs=1e-6) and vx[-2] == pytest.approx(0.0, abs=1e-6)
    duration = r.read_topic("/ir/adc")[-1][1]["t"]
    assert 1.0 < duration < 15                       # paced in real time, ended by q
