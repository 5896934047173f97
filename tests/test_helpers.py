"""The shared small helpers: atomic writes, the JSON writer, the status line."""

from __future__ import annotations

import io
import json
import math

import numpy as np
import pytest

from fastmap_cli import atomic
from fastmap_cli.jsonfile import dumps, write_json
from fastmap_cli.progress import StatusLine


def test_replacing_writes_whole_or_not_at_all(tmp_path):
    out = tmp_path / "a.txt"
    atomic.write_text(out, "old")
    with pytest.raises(RuntimeError):
        with atomic.replacing(out) as tmp:
            tmp.write_text("half")
            raise RuntimeError("crash")
    assert out.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]
    with atomic.replacing(out) as tmp:
        assert tmp.parent == tmp_path and tmp.name.startswith(".a.txt.") and tmp.name.endswith(".tmp")
        tmp.write_text("new")
    assert out.read_text() == "new" and sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]
    assert atomic.partial_path(tmp_path / "run.mcap").name == "run.mcap.partial"


def test_one_json_policy_nan_and_infinity_are_null(tmp_path):
    value = {"a": float("nan"), "b": [math.inf, -math.inf, 1.5], "c": np.float32(0.25), "d": np.arange(3),
             "e": (np.int64(7), np.bool_(True)), "f": tmp_path}
    doc = json.loads(dumps(value))
    assert doc == {"a": None, "b": [None, None, 1.5], "c": 0.25, "d": [0, 1, 2], "e": [7, True], "f": str(tmp_path)}
    write_json(tmp_path / "m.json", {"x": np.float64(0.1)}, indent=2)
    assert (tmp_path / "m.json").read_text() == '{\n  "x": 0.1\n}\n'
    with pytest.raises(TypeError):
        dumps({"x": object()})


def test_status_line_off_a_terminal_prints_throttled_lines():
    buf = io.StringIO()
    line = StatusLine(buf, log_every_s=3600)
    line.update("first")
    line.update("dropped")
    line.update("last", force=True)
    line.end()
    assert buf.getvalue() == "first\nlast\n"
    quiet = StatusLine(io.StringIO(), log_every_s=None)
    quiet.update("never")
    assert quiet.stream.getvalue() == ""
