"""`fastmap import dpslam`: DP-SLAM laser logs to raw logs (issue 9, the import half).

The excerpt ``tests/data/loop5_excerpt.log`` is lines 61..100 of the real loop5 log
(20 scans: the end of a turn on the spot, then driving straight).
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

from fastmap_cli.errors import UserError
from fastmap_cli.importers import dpslam
from fastmap_cli.log import LogReader, validate_message
from fastmap_cli.log.foxglove import timestamp_ns, yaw_of
from fastmap_cli.log.schemas import METADATA_SCHEMAS
from tests.cli_runner import run_cli as run

EXCERPT = Path(__file__).parent / "data" / "loop5_excerpt.log"


def excerpt_lines() -> list[str]:
    return EXCERPT.read_text().splitlines()


def expected_scans(lines: list[str]) -> tuple[list[list[float]], list[list[float]]]:
    """Odometry and ranges read from the text directly (independent of the importer)."""
    odom = [[float(v) for v in ln.split()[1:]] for ln in lines if ln.startswith("Odometry")]
    ranges = [[float(v) for v in ln.split()[2:]] for ln in lines if ln.startswith("Laser")]
    return odom, ranges




def write_variant(tmp_path: Path, lines: list[str], name: str = "loop5.log") -> Path:
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return path


# ---------------------------------------------------------------------------- round trip


def test_excerpt_round_trip(tmp_path):
    out = tmp_path / "run.mcap"
    summary = dpslam.import_dpslam(EXCERPT, out)
    odom, ranges = expected_scans(excerpt_lines())
    assert summary.scans == len(odom) == len(ranges) == 20
    assert summary.bad_lines == []

    reader = LogReader(out)
    assert not reader.damaged
    assert reader.counts() == {"/odom/pose": 20, "/laser/scan": 20}

    odom_msgs = reader.read_topic("/odom/pose")
    scan_msgs = reader.read_topic("/laser/scan")
    for k, ((t_ns, om), (s_ns, sm)) in enumerate(zip(odom_msgs, scan_msgs)):
        validate_message("fastmap.Pose2D", om)
        validate_message("foxglove.LaserScan", sm)
        t = k * dpslam.SCAN_PERIOD
        assert t_ns == s_ns == round(t * 1e9)
        assert om["t"] == pytest.approx(t)
        assert timestamp_ns(sm["timestamp"]) == s_ns
        assert [om["x"], om["y"], om["theta"]] == pytest.approx(odom[k], abs=1e-12)
        assert sm["ranges"] == pytest.approx(ranges[k], abs=1e-12)
        assert sm["frame_id"] == "laser"
        assert sm["start_angle"] == pytest.approx(-math.pi / 2)
        assert sm["end_angle"] == pytest.approx(math.pi / 2)
        assert sm["intensities"] == []
        pos = sm["pose"]["position"]
        # the original robot's laser sits 0.40 m ahead of its centre of rotation (TURN_RADIUS)
        assert (pos["x"], pos["y"], pos["z"]) == (0.40, 0.0, 0.0)
        assert yaw_of(sm["pose"]["orientation"]) == pytest.approx(0.0)

    # Odometry comes before its scan at the same time (reader order is log-time order).
    topics = [topic for topic, _, _ in reader.messages()]
    assert topics[:4] == ["/odom/pose", "/laser/scan", "/odom/pose", "/laser/scan"]


def test_metadata(tmp_path):
    out = tmp_path / "run.mcap"
    dpslam.import_dpslam(EXCERPT, out, max_range=7.5)
    md = LogReader(out).metadata
    for name, schema in METADATA_SCHEMAS.items():
        validate_message(schema, md[name])
    robot, source = md["robot"], md["source"]
    assert robot["sensors"] == [{"id": "laser0", "kind": "laser", "x": 0.40, "y": 0.0, "yaw": 0.0}]
    assert robot["motion"]["model"] == "differential"
    assert robot["calibration"]["laser"]["max_range"] == 7.5
    assert robot["calibration"]["laser"]["beams"] == 181
    assert source["kind"] == "import" and source["format"] == "dpslam"
    assert source["file"] == EXCERPT.name
    assert source["scans"] == 20 and source["skipped_lines"] == []
    assert "synthesised" in source["timestamps"]


def test_no_return_readings_are_kept_and_counted(tmp_path):
    _, ranges = expected_scans(excerpt_lines())
    flat = [r for scan in ranges for r in scan]
    summary = dpslam.import_dpslam(EXCERPT, tmp_path / "run.mcap")
    limit = dpslam.DEFAULT_MAX_RANGE
    assert summary.no_return == sum(r >= limit for r in flat) > 0
    assert summary.readings == len(flat)
    msgs = [m for _, m in LogReader(tmp_path / "run.mcap").read_topic("/laser/scan")]
    stored = [r for m in msgs for r in m["ranges"]]
    assert max(stored) == max(flat) > limit  # error codes above the plateau stay as logged
    assert sum(r >= limit for r in stored) == summary.no_return


def test_same_input_same_bytes(tmp_path):
    dpslam.import_dpslam(EXCERPT, tmp_path / "a.mcap")
    dpslam.import_dpslam(EXCERPT, tmp_path / "b.mcap")
    assert (tmp_path / "a.mcap").read_bytes() == (tmp_path / "b.mcap").read_bytes()


def test_crlf_and_blank_lines_are_fine(tmp_path):
    lines = excerpt_lines()
    path = tmp_path / "crlf.log"
    path.write_bytes(("\r\n".join(lines[:2] + ["", "   "] + lines[2:]) + "\r\n").encode())
    log = dpslam.read_log(path)
    odom, ranges = expected_scans(lines)
    assert log.odometry.tolist() == odom
    assert log.ranges.tolist() == ranges
    assert log.lines[:2].tolist() == [2, 6]


# ---------------------------------------------------------------------------- malformed lines


def _drop_last_range(ln):
    return " ".join(ln.split()[:-1])


def _replace_token(index, value):
    def edit(ln):
        toks = ln.split()
        toks[index] = value
        return " ".join(toks)

    return edit


# (line to edit (1-based), edit, line the error names, text in the message)
MALFORMED = {
    "short laser": (18, _drop_last_range, 18, "Laser has 180 ranges, expected 181"),
    "long laser": (18, lambda ln: ln + " 1.0", 18, "Laser has 182 ranges, expected 181"),
    "declared count": (18, lambda ln: "Laser 180 " + " ".join(ln.split()[2:-1]), 18, "declares 180 beams, expected 181 like the file's earlier scans"),
    "count not integer": (18, _replace_token(1, "18x"), 18, "beam count is not a whole number"),
    "range not a number": (18, _replace_token(6, "0.7q"), 18, "Laser range 5 is not a number: '0.7q'"),
    "range nan": (18, _replace_token(3, "nan"), 18, "Laser range 2 is not a finite"),
    "range negative": (18, _replace_token(4, "-0.5"), 18, "Laser range 3 is not a finite distance >= 0"),
    "odometry not a number": (17, _replace_token(2, "abc"), 17, "Odometry y is not a number: 'abc'"),
    "odometry inf": (17, _replace_token(3, "inf"), 17, "Odometry theta is not a finite number"),
    "odometry count": (17, lambda ln: " ".join(ln.split()[:3]), 17, "Odometry has 2 values, expected 3"),
    "laser without odometry": (17, lambda ln: "", 18, "Laser without its Odometry"),
    "odometry without laser": (18, lambda ln: "", 17, "Odometry is not followed by its Laser (line 19"),
    "unknown keyword": (17, lambda ln: "Sonar 1 2 3", 17, "unknown keyword 'Sonar'"),
    "lowercase keyword": (17, lambda ln: ln.lower(), 17, "unknown keyword 'odometry'"),
}


@pytest.mark.parametrize("case", list(MALFORMED))
def test_malformed_line_is_a_user_error_naming_file_and_line(tmp_path, case):
    target, edit, reported, text = MALFORMED[case]
    lines = excerpt_lines()
    lines[target - 1] = edit(lines[target - 1])
    path = write_variant(tmp_path, lines)
    out = tmp_path / "run.mcap"
    with pytest.raises(UserError) as info:
        dpslam.import_dpslam(path, out)
    assert info.value.source == str(path)
    assert info.value.message.startswith(f"line {reported}: ")
    assert text in info.value.message
    assert not out.exists() and not list(tmp_path.glob("*.partial"))


def test_odometry_at_end_of_file(tmp_path):
    lines = excerpt_lines()[:-1]
    path = write_variant(tmp_path, lines)
    with pytest.raises(UserError, match=r"line 39: Odometry is not followed by its Laser \(end of file\)"):
        dpslam.read_log(path)


def test_not_utf8(tmp_path):
    path = tmp_path / "binary.log"
    path.write_bytes(excerpt_lines()[0].encode() + b"\n\xff\xfe\x00garbage\n")
    with pytest.raises(UserError, match=r"line 2: is not UTF-8 text"):
        dpslam.read_log(path)


@pytest.mark.parametrize("content", ["", "\n\n  \n"])
def test_no_scans(tmp_path, content):
    path = tmp_path / "empty.log"
    path.write_text(content)
    with pytest.raises(UserError, match="no Odometry/Laser scans found"):
        dpslam.read_log(path)


def test_missing_input_and_bad_output(tmp_path):
    with pytest.raises(UserError, match="no such file"):
        dpslam.import_dpslam(tmp_path / "nope.log", tmp_path / "run.mcap")
    with pytest.raises(UserError, match="does not exist"):
        dpslam.import_dpslam(EXCERPT, tmp_path / "no_dir" / "run.mcap")
    with pytest.raises(UserError, match="is a directory"):
        dpslam.import_dpslam(EXCERPT, tmp_path)
    with pytest.raises(UserError, match="positive"):
        dpslam.import_dpslam(EXCERPT, tmp_path / "run.mcap", max_range=0.0)


def test_failed_import_leaves_existing_output_alone(tmp_path):
    out = tmp_path / "run.mcap"
    out.write_bytes(b"previous result")
    lines = excerpt_lines()
    lines[-1] = _drop_last_range(lines[-1])
    with pytest.raises(UserError):
        dpslam.import_dpslam(write_variant(tmp_path, lines), out)
    assert out.read_bytes() == b"previous result"


# ---------------------------------------------------------------------------- --skip-bad


def test_skip_bad_counts_and_keeps_the_good_scans(tmp_path):
    lines = excerpt_lines()
    lines[5] = _drop_last_range(lines[5])  # line 6: scan 3's Laser -> scan 3 lost
    lines[10] = "Comment this is not a record"  # line 11: scan 6's Odometry -> scan 6 lost
    lines.insert(20, "Odometry 1 2 x")  # new line 21, before scan 11's Odometry (now line 22)
    path = write_variant(tmp_path, lines)
    out = tmp_path / "run.mcap"

    summary = dpslam.import_dpslam(path, out, skip_bad=True)
    assert [b.line for b in summary.bad_lines] == [6, 11, 12, 21]
    assert "Laser has 180 ranges" in summary.bad_lines[0].message
    assert "unknown keyword" in summary.bad_lines[1].message
    assert "Laser without its Odometry" in summary.bad_lines[2].message
    assert "Odometry theta is not a number" in summary.bad_lines[3].message

    odom, ranges = expected_scans(excerpt_lines())
    kept = [k for k in range(20) if k not in (2, 5)]
    assert summary.scans == len(kept)
    reader = LogReader(out)
    got_odom = [[m["x"], m["y"], m["theta"]] for _, m in reader.read_topic("/odom/pose")]
    got_ranges = [m["ranges"] for _, m in reader.read_topic("/laser/scan")]
    assert got_odom == [odom[k] for k in kept]
    assert got_ranges == [ranges[k] for k in kept]
    assert reader.metadata["source"]["skipped_lines"] == [6, 11, 12, 21]


def test_skip_bad_with_nothing_left(tmp_path):
    path = write_variant(tmp_path, ["Laser 181 " + " ".join(["1.0"] * 181), "Foo"])
    with pytest.raises(UserError, match=r"no Odometry/Laser scans found \(2 bad lines skipped\)"):
        dpslam.read_log(path, skip_bad=True)


# ---------------------------------------------------------------------------- CLI


def test_cli_converts_and_reports(tmp_path):
    out = tmp_path / "run.mcap"
    code, stdout, err = run(["import", "dpslam", str(EXCERPT), "-o", str(out), "--max-range", "8.0"])
    assert code == 0, err
    assert "20 scans" in err and str(out) in err
    assert LogReader(out).metadata["robot"]["calibration"]["laser"]["max_range"] == 8.0


def test_cli_skip_bad_says_how_many(tmp_path):
    lines = excerpt_lines()
    lines[1] = _drop_last_range(lines[1])
    lines[3] = _replace_token(7, "oops")(lines[3])
    path = write_variant(tmp_path, lines)
    code, _, err = run(["import", "dpslam", str(path), "-o", str(tmp_path / "run.mcap"), "--skip-bad"])
    assert code == 0, err
    assert "skipped 2 bad lines" in err
    assert f"{path}: line 2: Laser has 180 ranges, expected 181" in err
    assert f"{path}: line 4: Laser range 6 is not a number" in err
    assert "18 scans" in err


def test_cli_bad_line_is_one_line_exit_2(tmp_path):
    lines = excerpt_lines()
    lines[17] = _drop_last_range(lines[17])  # line 18 is a Laser line
    path = write_variant(tmp_path, lines)
    out = tmp_path / "run.mcap"
    proc = subprocess.run(
        [sys.executable, "-m", "fastmap_cli", "import", "dpslam", str(path), "-o", str(out)],
        capture_output=True, text=True,
    )
    assert proc.returncode == 2
    assert proc.stderr == f"fastmap: error: {path}: line 18: Laser has 180 ranges, expected 181\n"
    assert not out.exists()


@pytest.mark.parametrize("value", ["-1", "0", "nan", "inf"])
def test_cli_bad_max_range(tmp_path, value):
    code, _, err = run(["import", "dpslam", str(EXCERPT), "-o", str(tmp_path / "r.mcap"), f"--max-range={value}"])
    assert code == 2
    assert err.startswith("fastmap: error: --max-range: ") and err.count("\n") == 1


# ---------------------------------------------------------------------------- issue 14: beam layouts


def _with_beams(lines: list[str], n: int) -> list[str]:
    """The excerpt with every scan cut (or padded) to n beams."""
    out = []
    for ln in lines:
        if ln.startswith("Laser"):
            vals = ln.split()[2:]
            vals = (vals * (n // len(vals) + 1))[:n]
            ln = f"Laser {n} " + " ".join(vals)
        out.append(ln)
    return out


@pytest.mark.parametrize("n, layout, first, last", [
    (181, "auto", -90.0, 90.0), (180, "auto", -90.0, 89.0), (361, "auto", -90.0, 90.0),
    (180, "ends", -90.0, 90.0), (181, "step", -90.0, 90.0 - 180.0 / 181),
])
def test_any_beam_count_with_its_layout_recorded(tmp_path, n, layout, first, last):
    path = write_variant(tmp_path, _with_beams(excerpt_lines(), n))
    out = tmp_path / "run.mcap"
    dpslam.import_dpslam(path, out, layout=layout)
    r = LogReader(out)
    cal = r.metadata["robot"]["calibration"]["laser"]
    assert cal["beams"] == n and cal["fov_deg"] == 180.0 and cal["layout"] in ("ends", "step")
    assert math.degrees(cal["start_angle"]) == pytest.approx(first)
    assert math.degrees(cal["end_angle"]) == pytest.approx(last)
    msg = r.read_topic("/laser/scan")[0][1]
    assert len(msg["ranges"]) == n and msg["end_angle"] == cal["end_angle"]


def test_180_beams_map_with_slam(tmp_path):
    path = write_variant(tmp_path, _with_beams(excerpt_lines(), 180))
    assert run(["import", "dpslam", path, "-o", tmp_path / "r.mcap"])[0] == 0
    code, _, err = run(["slam", tmp_path / "r.mcap", "--particles", "5", "-o", tmp_path / "o", "-q"])
    assert code == 0, err


def test_fov_option(tmp_path):
    out = tmp_path / "run.mcap"
    code, _, err = run(["import", "dpslam", EXCERPT, "-o", out, "--fov", "270"])
    assert code == 0, err
    cal = LogReader(out).metadata["robot"]["calibration"]["laser"]
    assert math.degrees(cal["end_angle"]) == pytest.approx(135.0)
    code, _, err = run(["import", "dpslam", EXCERPT, "-o", out, "--fov", "0"])
    assert code == 2 and err.startswith("fastmap: error: --fov:")


@pytest.mark.parametrize("token_index, value", [(1, "¹⁸¹"), (1, "１８１"), (4, "٣"), (3, "1_000")])
def test_non_ascii_digits_and_underscores_are_one_line_errors(tmp_path, token_index, value):
    lines = excerpt_lines()
    target = 18 if token_index == 1 or token_index == 4 else 17
    toks = lines[target - 1].split()
    toks[token_index] = value
    lines[target - 1] = " ".join(toks)
    code, _, err = run(["import", "dpslam", write_variant(tmp_path, lines), "-o", tmp_path / "r.mcap"])
    assert code == 2, err
    assert err.count("\n") == 1 and f"line {target}:" in err and "internal" not in err


def test_missing_schema_is_not_reported_as_cannot_write(tmp_path, monkeypatch):
    from fastmap_cli.log import schemas

    monkeypatch.setattr(schemas, "SCHEMAS_DIR", tmp_path / "no-schemas")
    schemas.load_schema.cache_clear()
    schemas._validator.cache_clear()
    try:
        with pytest.raises(OSError):
            dpslam.import_dpslam(EXCERPT, tmp_path / "run.mcap")
    finally:
        schemas.load_schema.cache_clear()
        schemas._validator.cache_clear()
