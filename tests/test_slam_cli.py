"""`fastmap slam` end to end: outputs, result channels, and the one-line errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fastmap_cli.devices.sim.run import run_sim
from fastmap_cli.log import LogReader, LogWriter, seconds_to_ns, validate_message
from fastmap_cli.log import foxglove as fx
from fastmap_cli.robot_description import thesis_robot
from tests.cli_runner import run_cli


@pytest.fixture(scope="module")
def sim_logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("slamcli")
    run_sim("assault_misplaced_bin", d / "mis.mcap", seed=2, progress=None)
    return d


def test_slam_writes_results(sim_logs, tmp_path):
    out = tmp_path / "out"
    code, stdout, err = run_cli(["slam", sim_logs / "mis.mcap", "--particles", "60", "-o", out, "-q"])
    assert code == 0, err
    assert sorted(p.name for p in out.iterdir()) == ["map.png", "metrics.json", "result.mcap"]
    metrics = json.loads((out / "metrics.json").read_text())
    for key in ("ate_m", "dead_reckoning_ate_m", "final_pose_error_m", "map_precision", "map_recall", "map_f1",
                "particles", "iterations", "seconds_per_iteration_mean", "seconds_per_iteration_p95",
                "peak_memory_mb", "changed_objects"):
        assert key in metrics, key
    assert stdout + err == ""  # -q: no progress and no summary line (issue 14)
    r = LogReader(out / "result.mcap")
    counts = r.counts()
    n = metrics["iterations"]
    for topic in ("/slam/pose", "/slam/dead_reckoning", "/slam/particles", "/slam/stats"):
        assert counts[topic] == n, topic
    assert counts["/slam/map"] >= 1 and counts["/slam/prior_map"] == 1 and counts["/slam/top_maps/0"] == 1
    assert {"robot", "source", "slam"} <= set(r.metadata)
    for topic, schema in (("/slam/pose", "foxglove.PoseInFrame"), ("/slam/particles", "foxglove.PosesInFrame"),
                          ("/slam/map", "foxglove.Grid"), ("/slam/stats", "fastmap.FilterStats")):
        _, msg = r.read_topic(topic)[-1]
        validate_message(schema, msg)
    stats = [m for _, m in r.read_topic("/slam/stats")]
    assert all(s["n_particles"] == 60 and s["distinct_parents"] >= 1 for s in stats)
    occ, origin, res = fx.grid_from_message(r.read_topic("/slam/map")[-1][1])
    assert res == 0.05 and np.nanmax(occ) <= 1.0 and np.isnan(occ).any()
    # the misplaced round bin (thesis fig. 6.30): erased where the prior had it, mapped where it is
    (row,) = [c for c in metrics["changed_objects"] if c["id"] == "round_bin"]
    assert row["erased"] and row["detected"]


def write_raw(path, topics=("/motor/pots", "/ir/adc", "/us/ticks"), n=12, robot=True):
    meta = {"source": {"kind": "simulator", "course": None, "seed": 0, "version": "0.1.0"}}
    if robot:
        meta["robot"] = thesis_robot()
    with LogWriter(path, metadata=meta) as w:
        for i in range(n):
            t = round(i * 0.1, 3)
            if "/motor/pots" in topics and i % 3 == 0:
                w.write("/motor/pots", seconds_to_ns(t), {"t": t, "pots": [51, 51, 90],
                                                          "velocity": {"vx": 0.2, "vy": 0.0, "omega": 0.0}})
            if "/ir/adc" in topics:
                w.write("/ir/adc", seconds_to_ns(t), {"t": t, "adc": [200, 60, 60, 60, 60, 60]})
            if "/us/ticks" in topics:
                w.write("/us/ticks", seconds_to_ns(t), {"t": t, "ticks": [60, 0, 0, 0, 0, 0],
                                                        "sample_t": [t] * 6})


def test_slam_on_a_log_without_course_or_truth(tmp_path):
    write_raw(tmp_path / "raw.mcap")
    code, _, err = run_cli(["slam", tmp_path / "raw.mcap", "--particles", "5", "-o", tmp_path / "o", "-q"])
    assert code == 0, err
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["iterations"] == 4 and "ate_m" not in m and m["prior"] is None


def one_line_error(argv):
    code, _, err = run_cli(argv)
    assert code == 2, err
    assert err.startswith("fastmap: error:") and err.count("\n") == 1, err
    return err


def test_bad_inputs_give_one_line_and_exit_2(tmp_path, sim_logs):
    out = tmp_path / "o"
    assert "no such file" in one_line_error(["slam", tmp_path / "missing.mcap", "-o", out])
    (tmp_path / "empty.mcap").write_bytes(b"")
    assert "empty" in one_line_error(["slam", tmp_path / "empty.mcap", "-o", out])
    with LogWriter(tmp_path / "nomsg.mcap", metadata={"robot": thesis_robot()}):
        pass
    assert "no messages" in one_line_error(["slam", tmp_path / "nomsg.mcap", "-o", out])
    write_raw(tmp_path / "nomotion.mcap", topics=("/ir/adc",))
    assert "/motor/pots" in one_line_error(["slam", tmp_path / "nomotion.mcap", "-o", out])
    write_raw(tmp_path / "noranges.mcap", topics=("/motor/pots",))
    assert "range readings" in one_line_error(["slam", tmp_path / "noranges.mcap", "-o", out])
    write_raw(tmp_path / "norobot.mcap", robot=False)
    assert "robot" in one_line_error(["slam", tmp_path / "norobot.mcap", "-o", out])
    log = sim_logs / "mis.mcap"
    assert "bogus.yaml" in one_line_error(["slam", log, "-o", out, "--prior", tmp_path / "bogus.yaml"])
    assert "--set" in one_line_error(["slam", log, "-o", out, "--set", "model.readings=sometimes"])
    assert "unknown parameter" in one_line_error(["slam", log, "-o", out, "--set", "motion.speed=2"])
    assert "number" in one_line_error(["slam", log, "-o", out, "--set", "motion.noise_scale=big"])
    assert "--resolution" in one_line_error(["slam", log, "-o", out, "--resolution", "0"])
    assert "--particles" in one_line_error(["slam", log, "-o", out, "--particles", "0"])
    (tmp_path / "file").write_text("x")
    assert "not a directory" in one_line_error(["slam", log, "-o", tmp_path / "file"])
    assert not out.exists()
