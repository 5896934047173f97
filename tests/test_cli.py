"""The CLI shell: help, version, the one error path, and `fastmap info`."""

from __future__ import annotations

import subprocess
import sys

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fastmap_cli.cli import COMMANDS
from fastmap_cli.log import LogReader
from tests.cli_runner import run_cli as run
from tests.test_log import raw_messages, write_log


def test_help_lists_every_subcommand():
    code, out, _ = run(["--help"])
    assert code == 0
    for name in ("sim", "record", "slam", "view", "info"):
        assert name in out
    assert set(COMMANDS) >= {"sim", "record", "slam", "view", "info"}


def test_version():
    code, out, _ = run(["--version"])
    assert code == 0 and "fastmap" in out and "0." in out


def test_help_does_not_import_heavy_modules():
    code = "import sys; from fastmap_cli.cli import main\ntry:\n main(['--help'])\nexcept SystemExit: pass\n" \
           "print(sorted(m for m in ('numba','numpy','rerun','mcap') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "[]"


def test_unknown_option_is_one_line_exit_2():
    code, _, err = run(["info", "--bogus"])
    assert code == 2
    assert err.startswith("fastmap: error:") and err.count("\n") == 1


def test_info_complete_log(tmp_path):
    write_log(tmp_path / "a.mcap", raw_messages(50))
    code, out, err = run(["info", str(tmp_path / "a.mcap")])
    assert code == 0, err
    assert "status:    complete" in out
    assert "/ir/adc" in out and " 50 " in out
    assert "thesis-omni" in out and "simulator" in out
    assert "duration:  4.900 s" in out


def test_info_damaged_and_recover(tmp_path):
    write_log(tmp_path / "a.mcap", raw_messages(300), chunk_size=4096)
    data = (tmp_path / "a.mcap").read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[: len(data) // 2])
    code, out, err = run(["info", str(tmp_path / "cut.mcap")])
    assert code == 1, err  # issue 14: a damaged log exits 1, so scripts can check logs
    assert "DAMAGED" in out and "recoverable" in out
    code, out, err = run(["info", str(tmp_path / "cut.mcap"), "--recover", "-o", str(tmp_path / "fixed.mcap")])
    assert code == 0, err
    assert not LogReader(tmp_path / "fixed.mcap").damaged
    code, _, err = run(["info", str(tmp_path / "cut.mcap"), "--recover"])
    assert code == 2 and "needs -o" in err


def test_info_through_the_real_entry_point(tmp_path):
    (tmp_path / "junk.mcap").write_bytes(b"\x00" * 64)
    p = subprocess.run(["fastmap", "info", str(tmp_path / "junk.mcap")], capture_output=True, text=True)
    assert p.returncode == 2
    assert p.stderr.strip() == f"fastmap: error: {tmp_path / 'junk.mcap'}: not an MCAP file (bad magic bytes)"
    assert "Traceback" not in p.stderr


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.one_of(
    st.binary(max_size=400),
    st.binary(max_size=300).map(lambda b: b"\x89MCAP0\r\n" + b),
    st.tuples(st.integers(0, 4000), st.binary(max_size=30)),
))
def test_info_never_crashes_on_random_bytes(tmp_path, data):
    """Random bytes, random prefixes and random corruption of a real log: never a traceback."""
    p = tmp_path / "fuzz.mcap"
    if isinstance(data, tuple):
        base = _sample_log_bytes()
        pos, junk = data
        pos = pos % len(base)
        p.write_bytes(base[:pos] + junk + base[pos + len(junk):])
    else:
        p.write_bytes(data)
    code, out, err = run(["info", str(p)])
    assert code in (0, 1, 2), err  # 1: damaged (reported on stdout)
    assert code != 1 or "DAMAGED" in out
    assert "Traceback" not in err and "internal error" not in err
    if code == 2:
        assert err.startswith(f"fastmap: error: {p}: ") and err.count("\n") == 1


_SAMPLE: list[bytes] = []


def _sample_log_bytes() -> bytes:
    if not _SAMPLE:
        import tempfile
        from pathlib import Path

        with tempfile.TemporaryDirectory() as d:
            write_log(Path(d) / "s.mcap", raw_messages(40), chunk_size=1024)
            _SAMPLE.append((Path(d) / "s.mcap").read_bytes())
    return _SAMPLE[0]
