"""Sweep specification: value lists, the job grid, stable ids and seeds (no jobs run here)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from fastmap_cli.errors import UserError
from fastmap_cli.sweep.cli_glue import is_sweep, parse_sweep_options, single_params
from fastmap_cli.sweep.seeds import canonical_json, derive_seed
from fastmap_cli.sweep.spec import (
    SweepGrid,
    expand_jobs,
    job_id_for,
    log_keys,
    parse_float_list,
    parse_int_list,
    parse_scalar,
    parse_set,
)


def test_value_lists_parse_in_order():
    assert parse_int_list("--particles", "10, 100,1000") == (10, 100, 1000)
    assert parse_float_list("--resolution", "0.05,0.1") == (0.05, 0.1)
    assert parse_set("motion.translation_noise=0.03,0.05") == ("motion.translation_noise", (0.03, 0.05))
    assert parse_set("sonar.fan=true") == ("sonar.fan", (True,))
    assert [parse_scalar(s) for s in ("3", "-2", "1e-3", "false", "none", "wood")] == [3, -2, 0.001, False, None, "wood"]


@pytest.mark.parametrize("option,text,needle", [
    ("--particles", "ten", "'ten' is not a whole number"),
    ("--particles", "10,,100", "empty value"),
    ("--particles", "1.5", "not a whole number"),
    ("--particles", "0", "below the minimum 1"),
    ("--particles", "10,10", "repeats"),
    ("--resolution", "0.05,abc", "'abc' is not a number"),
    ("--resolution", "-0.1", "greater than 0"),
    ("--resolution", "nan", "not a number"),
    ("--resolution", "0.1,0.10", "repeats"),
])
def test_bad_value_lists_name_the_option(option, text, needle):
    kw = {"particles": text} if option == "--particles" else {"resolution": text}
    with pytest.raises(UserError) as e:
        parse_sweep_options(**kw)
    assert e.value.source == option and needle in e.value.message
    assert "\n" not in e.value.one_line()


@pytest.mark.parametrize("text,needle", [
    ("motion.noise", "KEY=VALUE"),
    ("9x=1", "not a parameter name"),
    ("motion.noise=", "needs at least one value"),
    ("seed=1,2", "derives from --seed"),
])
def test_bad_set_options(text, needle):
    with pytest.raises(UserError) as e:
        parse_sweep_options(sets=[text])
    assert needle in e.value.one_line()


def test_same_key_twice_is_an_error():
    with pytest.raises(UserError, match="more than once"):
        parse_sweep_options(sets=["a.b=1,2", "a.b=3"])
    with pytest.raises(UserError, match="more than once"):
        parse_sweep_options(particles="10", sets=["particles=1,2"])


def test_grid_order_and_size():
    grid = parse_sweep_options(particles="10,100", resolution="0.05,0.1", sets=["motion.noise=0.03,0.05"],
                               fixed={"prior": None, "max_iterations": 5})
    assert grid.n_combinations() == 8
    combos = grid.combinations()
    assert combos[0] == {"max_iterations": 5, "particles": 10, "resolution": 0.05, "motion.noise": 0.03}
    assert combos[1]["motion.noise"] == 0.05 and combos[2]["resolution"] == 0.1 and combos[4]["particles"] == 100
    assert "prior" not in grid.fixed  # None = the slam default
    assert is_sweep(["a.mcap"], grid) and is_sweep(["a.mcap", "b.mcap"], parse_sweep_options(particles="10"))
    one = parse_sweep_options(particles="10", resolution="0.05", sets=["motion.noise=0.1"])
    assert not is_sweep(["a.mcap"], one)
    assert single_params(one) == {"particles": 10, "resolution": 0.05, "motion.noise": 0.1}


def test_log_keys_are_the_shortest_distinct_suffix(tmp_path):
    paths = [tmp_path / "a" / "run.mcap", tmp_path / "b" / "run.mcap", tmp_path / "c" / "x.mcap"]
    assert log_keys(paths) == ["a/run.mcap", "b/run.mcap", "x.mcap"]
    with pytest.raises(UserError, match="more than once"):
        log_keys([paths[0], paths[0]])


def test_jobs_have_distinct_stable_ids_and_seeds(tmp_path):
    grid = parse_sweep_options(particles="10,100", resolution="0.05,0.1", sets=["motion.noise=0.03,0.05"])
    jobs = expand_jobs([tmp_path / "a.mcap", tmp_path / "b.mcap"], grid, sweep_seed=7)
    assert len(jobs) == 16 and [j.index for j in jobs] == list(range(16))
    assert len({j.job_id for j in jobs}) == 16 and len({j.params["seed"] for j in jobs}) == 16
    assert jobs[0].job_id.startswith("a-p10-r0.05-") and jobs[8].log == "b.mcap"
    assert all(0 <= j.params["seed"] < 2**32 for j in jobs)
    # the same job in a bigger grid keeps its id and seed (so a widened sweep resumes)
    wider = expand_jobs([tmp_path / "a.mcap"], parse_sweep_options(particles="10,100,1000", resolution="0.05,0.1",
                                                                  sets=["motion.noise=0.03,0.05"]), sweep_seed=7)
    assert {j.job_id: j.params["seed"] for j in jobs[:8]}.items() <= {j.job_id: j.params["seed"] for j in wider}.items()
    # another sweep seed: other seeds and ids
    other = expand_jobs([tmp_path / "a.mcap"], grid, sweep_seed=8)
    assert not {j.job_id for j in other} & {j.job_id for j in jobs}


def test_seed_is_the_same_in_another_process():
    params = {"particles": 100, "resolution": 0.05, "motion.noise": 0.03}
    here = derive_seed(3, "run.mcap", params)
    code = ("import json,sys; from fastmap_cli.sweep.seeds import derive_seed; "
            f"print(derive_seed(3, 'run.mcap', json.loads({json.dumps(json.dumps(params))})))")
    there = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                           env={"PYTHONHASHSEED": "12345", "PATH": ""}).stdout.strip()
    assert int(there) == here
    assert derive_seed(3, "run.mcap", {**params, "particles": 101}) != here
    assert derive_seed(4, "run.mcap", params) != here and derive_seed(3, "b.mcap", params) != here


def test_canonical_json_is_order_free_and_refuses_nan():
    assert canonical_json({"b": 1, "a": [0.05, "x"]}) == canonical_json({"a": [0.05, "x"], "b": 1}) == '{"a":[0.05,"x"],"b":1}'
    with pytest.raises(ValueError):
        canonical_json({"a": float("nan")})


def test_job_id_is_filesystem_safe():
    jid = job_id_for("runs/2024 10/run #1.mcap", {"particles": 10, "resolution": 0.1, "seed": 1})
    assert "/" not in jid and " " not in jid and "#" not in jid and jid.startswith("runs_2024_10_run_1-p10-r0.1-")


def test_grid_refuses_seed_axis():
    with pytest.raises(UserError):
        SweepGrid({"seed": (1, 2)})


def test_progress_bar_counts_and_estimates_time_left():
    import io

    from fastmap_cli.sweep.progress import ProgressBar, SweepProgress, format_duration

    p = SweepProgress(total=8, skipped=2, done=2, failed=1, elapsed=30.0, last_job="j3", last_status="done")
    assert p.finished == 5 and p.eta == pytest.approx(30.0 / 3 * 3)
    assert SweepProgress(8, 2, 0, 0, 5.0).eta is None and SweepProgress(2, 1, 1, 0, 5.0).eta == 0
    assert format_duration(3725) == "1:02:05" and format_duration(65) == "01:05" and format_duration(None) == "--:--"
    buf = io.StringIO()
    bar = ProgressBar(buf)  # not a terminal: one line per finished job, none for timer ticks
    bar(SweepProgress(8, 2, 2, 0, 12.0))
    bar(p)
    bar.close()
    lines = buf.getvalue().splitlines()
    assert len(lines) == 1
    assert "5/8 jobs" in lines[0] and "2 already complete" in lines[0] and "1 failed" in lines[0]
    assert "left 00:30" in lines[0] and lines[0].endswith("j3: done")
