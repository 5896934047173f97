"""The original DP-SLAM's stored loop5 trajectory and its conversion to a job's centre poses."""

from __future__ import annotations

import numpy as np
import pytest

from fastmap_cli.slam.benches import accuracy
from fastmap_cli.slam.benches.dpslam_reference import (
    FLAT_TRAJECTORY,
    SEEDED_TRAJECTORIES,
    read_trajectory,
    reference_poses,
)


@pytest.mark.parametrize("path", [FLAT_TRAJECTORY, *SEEDED_TRAJECTORIES.values()])
def test_the_stored_trajectories_are_loop5s_whole_run(path):
    idx, poses = read_trajectory(path)
    assert idx[0] == 0 and idx[-1] == 550 and np.all(np.diff(idx) > 0) and len(idx) == 531
    assert np.allclose(poses[0], [0.0, 0.0, 0.001])
    length = np.hypot(*np.diff(poses[:, :2], axis=0).T).sum()
    assert 50.0 < length < 65.0                          # the loop is ~56 m of odometry


def test_reference_poses_are_centre_poses_in_the_odometry_frame(tmp_path):
    # odometry: 4 scans driving along heading 0.5 rad from (1, 2), 0.1 m apart
    h = 0.5
    odom = np.array([[1 + 0.1 * k * np.cos(h), 2 + 0.1 * k * np.sin(h), h] for k in range(4)])
    # DP-SLAM's laser poses (frame: first pose at the origin, heading 0.001), scan 1 skipped
    csv = tmp_path / "t.csv"
    csv.write_text("# test\nscan_index,x,y,theta\n0,0,0,0.001\n2,0.25,0,0.001\n3,0.35,0,0.001\n")
    out = reference_poses(odom, 0.4, csv)
    assert np.allclose(out[0], odom[0])                  # the first pose is the odometry's
    # scan 2 is 0.25 m along the DP-SLAM frame's x axis, which the frame's start heading (0.001)
    # puts at h - 0.001; laser and centre move alike when the heading holds
    a = h - 0.001
    assert np.allclose(out[2, :2], odom[0, :2] + 0.25 * np.array([np.cos(a), np.sin(a)]), atol=1e-9)
    assert out[2, 2] == pytest.approx(h)
    # the skipped scan 1 is scan 0 moved by the odometry between them
    assert np.allclose(out[1], odom[1], atol=1e-9)
    with pytest.raises(ValueError, match="beyond"):
        reference_poses(odom[:3], 0.4, csv)


def test_closed_means_the_offset_and_a_score_below_dpslams_own():
    """The closure line's score bound sits below the original DP-SLAM's own 0.49."""
    assert accuracy._closed(0.45, 0.03) and not accuracy._closed(0.45, 0.2) and not accuracy._closed(0.3, 0.03)


def test_the_bench_counts_the_seeds_on_which_the_original_closes():
    def ref(seed, score, offset):
        return {"case": f"loop5 original DP-SLAM 0.1.1, as shipped, seed {seed}", "kind": "reference", "seed": seed,
                "diverged": [], "closure_score": score, "closure_offset_m": offset}
    lines = accuracy.targets([ref(1, 0.49, 0.03), ref(3, 0.6, 0.09), ref(9, 0.0, 1.04)])
    assert any(ln.startswith("(ref)") and "2 of 3" in ln and "1.04" in ln for ln in lines), lines
    assert not any(ln.startswith(("met", "MISSED")) and "original" in ln for ln in lines)
