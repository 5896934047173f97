"""Issue 14: every bad input is a one-line exit-2 error, fast (courses, options, grids, memory)."""

from __future__ import annotations

import time

import pytest
import yaml

from fastmap_cli.course import parse_course
from fastmap_cli.errors import UserError
from fastmap_cli.paths import COURSES_DIR
from fastmap_cli.slam import budget
from tests.cli_runner import run_cli as run

CORRIDOR = yaml.safe_load((COURSES_DIR / "corridor.yaml").read_text())


def _course(edit) -> bytes:
    import copy

    doc = copy.deepcopy(CORRIDOR)
    edit(doc)
    return yaml.safe_dump(doc).encode()


def _one_line_error(argv, source=None):
    t = time.monotonic()
    code, out, err = run(argv)
    assert code == 2, (code, err)
    assert err.startswith("fastmap: error: ") and err.count("\n") == 1, err
    assert "internal error" not in err and "Traceback" not in err
    assert time.monotonic() - t < 20
    if source is not None:
        assert err.startswith(f"fastmap: error: {source}"), err
    return err


@pytest.mark.parametrize("overrides, field", [
    ({"timing": 5}, "robot.overrides.timing"),
    ({"wheels": {"angles": 0}}, "robot.overrides.wheels.angles"),
    ({"wheels": {"angles": [0, 0, 0]}}, "robot.overrides.wheels.angles"),
    ({"pots": {"max": -1}}, "robot.overrides.pots.max"),
    ({"pots": {"volts_full_scale": 0}}, "robot.overrides.pots.volts_full_scale"),
    ({"pots": {"stop": 100, "max": 90}}, "robot.overrides.pots.stop"),
    ({"sensors": 0}, "robot.overrides.sensors"),
    ({"sensors": []}, "robot.overrides.sensors"),
    ({"calibration": 1}, "robot.overrides.calibration"),
    ({"timing": {"measure_tick": 0.0}}, "robot.overrides.timing.measure_tick"),
    ({"timing": {"measure_tick": -1.0}}, "robot.overrides.timing.measure_tick"),
    ({"timing": {"motion_tick": 0.0}}, "robot.overrides.timing.motion_tick"),
    ({"colour": "red"}, "robot.overrides.colour"),
])
def test_robot_overrides_are_validated(overrides, field):
    with pytest.raises(UserError) as info:
        parse_course(_course(lambda d: d["robot"].__setitem__("overrides", overrides)), "c.yaml")
    assert info.value.message.startswith(f"field {field}"), info.value.message


def test_valid_overrides_still_work():
    c = parse_course(_course(lambda d: d["robot"].__setitem__("overrides", {"timing": {"measure_tick": 0.05}})), "c")
    assert c.robot["timing"]["measure_tick"] == 0.05 and c.robot["timing"]["motion_tick"] == 0.3


def test_alias_bomb_is_refused_fast():
    levels = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    levels += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, 10)]
    t = time.monotonic()
    with pytest.raises(UserError) as info:
        parse_course("\n".join(levels) + "\n", "bomb.yaml")
    assert time.monotonic() - t < 1.0
    assert "aliases" in info.value.message


@pytest.mark.parametrize("text, what", [
    ("name: 2024-01-01", None),            # a date stays text
    ("name: !!binary aGVsbG8=", "not allowed"),
    ("name: !!timestamp 2024-01-01", "not allowed"),
    ("name: .nan", "finite"),
])
def test_yaml_values_that_are_not_json(text, what):
    raw = (COURSES_DIR / "corridor.yaml").read_text()
    lines = [text if ln.startswith("name:") else ln for ln in raw.splitlines()]
    if what is None:
        assert parse_course("\n".join(lines), "c.yaml").name == "2024-01-01"
    else:
        with pytest.raises(UserError) as info:
            parse_course("\n".join(lines), "c.yaml")
        assert what in info.value.message


