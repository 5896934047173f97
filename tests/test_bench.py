"""The SLAM benchmark: the issue's sensor load, its table and JSON (never its timings)."""

from __future__ import annotations

import json

import numpy as np

from fastmap_cli.devices.sim.run import run_sim
from fastmap_cli.slam import inputs as R
from fastmap_cli.slam.benches import benchmark as B
from fastmap_cli.slam.models import observation as ob
from fastmap_cli.slam.params import SlamParams
from tests.cli_runner import run_cli


def test_full_load_is_one_reading_of_every_sensor(tmp_path):
    log = tmp_path / "run.mcap"
    run_sim("corridor", log, seed=2, progress=None)
    params = SlamParams()
    data = R.read_log(log)
    its = R.build_iterations(data, params)
    full = B.every_sensor(its, data.description, params)
    assert len(full) == len(its)
    for it, f in zip(its, full):
        kinds = f.beams[:, ob.B_KIND]
        assert np.sum(kinds == ob.KIND_LINE) == 6 and np.sum(kinds == ob.KIND_FAN) == 6
        # each sensor once: six distinct mounts per kind
        for kind in (ob.KIND_LINE, ob.KIND_FAN):
            mounts = f.beams[kinds == kind][:, ob.B_MX:ob.B_YAW + 1]
            assert len(np.unique(mounts, axis=0)) == 6
        # the real readings come first, unchanged; padded ones sit at a valid pose slot
        assert np.array_equal(f.beams[:len(it.beams)], it.beams)
        assert f.beams[:, ob.B_SLOT].max() < len(f.taus)
        assert np.all(f.beams[:, ob.B_RANGE] > 0)


def test_bench_writes_a_row_per_configuration(tmp_path):
    log = tmp_path / "run.mcap"
    run_sim("corridor", log, seed=2, progress=None)
    out = tmp_path / "bench.json"
    code, stdout, stderr = run_cli(["bench", "--particles", "5,20", "--resolution", "0.1", "--iterations", "3",
                                    "--log", log, "--json", out])
    assert code == 0, stderr
    rows = json.loads(out.read_text())
    assert [(r["impl"], r["particles"]) for r in rows] == [("shared", 5), ("naive", 5), ("shared", 20), ("naive", 20)]
    for r in rows:
        assert r["iterations"] == 3 and r["resolution"] == 0.1
        assert r["sonar_per_iteration"] == 6.0 and r["ir_per_iteration"] == 6.0
        assert r["mean_s"] > 0 and r["p95_s"] >= r["mean_s"] * 0.5 and r["peak_memory_mb"] > 0
        assert r["cells_per_s"] > 0
    assert "speedup_vs_reference" in rows[0] and "speed-up over the reference at 0.10 m" in stdout
    # where the shared grid's time goes: every phase timed, together the whole iteration
    for r in rows[::2]:
        ms = r["phase_ms"]
        assert list(ms) == list(B.PHASES) + ["other"]
        assert ms["score"] > 0 and ms["write"] > 0 and ms["motion"] > 0
        assert min(ms.values()) >= 0 and abs(sum(ms.values()) - 1000 * r["mean_s"]) < 1e-6 * 1000 * r["mean_s"] + 1e-9
    assert f"N=20 res=0.10 threads=1: motion {rows[2]['phase_ms']['motion']:.1f} score" in stdout


def test_thread_counts_take_turns_in_one_process(tmp_path):
    log = tmp_path / "run.mcap"
    run_sim("corridor", log, seed=2, progress=None)
    out = tmp_path / "bench.json"
    code, stdout, stderr = run_cli(["bench", "--particles", "20", "--resolution", "0.1", "--iterations", "3",
                                    "--threads", "2", "--no-reference", "--log", log, "--json", out])
    assert code == 0, stderr
    rows = json.loads(out.read_text())
    assert [(r["threads"], r["interleaved_with"]) for r in rows] == [(1, [2]), (2, [1])]
    assert all(r["iterations"] == 3 and r["mean_s"] > 0 for r in rows)
    assert rows[0]["peak_memory_mb"] == rows[1]["peak_memory_mb"]   # one process
    assert rows[1]["speedup_vs_1_thread"] == rows[0]["mean_s"] / rows[1]["mean_s"]
    code, _, stderr = run_cli(["bench", "--particles", "20", "--resolution", "0.1", "--iterations", "3",
                               "--threads", "2", "--separate", "--no-reference", "--log", log, "--json", out])
    assert code == 0, stderr
    assert [r["interleaved_with"] for r in json.loads(out.read_text())] == [[], []]


def test_target_lines_say_met_or_missed():
    def row(impl, n, mean, mb=100.0, up=None):
        r = {"impl": impl, "particles": n, "resolution": 0.05, "mean_s": mean, "peak_memory_mb": mb}
        if up is not None:
            r["speedup_vs_reference"] = up
        return r
    rows = [row("shared", 100, 0.01, up=3.0), row("shared", 1000, 0.09, up=4.0), row("shared", 10000, 1.2, mb=3000.0)]
    lines = B.target_lines(rows)
    assert "target 1000 particles <= 0.1 s/iteration: 0.090 s, met" in lines
    assert "target 10000 particles <= 1 s/iteration: 1.200 s, MISSED" in lines
    assert any(line.startswith("target time(10000) / time(1000) <= 11: 13.3, MISSED") for line in lines)
    assert any(line.startswith("target memory at 10000 <= 2 GiB: 3000 MB, MISSED") for line in lines)
    assert any(line.endswith("3.0x, 4.0x, met") for line in lines)
    rows[1]["speedup_vs_reference"] = 2.0     # no longer growing with N
    assert any(line.endswith("3.0x, 2.0x, MISSED") for line in B.target_lines(rows))


def test_bench_rejects_bad_options(tmp_path):
    code, _, stderr = run_cli(["bench", "--particles", "10,x"])
    assert code == 2 and "--particles" in stderr
    code, _, stderr = run_cli(["bench", "--iterations", "1"])
    assert code == 2 and "--iterations" in stderr
    code, _, stderr = run_cli(["bench", "--log", tmp_path / "missing.mcap"])
    assert code == 2 and "no such file" in stderr
