"""The log module: round trip, schema validation, crash safety, damaged files."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from fastmap_cli.errors import UserError
from fastmap_cli.log import LogReader, LogWriter, recover, seconds_to_ns, validate_message
from fastmap_cli.log.schemas import SCHEMA_FOR_TOPIC
from fastmap_cli.robot_description import alternative_robot, thesis_robot


def raw_messages(n: int):
    """A deterministic stream of every raw channel, n measurement ticks."""
    out = []
    for i in range(n):
        t = round(i * 0.1, 6)
        out.append(("/ir/adc", t, {"t": t, "adc": [(i * 7 + k * 13) % 1024 for k in range(6)]}))
        out.append(("/us/ticks", t, {"t": t, "ticks": [(i + k) % 220 for k in range(6)],
                                      "sample_t": [round(t + k * 0.022, 6) for k in range(6)]}))
        if i % 3 == 0:
            out.append(("/motor/pots", t, {"t": t, "pots": [51, 51, 90], "velocity": {"vx": 0.2, "vy": 0.0, "omega": 0.0}}))
        out.append(("/truth/pose", t, {"t": t, "x": 0.01 * i, "y": -0.5, "theta": 0.1}))
    return out


def write_log(path, messages, **kw):
    meta = {"robot": thesis_robot(), "source": {"kind": "simulator", "course": "test", "seed": 3, "version": "0.1.0"}}
    with LogWriter(path, metadata=meta, attachments={"course.yaml": b"name: test\n"}, **kw) as w:
        for topic, t, msg in messages:
            w.write(topic, seconds_to_ns(t), msg)


def test_round_trip_equal(tmp_path):
    msgs = raw_messages(200)
    write_log(tmp_path / "a.mcap", msgs, validate=True)
    r = LogReader(tmp_path / "a.mcap")
    assert not r.damaged
    got = list(r.messages())
    want = sorted(((topic, seconds_to_ns(t), m) for topic, t, m in msgs), key=lambda x: x[1])
    # same multiset per time stamp, log-time ordered
    assert [g[1] for g in got] == sorted(g[1] for g in got)
    assert sorted(map(repr, got)) == sorted(map(repr, want))
    assert r.metadata["robot"] == thesis_robot()
    assert r.metadata["source"]["seed"] == 3
    assert r.attachments["course.yaml"] == b"name: test\n"
    assert r.counts() == {"/ir/adc": 200, "/us/ticks": 200, "/motor/pots": 67, "/truth/pose": 200}


def test_every_emitted_message_matches_its_schema(tmp_path):
    msgs = raw_messages(30)
    write_log(tmp_path / "a.mcap", msgs)
    r = LogReader(tmp_path / "a.mcap")
    n = 0
    for topic, _, msg in r.messages():
        validate_message(r.schema_of_topic[topic], msg)
        n += 1
    assert n == len(msgs)
    validate_message("fastmap.RobotDescription", r.metadata["robot"])
    validate_message("fastmap.RobotDescription", alternative_robot())
    validate_message("fastmap.Source", r.metadata["source"])


def test_schema_rejects_bad_messages():
    import jsonschema

    with pytest.raises(jsonschema.ValidationError):
        validate_message("fastmap.IrAdc", {"t": 0.0, "adc": [1024]})
    with pytest.raises(jsonschema.ValidationError):
        validate_message("fastmap.MotorPots", {"t": 0.0, "pots": [64, 64], "velocity": {"vx": 0, "vy": 0, "omega": 0}})
    with pytest.raises(jsonschema.ValidationError):
        validate_message("fastmap.UsTicks", {"t": 0.0, "ticks": [1]})


def test_every_topic_has_a_loadable_schema():
    import jsonschema

    from fastmap_cli.log import load_schema

    for name in set(SCHEMA_FOR_TOPIC.values()):
        jsonschema.validators.validator_for(load_schema(name)).check_schema(load_schema(name))


def test_writer_validates_when_asked(tmp_path):
    import jsonschema

    with pytest.raises(jsonschema.ValidationError):
        with LogWriter(tmp_path / "v.mcap", validate=True) as w:
            w.write("/ir/adc", 0, {"t": 0.0, "adc": ["x"]})
    # what was written before the error is still a readable, complete file
    assert not LogReader(tmp_path / "v.mcap").damaged


@pytest.mark.parametrize("cut", [0.3, 0.6, 0.95])
def test_truncated_file_recovers_complete_chunks(tmp_path, cut):
    msgs = raw_messages(400)
    write_log(tmp_path / "a.mcap", msgs, chunk_size=4096)
    data = (tmp_path / "a.mcap").read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[: int(len(data) * cut)])
    r = LogReader(tmp_path / "cut.mcap")
    assert r.damaged
    assert 0 < len(r) <= len(msgs)
    if cut < 0.9:  # cut inside the data, not just the summary
        assert len(r) < len(msgs)
    assert r.metadata["robot"]["name"] == "thesis-omni"
    # recovered messages are a prefix (by time) of what was written
    good = {(t, repr(m)) for _, t, m in ((tp, seconds_to_ns(t), m) for tp, t, m in msgs)}
    assert all((t, repr(m)) in good for _, t, m in r.messages())
    n = recover(tmp_path / "cut.mcap", tmp_path / "fixed.mcap")
    fixed = LogReader(tmp_path / "fixed.mcap")
    assert not fixed.damaged and len(fixed) == n == len(r)
    assert fixed.attachments == r.attachments


@pytest.mark.parametrize(
    "content, expect",
    [
        (b"", "empty"),
        (b"\x89MCAP", "truncated inside the MCAP header"),
        (b"\x89MCAP0\r\n\x01\x20\x00", "truncated inside the MCAP header"),
        (b"hello world, definitely not mcap", "not an MCAP file"),
    ],
)
def test_bad_files_raise_user_error(tmp_path, content, expect):
    p = tmp_path / "bad.mcap"
    p.write_bytes(content)
    with pytest.raises(UserError) as ei:
        LogReader(p)
    assert expect in ei.value.one_line()
    assert str(p) in ei.value.one_line()


def test_missing_file(tmp_path):
    with pytest.raises(UserError, match="no such file"):
        LogReader(tmp_path / "nope.mcap")


CHILD = textwrap.dedent(
    """
    import sys, time
    from fastmap_cli.log import LogWriter
    w = LogWriter(sys.argv[1], metadata={"source": {"kind": "robot", "version": "test"}})
    t0 = time.time()
    print("ready", flush=True)
    i = 0
    while True:
        now = time.time()
        w.write("/truth/pose", i, {"t": now - t0, "x": now, "y": 0.0, "theta": 0.0})
        i += 1
        time.sleep(0.002)
    """
)


def test_sigkill_loses_at_most_one_second(tmp_path):
    path = tmp_path / "killed.mcap"
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(path)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "ready"
        time.sleep(2.5)
        killed_at = time.time()
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=10)
    r = LogReader(path)
    assert r.damaged
    wall = [m["x"] for _, _, m in r.messages()]
    assert len(wall) > 100
    assert killed_at - max(wall) <= 1.0, f"lost {killed_at - max(wall):.2f} s of messages"
    assert r.metadata["source"]["kind"] == "robot"


def test_intact_files_are_read_through_the_index_like_the_scan(tmp_path, monkeypatch):
    from fastmap_cli.log import reader as rd

    path = tmp_path / "i.mcap"
    write_log(path, raw_messages(300), chunk_size=4096)  # many chunks, ties in log time across topics
    indexed, scanned = rd._read_indexed(path), rd._scan(path)
    assert indexed is not None and indexed.complete and indexed.error is None
    for field in ("schemas", "channels", "messages", "metadata", "attachments", "header"):
        assert getattr(indexed, field) == getattr(scanned, field), field
    calls = []
    monkeypatch.setattr(rd, "_scan", lambda p: calls.append(p) or scanned)
    r = LogReader(path)
    assert not calls and not r.damaged and r.counts()["/ir/adc"] == 300


def test_a_corrupt_chunk_in_an_indexed_file_falls_back_to_the_scan(tmp_path):
    from fastmap_cli.log import reader as rd

    path = tmp_path / "c.mcap"
    write_log(path, raw_messages(300), chunk_size=4096)
    good = len(LogReader(path))
    data = bytearray(path.read_bytes())
    data[_chunk_offsets(path)[0] + 200] ^= 0xFF  # inside the first chunk's compressed records
    path.write_bytes(bytes(data))
    assert rd._read_indexed(path) is None
    r = LogReader(path)
    assert r.damaged and "corrupt chunk" in r.error and 0 < len(r) < good


def _chunk_offsets(path):
    from mcap.reader import SeekingReader

    with open(path, "rb") as f:
        return [c.chunk_start_offset for c in SeekingReader(f).get_summary().chunk_indexes]


def _mutations(msg):
    """Copies of a decoded message with one field deleted, retyped or out of range, or one key added."""
    import copy

    odd = ["x", None, True, False, -1, -0.5, 0, 2.0, 2.5, 1024, 1e12, [], [1.0, "a"], [True], {}, {"a": 1}]

    def paths(v, at=()):
        yield at
        if isinstance(v, dict):
            for k, sub in v.items():
                yield from paths(sub, at + (k,))
        elif isinstance(v, list) and v:
            yield from paths(v[0], at + (0,))
            yield from paths(v[-1], at + (len(v) - 1,))

    for at in list(paths(msg)):
        if not at:
            continue
        for value in odd + ["delete"]:
            m = copy.deepcopy(msg)
            parent = m
            for k in at[:-1]:
                parent = parent[k]
            if value == "delete":
                del parent[at[-1]]
            else:
                parent[at[-1]] = value
            yield m
    for at in list(paths(msg)):
        m = copy.deepcopy(msg)
        node = m
        for k in at:
            node = node[k]
        if isinstance(node, dict):
            node["extra"] = 1.0
            yield m


def test_quick_schema_check_accepts_only_what_jsonschema_accepts():
    from fastmap_cli.log import foxglove as fx
    from fastmap_cli.log.validate import problem, quick_check

    samples = [(SCHEMA_FOR_TOPIC[topic], m) for topic, _, m in raw_messages(4)]
    samples.append(("foxglove.LaserScan", fx.laser_scan(5, "laser", [0.5, 1, 2.25], -1.5, 1.5, [0, 1, 2])))
    samples.append(("fastmap.Pose2D", {"t": 1.5, "x": -1, "y": 2.0, "theta": 0.25}))
    samples.append(("foxglove.PosesInFrame", fx.poses_in_frame(7, [0.0, 1.0], [2.0, 3.0], [0.1, -0.2])))
    rejected = 0
    for name, msg in samples:
        quick = quick_check(name)
        assert quick is not None and quick(msg), name   # valid messages never reach jsonschema
        for m in _mutations(msg):
            valid = not list(_validator_of(name).iter_errors(m))
            if quick(m):
                assert valid, (name, m)
            rejected += not valid
            assert (problem(name, m) is None) == valid, (name, m)
    assert rejected > 100


def _validator_of(name):
    import jsonschema

    from fastmap_cli.log import load_schema

    schema = load_schema(name)
    return jsonschema.validators.validator_for(schema)(schema)


def test_dumps_copies_base64_text_to_the_same_bytes_as_json():
    import json

    import numpy as np

    from fastmap_cli.log import foxglove as fx
    from fastmap_cli.log.writer import Base64Text, dumps

    occ = np.random.default_rng(2).random((30, 41)).astype(np.float32)
    occ[3:7, 5] = np.nan
    grid = fx.grid_message(123_456_789_012, occ, (-1.25, 3.5), 0.05)
    update = fx.grid_update_message(5, 7, np.array([3, 9, 1000]), occ.reshape(-1)[[3, 9, 1000]], occ.shape,
                                    (0.0, -2.0), 0.05)
    odd = {"é ключ": fx.base64_text(b"\x00\xff" * 9), "n": [1, 2.5, -0.0, None, True], "s": 'q"\\\n\u2603'}
    for msg in (grid, update, odd):
        assert any(type(v) is Base64Text for v in msg.values())
        assert dumps(msg) == json.dumps(msg, separators=(",", ":"), allow_nan=False).encode()
        assert json.loads(dumps(msg)) == msg
    assert fx.grid_from_message(json.loads(dumps(grid)))[0].tobytes() == occ.tobytes()
    with pytest.raises(ValueError):
        dumps({"data": fx.base64_text(b"abc"), "x": float("nan")})


def test_poses_in_frame_json_is_the_dumps_of_poses_in_frame():
    import numpy as np

    from fastmap_cli.log import foxglove as fx
    from fastmap_cli.log.writer import dumps

    rng = np.random.default_rng(4)
    xs = np.concatenate([rng.normal(0, 5, 40), [0.0, -0.0, 1e-300, 1e16, -3e-7, 123456789.125]])
    ys = rng.normal(0, 1e3, len(xs))
    ths = np.concatenate([rng.uniform(-7, 7, len(xs) - 3), [0.0, -0.0, np.pi]])
    for t_ns, sl in ((0, slice(0, 0)), (1_700_000_000_123_456_789, slice(None)), (5, slice(3, 4))):
        for frame in ("map", 'o"dd\u00e9'):
            want = dumps(fx.poses_in_frame(t_ns, xs[sl], ys[sl], ths[sl], frame))
            assert fx.poses_in_frame_json(t_ns, xs[sl], ys[sl], ths[sl], frame) == want
    assert fx.poses_in_frame_json(3, [1, 2], np.array([0.5, 1.5], np.float32), [0, 1]) == \
        dumps(fx.poses_in_frame(3, [1, 2], np.array([0.5, 1.5], np.float32), [0, 1]))
    with pytest.raises(ValueError):
        fx.poses_in_frame_json(3, [1.0, float("nan")], [0.0, 0.0], [0.0, 0.0])


def test_write_encoded_validates_when_asked(tmp_path):
    import jsonschema

    with pytest.raises(jsonschema.ValidationError):
        with LogWriter(tmp_path / "e.mcap", validate=True) as w:
            w.write_encoded("/slam/particles", 1, b'{"timestamp":{"sec":0,"nsec":1},"frame_id":"map","poses":[1]}')
