"""Issue 14: a seeded fuzz run over course YAML, DP-SLAM logs, MCAP bytes, messages and options.

Every run must end with exit status 0 or 2 (1 only for `info` on a damaged log), never a
traceback or an "internal error", and within a time limit. Hypothesis is derandomized, so
the same examples run every time; the whole module stays well under 30 s.
"""

from __future__ import annotations

import json
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fastmap_cli.course import parse_course
from fastmap_cli.errors import UserError
from fastmap_cli.paths import COURSES_DIR
from tests.cli_runner import run_cli as run
from tests.test_bad_logs import mutate
from tests.test_import_dpslam import EXCERPT

FUZZ = settings(derandomize=True, deadline=None, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
LIMIT_S = 20.0

NASTY_YAML = ["0", "-1", "0.0", "1e10", "-1e10", "1e-9", ".nan", ".inf", "2024-01-01", "[]", "{}", "''", "null",
              "!!binary aGk=", "1_000", "\u00b9\u2078\u00b9", "true", "[0, 0]", "{x: 1}", "*nope", "&a 1", "abc",
              "100000", "0.0001", "[1, 2, 3, 4]"]
NASTY_TOKENS = ["0", "-1", "1e10", "-1e300", "nan", "inf", "1_000", "\u00b9\u2078\u00b9", "\uff11", "x", "", "181",
                "180", "1000000000", "0.0", "1e-300", "Laser", "Odometry"]
NASTY_JSON = [None, -1, 0, 1e10, -1e300, "x", [], {}, [1], True, 1e-300, 2**63]
NASTY_OPTION = ["0", "-1", "1e9", "abc", "", "1e-6", "0.05", "3", "nan", "inf", "1,2", "1e300", "-0.5", "10"]


def check(argv, allowed=(0, 2)):
    """Run ``fastmap ARGV``; assert the error contract and the time limit; return the exit code."""
    t = time.monotonic()
    try:
        code, out, err = run(argv)
    except Exception as exc:  # noqa: BLE001 - the fuzz target: nothing may escape main()
        pytest.fail(f"fastmap {' '.join(map(str, argv))}: {type(exc).__name__}: {exc}")
    took = time.monotonic() - t
    assert code in allowed, (argv, code, err[-2000:])
    assert "Traceback" not in err and "internal error" not in err, (argv, err[-2000:])
    if code == 2:
        assert err.strip().splitlines()[-1].startswith("fastmap: error: "), (argv, err)
    assert took < LIMIT_S, (argv, took)
    return code


# ----------------------------------------------------------------------------- course YAML

COURSE_LINES = (COURSES_DIR / "corridor.yaml").read_text().splitlines()


def _edit_course(edits) -> str:
    lines = list(COURSE_LINES)
    for line_no, value in edits:
        i = line_no % len(lines)
        head, sep, _ = lines[i].partition(":")
        lines[i] = f"{head}: {value}" if sep else f"{lines[i]} {value}"
    return "\n".join(lines) + "\n"


course_edits = st.lists(st.tuples(st.integers(0, 10_000), st.sampled_from(NASTY_YAML)), min_size=1, max_size=3)


@settings(FUZZ, max_examples=150)
@given(edits=course_edits)
def test_fuzz_course_parse(edits):
    t = time.monotonic()
    try:
        parse_course(_edit_course(edits), "fuzz.yaml")
    except UserError as exc:
        assert "\n" not in exc.one_line()
    assert time.monotonic() - t < 2.0


@settings(FUZZ, max_examples=40)
@given(edits=course_edits)
def test_fuzz_course_sim(tmp_path, edits):
    path = tmp_path / "fuzz.yaml"
    path.write_text(_edit_course(edits))
    check(["sim", path, "-o", tmp_path / "r.mcap", "--duration", "1", "-q"])


# ----------------------------------------------------------------------------- DP-SLAM logs

LOG_LINES = EXCERPT.read_text().splitlines()


@settings(FUZZ, max_examples=120)
@given(edits=st.lists(st.tuples(st.integers(0, 10_000), st.integers(0, 200), st.sampled_from(NASTY_TOKENS)),
                      min_size=1, max_size=3),
       drop=st.lists(st.integers(0, 10_000), max_size=2),
       skip_bad=st.booleans())
def test_fuzz_dpslam_import(tmp_path, edits, drop, skip_bad):
    lines = list(LOG_LINES)
    for line_no, token_no, value in edits:
        toks = lines[line_no % len(lines)].split()
        if toks:
            toks[token_no % len(toks)] = value
        lines[line_no % len(lines)] = " ".join(toks)
    for d in drop:
        if lines:
            lines.pop(d % len(lines))
    (tmp_path / "f.log").write_text("\n".join(lines) + "\n", encoding="utf-8")
    argv = ["import", "dpslam", tmp_path / "f.log", "-o", tmp_path / "f.mcap"] + (["--skip-bad"] if skip_bad else [])
    if check(argv) == 0 and sum(map(len, edits)) % 4 == 0:  # map every few imports
        check(["slam", tmp_path / "f.mcap", "--particles", "3", "-o", tmp_path / "o", "-q"])


# ----------------------------------------------------------------------------- MCAP bytes and messages


@pytest.fixture(scope="module")
def sim_log(tmp_path_factory):
    d = tmp_path_factory.mktemp("fuzzlog")
    code, _, err = run(["sim", "corridor", "-o", d / "r.mcap", "--duration", "2", "-q"])
    assert code == 0, err
    return d / "r.mcap"


@settings(FUZZ, max_examples=40)
@given(pos=st.integers(0, 10**6), junk=st.binary(min_size=1, max_size=8), cut=st.booleans())
def test_fuzz_mcap_bytes(sim_log, tmp_path, pos, junk, cut):
    base = sim_log.read_bytes()
    pos %= len(base)
    data = base[:pos] if cut else base[:pos] + junk + base[pos + len(junk):]
    (tmp_path / "f.mcap").write_bytes(data)
    check(["info", tmp_path / "f.mcap"], allowed=(0, 1, 2))
    check(["info", tmp_path / "f.mcap", "--recover", "-o", tmp_path / "fixed.mcap"])
    check(["slam", tmp_path / "f.mcap", "--particles", "3", "-o", tmp_path / "o", "-q"])


@settings(FUZZ, max_examples=40)
@given(topic=st.sampled_from(["/ir/adc", "/us/ticks", "/motor/pots", "/truth/pose"]),
       index=st.integers(0, 30), field=st.sampled_from(["t", "adc", "ticks", "sample_t", "pots", "velocity", "x",
                                                         "theta", "extra"]),
       value=st.sampled_from(NASTY_JSON))
def test_fuzz_messages(sim_log, tmp_path, topic, index, field, value):
    def edit(k, text):
        if k != index:
            return text
        msg = json.loads(text)
        msg[field] = value
        return json.dumps(msg)

    bad = mutate(sim_log, tmp_path / "m.mcap", topic, edit)
    check(["slam", bad, "--particles", "3", "-o", tmp_path / "o", "-q"])


# ----------------------------------------------------------------------------- options

SLAM_KEYS = ["map.margin", "map.size", "map.fade", "motion.noise_scale", "sonar.fan_lines", "output.map_every",
             "output.top_maps", "filter.resample_ess", "model.readings", "ir.max_range", "nope.x", "map"]
SIM_KEYS = ["sonar.angle_step_deg", "ir.beam_rays", "motion.substep", "sonar.timeout", "ir.median_of",
            "sonar.outlier_rate", "motion.drift_omega_per_m", "bogus"]


@settings(FUZZ, max_examples=40)
@given(particles=st.sampled_from(["3", "0", "-1", "1e9", "abc", "2,3", "1000000000", ""]),
       resolution=st.sampled_from(NASTY_OPTION), seed=st.sampled_from(NASTY_OPTION),
       key=st.sampled_from(SLAM_KEYS), value=st.sampled_from(NASTY_OPTION))
def test_fuzz_slam_options(sim_log, tmp_path, particles, resolution, seed, key, value):
    check(["slam", sim_log, "--particles", particles, "--resolution", resolution, "--seed", seed,
           "--set", f"{key}={value}", "-o", tmp_path / "o", "-q", "--jobs", "1"])


@settings(FUZZ, max_examples=30)
@given(key=st.sampled_from(SIM_KEYS), value=st.sampled_from(NASTY_OPTION), seed=st.sampled_from(NASTY_OPTION),
       duration=st.sampled_from(["1", "0", "-1", "1e10", "nan", "abc"]))
def test_fuzz_sim_options(tmp_path, key, value, seed, duration):
    check(["sim", "corridor", "-o", tmp_path / "r.mcap", "--set", f"{key}={value}", "--seed", seed,
           "--duration", duration, "-q"])


# ----------------------------------------------------------------------------- results (fastmap view)


@pytest.fixture(scope="module")
def result_dir(sim_log):
    out = sim_log.parent / "o"
    code, _, err = run(["slam", sim_log, "--particles", "3", "-o", out, "-q"])
    assert code == 0, err
    return out


@settings(FUZZ, max_examples=25)
@given(topic=st.sampled_from(["/slam/map", "/slam/pose", "/slam/particles", "/slam/stats", "/slam/top_maps/0"]),
       index=st.integers(0, 5),
       field=st.sampled_from(["column_count", "cell_size", "data", "fields", "pose", "timestamp", "poses",
                              "row_stride", "iteration", "ess"]),
       value=st.sampled_from(NASTY_JSON + [10**9, "AAAA"]))
def test_fuzz_view_results(sim_log, result_dir, tmp_path, topic, index, field, value):
    def edit(k, text):
        if k != index:
            return text
        msg = json.loads(text)
        msg[field] = value
        return json.dumps(msg)

    bad = mutate(result_dir / "result.mcap", tmp_path / "m.mcap", topic, edit)
    check(["view", bad, sim_log, "--png", tmp_path / "x.png"])
