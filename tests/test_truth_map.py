"""The map of the true path: the sensors' and map model's limit, scored as a run's map is."""

from __future__ import annotations

from pathlib import Path

import pytest

from fastmap_cli.devices.sim.run import run_sim
from fastmap_cli.errors import UserError
from fastmap_cli.importers.dpslam import import_dpslam
from fastmap_cli.slam import inputs
from fastmap_cli.slam.benches import accuracy as A
from fastmap_cli.slam.benches.truth_map import truth_path_map, truth_path_scores
from fastmap_cli.slam.outputs import map_report
from fastmap_cli.slam.params import SlamParams


@pytest.fixture(scope="module")
def misplaced_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("truthmap") / "mis.mcap"
    run_sim("assault_misplaced_bin", path, seed=2, progress=None)
    return path


def test_the_true_path_maps_the_misplaced_bin(misplaced_log):
    r = truth_path_scores(misplaced_log, SlamParams(particles=1, seed=1))
    assert r["map_f1"] >= 0.9
    (obj,) = r["changed_objects"]
    assert obj["erased"] and obj["detected"], obj


def test_a_path_off_the_truth_maps_worse(misplaced_log):
    """Without a prior, the same readings written 15 cm off the true path make a worse map."""
    params = SlamParams(particles=1, seed=1, prior="none")
    job = inputs.load_job(misplaced_log, params)
    truth = truth_path_scores(misplaced_log, params)
    true_xy = job.data.truth[:, :2].copy()
    job.data.truth = job.data.truth + [0.0, 0.15, 0.0]   # the path 15 cm off: the walls land 3 cells away
    off = map_report(true_xy, job.truth_course, job.prior_course, job.geometry, truth_path_map(job, params), params)
    assert off["map_f1"] < truth["map_f1"] - 0.1, (off["map_f1"], truth["map_f1"])


def test_a_log_without_a_true_path_is_refused_in_one_line(tmp_path):
    laser = tmp_path / "loop5.mcap"
    import_dpslam(Path(__file__).parent / "data" / "loop5_excerpt.log", laser)
    with pytest.raises(UserError, match="cannot be scored"):
        truth_path_scores(laser, SlamParams(particles=1))


def test_the_row_says_what_the_true_path_misses_too():
    def run(seed, rect_found):
        objs = [{"id": "rect_bin", "change": "removed", "true_cells": 20, "detected": rect_found}]
        return {"seed": seed, "ate_m": 0.03, "dead_reckoning_ate_m": 0.3, "final_pose_error_m": 0.02,
                "map_precision": 0.9, "map_recall": 0.9, "map_f1": 0.9, "seconds_per_iteration_mean": 0.1,
                "map_png": "x.png", "changed_objects": objs,
                "truth_path": {"map_f1": 0.95, "changed_objects": [dict(objs[0], detected=seed == 1)]}}
    case = A.Case("sim", "cluttered", 1000, True, 0.05, (1, 2))
    row = A.summarise(case, [run(1, False), run(2, False)])
    assert row["truth_map_f1_median"] == 0.95 and row["truth_changed_found_share"] == 0.5
    table = A.format_table([row])
    assert "not found with the true path either (in how many of 2 seeds): rect_bin (removed) 1" in table
    assert any("the true path's map: 50%" in t for t in A.targets([row]))