def test_date_name_simulates(tmp_path):
    raw = (COURSES_DIR / "corridor.yaml").read_text()
    path = tmp_path / "date.yaml"
    path.write_text("\n".join("name: 2024-01-01" if ln.startswith("name:") else ln for ln in raw.splitlines()))
    code, _, err = run(["sim", path, "-o", tmp_path / "r.mcap", "--duration", "1", "-q"])
    assert code == 0, err


@pytest.mark.parametrize("edit, text", [
    (lambda d: d["robot"].__setitem__("speed", 0.0001), "robot.speed: must be >= 0.02"),
    (lambda d: d["world"].__setitem__("xmax", 100000.0), "field world: is"),
])
def test_course_ranges(edit, text):
    with pytest.raises(UserError) as info:
        parse_course(_course(edit), "c.yaml")
    assert text in info.value.one_line()


@pytest.mark.parametrize("assignment", ["sonar.angle_step_deg=1e-6", "ir.beam_rays=1000000000",
                                        "motion.substep=1e-9", "sonar.timeout=1e-9", "ir.poll_period=1e-9"])
def test_sim_parameter_ranges(tmp_path, assignment):
    _one_line_error(["sim", "corridor", "-o", tmp_path / "r.mcap", "--set", assignment, "-q"], "--set")


def test_sim_duration_cap(tmp_path):
    _one_line_error(["sim", "corridor", "-o", tmp_path / "r.mcap", "--duration", "1e10", "-q"], "--duration")


@pytest.fixture(scope="module")
def short_log(tmp_path_factory):
    d = tmp_path_factory.mktemp("bad")
    code, _, err = run(["sim", "corridor", "-o", d / "r.mcap", "--duration", "2", "-q"])
    assert code == 0, err
    return d / "r.mcap"


@pytest.mark.parametrize("options, source", [
    (["--particles", "1000000000"], "--particles"),
    (["--resolution", "1e-6"], "--resolution"),
    (["--set", "map.margin=1e5"], "--set"),
    (["--prior", "none", "--set", "map.margin=1e5"], "--set"),
    (["--seed", "-1"], "Invalid value for '--seed'"),
])
def test_slam_refuses_what_does_not_fit(short_log, tmp_path, options, source):
    _one_line_error(["slam", short_log, "-o", tmp_path / "o", "-q", *options], source)
    assert not (tmp_path / "o").exists()


def test_memory_estimate_against_the_machine():
    budget.check_memory(1000, 90_000, available=8 * 2**30)
    with pytest.raises(UserError) as info:
        budget.check_memory(10**6, 90_000, available=8 * 2**30)
    assert "GiB" in info.value.message and info.value.source == "--particles"
    assert budget.physical_memory_bytes() is None or budget.physical_memory_bytes() > 2**28


def test_huge_odometry_in_a_laser_log(tmp_path):
    from tests.test_import_dpslam import EXCERPT

    lines = EXCERPT.read_text().splitlines()
    first = next(i for i, ln in enumerate(lines) if ln.startswith("Odometry"))
    lines[first] = "Odometry 1e10 0 0"
    (tmp_path / "big.log").write_text("\n".join(lines) + "\n")
    assert run(["import", "dpslam", tmp_path / "big.log", "-o", tmp_path / "big.mcap"])[0] == 0
    err = _one_line_error(["slam", tmp_path / "big.mcap", "-o", tmp_path / "o", "-q"], str(tmp_path / "big.mcap"))
    assert "odometry spans" in err


@pytest.mark.parametrize("options, source", [
    (["--particles", "1000000000"], "--particles"),
    (["--resolution", "1e-6"], "--resolution"),
    (["--resolution", "nan"], "--resolution"),
])
def test_bench_refuses_what_does_not_fit(options, source):
    _one_line_error(["bench", *options], source)


def test_sweep_refuses_a_negative_seed_too(short_log, tmp_path):
    _one_line_error(["slam", short_log, "--particles", "2,3", "--seed", "-1", "-o", tmp_path / "sw", "-q"])
    assert not (tmp_path / "sw").exists()
