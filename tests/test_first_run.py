"""Issue 14, first run: usage without a command, --debug exit codes, --list-params, the JIT notice,
the package data lookup."""

from __future__ import annotations

import dataclasses

import pytest

from fastmap_cli import jit_notice, paths
from fastmap_cli.devices.sim.params import SimParams
from fastmap_cli.param_list import param_rows
from fastmap_cli.slam.params import SlamParams
from tests.cli_runner import run_cli as run


@pytest.mark.parametrize("argv", [[], ["--debug"], ["import"], ["--debug", "import"]])
def test_group_without_command_prints_usage(argv):
    code, out, err = run(argv)
    assert code == 2
    text = out + err
    assert text.startswith("Usage: fastmap") and "\n" in text.strip()
    assert "Traceback" not in text and "fastmap: error" not in text


def test_debug_keeps_exit_status_2_for_user_errors(tmp_path):
    code, _, err = run(["--debug", "info", tmp_path / "missing.mcap"])
    assert code == 2
    assert "Traceback" in err and err.strip().endswith("missing.mcap: no such file")


@pytest.mark.parametrize("command, params, groups", [
    ("slam", SlamParams(), SlamParams.GROUPS),
    ("sim", SimParams(), ("ir", "sonar", "motion")),
])
def test_list_params_shows_every_parameter_with_default_and_unit(command, params, groups):
    code, out, _ = run([command, "--list-params"])
    assert code == 0
    for g in groups:
        for f in dataclasses.fields(getattr(params, g)):
            assert f"{g}.{f.name} " in out
    rows = param_rows(params, groups)
    assert all(unit != "-" for *_, unit in rows), [r for r in rows if r[3] == "-"]


def test_help_examples_use_no_repository_surroundings():
    for argv in (["import", "dpslam", "--help"], ["slam", "--help"], ["sim", "--help"]):
        code, out, _ = run(argv)
        assert code == 0 and "../" not in out


def test_jit_notice_names_cold_kernels(tmp_path, monkeypatch, capsys):
    assert jit_notice.kernels_cold(["fastmap_cli.slam.sharedmap.dp_kernels:evaluate"]) in (True, False)
    from fastmap_cli.slam.sharedmap import dp_kernels

    monkeypatch.setattr(dp_kernels.evaluate._cache._cache_file, "_index_path", str(tmp_path / "none.nbi"))
    jit_notice.notice("slam", ["fastmap_cli.slam.sharedmap.dp_kernels:evaluate"], "30")
    assert "slam: compiling kernels, once, ~30 s" in capsys.readouterr().err
    assert jit_notice.kernels_cold(["fastmap_cli.nothere:f"]) is False


def test_bundled_data_found():
    assert (paths.SCHEMAS_DIR / "course.schema.json").is_file()
    assert (paths.COURSES_DIR / "corridor.yaml").is_file()


def test_quiet_sweep_prints_nothing(tmp_path):
    code, _, err = run(["sim", "corridor", "-o", tmp_path / "r.mcap", "--duration", "1", "-q"])
    assert code == 0, err
    code, out, err = run(["slam", tmp_path / "r.mcap", "--particles", "2,3", "-o", tmp_path / "sw", "-q", "--jobs", "1"])
    assert code == 0, err
    assert out == "" and err == ""
    assert (tmp_path / "sw" / "summary.csv").exists()
