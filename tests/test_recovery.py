"""Issue 14, recovery: schemas copied from the damaged file, 0 messages refused, CRCs checked,
NaN copied as stored, output paths that cannot be written."""

from __future__ import annotations

import json
import os

import pytest
from mcap.writer import CompressionType, Writer

from fastmap_cli.log import LogReader
from tests.cli_runner import run_cli as run
from tests.test_log import raw_messages, write_log


def _foreign_log(path, n=200):
    """A log another tool wrote (its own schema name and encoding), cut before its footer."""
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=1024, compression=CompressionType.NONE)
        w.start(profile="", library="other")
        sid = w.register_schema(name="other.Thing", encoding="jsonschema", data=b'{"type": "object"}')
        cid = w.register_channel(topic="/thing", message_encoding="json", schema_id=sid)
        for i in range(n):
            w.add_message(channel_id=cid, log_time=i * 1000, data=json.dumps({"i": i}).encode(), publish_time=i * 1000)
        w.finish()
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * 0.7)])


def test_recover_copies_foreign_schemas(tmp_path):
    _foreign_log(tmp_path / "cut.mcap")
    code, out, err = run(["info", tmp_path / "cut.mcap", "--recover", "-o", tmp_path / "fixed.mcap"])
    assert code == 0, err
    fixed = LogReader(tmp_path / "fixed.mcap")
    assert not fixed.damaged and fixed.schema_of_topic == {"/thing": "other.Thing"}
    assert fixed.channel_format("/thing") == ("other.Thing", "jsonschema", b'{"type": "object"}', "json")
    assert [m["i"] for _, _, m in fixed.messages()] == list(range(len(fixed)))


def test_recover_refuses_zero_messages(tmp_path):
    write_log(tmp_path / "a.mcap", raw_messages(50), chunk_size=1 << 20)
    data = (tmp_path / "a.mcap").read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[:400])
    assert len(LogReader(tmp_path / "cut.mcap")) == 0
    code, _, err = run(["info", tmp_path / "cut.mcap", "--recover", "-o", tmp_path / "fixed.mcap"])
    assert code == 2 and "no recoverable messages" in err
    assert not (tmp_path / "fixed.mcap").exists()


def test_altered_attachment_is_damage(tmp_path):
    write_log(tmp_path / "a.mcap", raw_messages(20))
    data = bytearray((tmp_path / "a.mcap").read_bytes())
    at = data.index(b"name: test")
    data[at] ^= 0x20
    (tmp_path / "b.mcap").write_bytes(bytes(data))
    r = LogReader(tmp_path / "b.mcap")
    assert r.damaged and "course.yaml" in r.error and "course.yaml" not in r.attachments
    code, out, _ = run(["info", tmp_path / "b.mcap"])
    assert code == 1 and "DAMAGED" in out and "CRC" in out
    assert not LogReader(tmp_path / "a.mcap").damaged


def test_nan_message_is_recovered_as_stored_and_refused_on_reading(tmp_path):
    with open(tmp_path / "a.mcap", "wb") as f:
        w = Writer(f, chunk_size=1024)
        w.start(profile="", library="other")
        sid = w.register_schema(name="fastmap.Pose2D", encoding="jsonschema", data=b"{}")
        cid = w.register_channel(topic="/truth/pose", message_encoding="json", schema_id=sid)
        for i in range(100):
            x = "NaN" if i == 5 else str(i)
            w.add_message(channel_id=cid, log_time=i, data=f'{{"t": {i}, "x": {x}, "y": 0, "theta": 0}}'.encode(),
                          publish_time=i)
        w.finish()
    data = (tmp_path / "a.mcap").read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[: int(len(data) * 0.8)])
    code, out, err = run(["info", tmp_path / "cut.mcap", "--recover", "-o", tmp_path / "fixed.mcap"])
    assert code == 0, err
    with pytest.raises(Exception) as info:
        LogReader(tmp_path / "fixed.mcap").read_topic("/truth/pose")
    assert "NaN is not a JSON number" in str(info.value)


@pytest.mark.parametrize("target", [".", "missing/f.mcap"])
def test_recover_output_paths(tmp_path, target, monkeypatch):
    write_log(tmp_path / "a.mcap", raw_messages(100), chunk_size=4096)
    data = (tmp_path / "a.mcap").read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[: len(data) // 2])
    monkeypatch.chdir(tmp_path)
    code, _, err = run(["info", "cut.mcap", "--recover", "-o", target])
    assert code == 2 and err.startswith(f"fastmap: error: {target}: ") and err.count("\n") == 1, err


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_recover_into_read_only_folder(tmp_path):
    write_log(tmp_path / "a.mcap", raw_messages(100), chunk_size=4096)
    data = (tmp_path / "a.mcap").read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[: len(data) // 2])
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        code, _, err = run(["info", tmp_path / "cut.mcap", "--recover", "-o", ro / "f.mcap"])
    finally:
        ro.chmod(0o700)
    assert code == 2 and "cannot write" in err
