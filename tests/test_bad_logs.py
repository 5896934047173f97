"""Issue 14: logs the SLAM cannot use, and output paths it cannot write, are one-line exit-2 errors."""

from __future__ import annotations

import json

import pytest

from fastmap_cli.errors import UserError
from fastmap_cli.log import LogReader, LogWriter
from fastmap_cli.outputs import writing
from tests.cli_runner import run_cli as run


def mutate(src, dst, topic=None, edit=None, meta_edit=None):
    """Copy log ``src`` to ``dst``, passing each ``topic`` message's JSON text (and its index)
    through ``edit`` and the metadata through ``meta_edit``."""
    r = LogReader(src)
    meta = json.loads(json.dumps(r.metadata))
    if meta_edit:
        meta_edit(meta)
    with LogWriter(dst, metadata=meta, attachments=r.attachments) as w:
        k = 0
        for tp, _, t, data in r.raw_messages():
            if tp == topic and edit is not None:
                data = edit(k, data.decode()).encode()
                k += 1
            w.write_raw(tp, t, data, r.channel_format(tp))
    return dst


@pytest.fixture(scope="module")
def sim_log(tmp_path_factory):
    d = tmp_path_factory.mktemp("badlogs")
    code, _, err = run(["sim", "corridor", "-o", d / "r.mcap", "--duration", "3", "-q"])
    assert code == 0, err
    return d / "r.mcap"


def _field(k, d, key, value, at=2):
    return json.dumps({**json.loads(d), key: value}) if k == at else d


def _del_x(m):
    del m["robot"]["sensors"][0]["x"]


MESSAGE_CASES = {
    "nan": ("/ir/adc", lambda k, d: d.replace('"adc":[', '"adc":[NaN,', 1) if k == 3 else d, "NaN"),
    "infinity": ("/motor/pots", lambda k, d: d.replace('"vx":', '"vx":Infinity,"_":', 1) if k == 2 else d, "Infinity"),
    "negative t": ("/motor/pots", lambda k, d: _field(k, d, "t", -5.0), "minimum"),
    "huge t": ("/motor/pots", lambda k, d: _field(k, d, "t", 1e300), "beyond"),
    "short sample_t": ("/us/ticks", lambda k, d: _field(k, d, "sample_t", json.loads(d)["sample_t"][:-1]), "sample_t"),
    "pots not a list": ("/motor/pots", lambda k, d: _field(k, d, "pots", "abc"), "pots"),
}
META_CASES = {
    "sensor without x": (_del_x, "'x' is a required property"),
    "calibration not a mapping": (lambda m: m["robot"].__setitem__("calibration", 1), "calibration"),
    "wheels base_radius text": (lambda m: m["robot"]["wheels"].__setitem__("base_radius", "x"), "base_radius"),
    "no pots": (lambda m: m["robot"].pop("pots"), "pots"),
}


@pytest.mark.parametrize("case", list(MESSAGE_CASES) + list(META_CASES))
def test_unusable_log_is_a_one_line_error(sim_log, tmp_path, case):
    if case in MESSAGE_CASES:
        topic, edit, text = MESSAGE_CASES[case]
        bad = mutate(sim_log, tmp_path / "bad.mcap", topic, edit)
    else:
        meta_edit, text = META_CASES[case]
        bad = mutate(sim_log, tmp_path / "bad.mcap", meta_edit=meta_edit)
    code, _, err = run(["slam", bad, "-o", tmp_path / "o", "-q"])
    assert code == 2, err
    assert err.startswith(f"fastmap: error: {bad}: ") and err.count("\n") == 1 and text in err, err


def test_slam_output_paths(sim_log, tmp_path):
    (tmp_path / "afile").write_text("x")
    for target in (tmp_path / "afile" / "sub", tmp_path / "afile"):
        code, _, err = run(["slam", sim_log, "-o", target, "-q"])
        assert code == 2 and err.startswith(f"fastmap: error: {target}: ") and err.count("\n") == 1, err


def test_read_only_output_is_cannot_write(sim_log, tmp_path, monkeypatch):
    import fastmap_cli.slam.outputs as outputs

    def refuse(path, *a, **kw):
        raise PermissionError(13, "Permission denied", str(path))

    monkeypatch.setattr(outputs, "LogWriter", refuse)
    code, _, err = run(["slam", sim_log, "-o", tmp_path / "o", "-q"])
    assert code == 2 and err == f"fastmap: error: {tmp_path / 'o'}: cannot write: Permission denied\n"


def test_writing_keeps_other_oserrors_internal(tmp_path):
    with pytest.raises(UserError):
        with writing(tmp_path / "out"):
            raise PermissionError(13, "Permission denied", str(tmp_path / "out" / "map.png"))
    with pytest.raises(FileNotFoundError):
        with writing(tmp_path / "out"):
            raise FileNotFoundError(2, "No such file", "/elsewhere/schema.json")


def test_view_and_sweep_report_output_paths(tmp_path):
    code, _, err = run(["view", tmp_path / "x.mcap", "--png", tmp_path / "missing" / "x.png"])
    assert code == 2 and "does not exist" in err and err.count("\n") == 1
    code, _, err = run(["view", tmp_path / "x.mcap", "--png", tmp_path])
    assert code == 2 and "is a directory" in err
    from tests.test_sweep_report import _fake_sweep

    sweep = tmp_path / "sweep"
    sweep.mkdir()
    _fake_sweep(sweep)
    code, _, err = run(["sweep-report", sweep, "--plot", tmp_path / "missing" / "x.png"])
    assert code == 2 and "does not exist" in err and err.count("\n") == 1, err
