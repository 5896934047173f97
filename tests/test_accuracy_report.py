"""The accuracy benchmark's summary of a case: changed objects found and which were missed."""

from __future__ import annotations

from fastmap_cli.slam.benches import accuracy as A


def _run(seed: int, rect_found: bool, bin_erased: bool) -> dict:
    return {"seed": seed, "ate_m": 0.03, "dead_reckoning_ate_m": 0.3, "final_pose_error_m": 0.02,
            "map_precision": 0.9, "map_recall": 0.9, "map_f1": 0.9, "seconds_per_iteration_mean": 0.1,
            "map_png": f"s{seed}.png",
            "changed_objects": [
                {"id": "rect_bin", "change": "removed", "true_cells": 20, "detected": rect_found},
                {"id": "old_bin", "change": "added", "prior_cells": 30, "erased": bin_erased},
                {"id": "crate", "change": "moved", "prior_cells": 10, "erased": True, "true_cells": 12,
                 "detected": True},
            ]}


def test_missed_changed_objects_are_counted_per_seed():
    case = A.Case("sim", "cluttered", 1000, True, 0.05, (1, 2, 3))
    row = A.summarise(case, [_run(1, False, True), _run(2, False, False), _run(3, True, True)])
    assert row["changed_found_share"] == 6 / 9
    assert row["changed_missed"] == {"rect_bin (removed)": 2, "old_bin (added)": 1}
    table = A.format_table([row])
    assert "changed objects not found (in how many of 3 seeds): old_bin (added) 1, rect_bin (removed) 2" in table
    row = A.summarise(case, [_run(s, True, True) for s in (1, 2, 3)])
    assert row["changed_found_share"] == 1.0 and row["changed_missed"] == {}
    assert "not found" not in A.format_table([row])
