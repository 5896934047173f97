"""The original DP-SLAM's loop5 trajectory as a yardstick for fastmap's loop5 scores.

``dpslam_loop5_trajectory.csv`` (beside this file) holds the laser poses that DP-SLAM 0.1.1,
as shipped (two levels), gives the scans of its own loop5.log (``_seedN`` files: the same
program with its SEED set to N); ``dpslam_loop5_flat_trajectory.csv``
those of its flat filter alone (one level, otherwise as shipped). ``reference_poses`` turns them into the
robot-centre poses of a loop5 job's scans, in the job's odometry frame, so that
``outputs.laser_scores`` scores them exactly as it scores a fastmap run.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fastmap_cli.kinematics import wrap_angle
from fastmap_cli.slam.evaluation.metrics import align_start
from fastmap_cli.slam.filters.hierarchy import compose, relative

TRAJECTORY = Path(__file__).with_name("dpslam_loop5_trajectory.csv")            # as shipped: two levels
FLAT_TRAJECTORY = Path(__file__).with_name("dpslam_loop5_flat_trajectory.csv")  # its flat filter alone
# As shipped, by DP-SLAM's seed (its SEED; the Mersenne Twister it seeds makes every seed odd, so
# 1, 3, 5, 7, 9 are its first five distinct runs): how reliably the original closes loop5.
SEEDED_TRAJECTORIES = {1: TRAJECTORY} | {
    s: Path(__file__).with_name(f"dpslam_loop5_trajectory_seed{s}.csv") for s in (3, 5, 7, 9)}


def read_trajectory(path: Path = TRAJECTORY) -> tuple[np.ndarray, np.ndarray]:
    """(scan indices (M,) int, laser poses (M, 3) m / rad) from a ``scan_index,x,y,theta`` CSV."""
    lines = [ln for ln in Path(path).read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    rows = np.loadtxt(lines[1:], delimiter=",", ndmin=2)       # lines[0]: the column names
    return rows[:, 0].astype(np.int64), rows[:, 1:4]


def reference_poses(odometry: np.ndarray, mount_x: float, path: Path = TRAJECTORY) -> np.ndarray:
    """(K, 3) robot-centre poses for a log's K scans, whose raw odometry (K, 3) is given.

    The laser poses become centre poses (the laser sits ``mount_x`` m ahead of the centre);
    the whole path is moved rigidly so that its first pose is the odometry's; a scan that
    DP-SLAM skipped gets the pose of the scan before it moved by the odometry between them.
    """
    odometry = np.asarray(odometry, np.float64)
    idx, lp = read_trajectory(path)
    if idx.max() >= len(odometry):
        raise ValueError(f"{path}: scan {idx.max()} beyond the log's {len(odometry)} scans")
    centre = lp.copy()
    centre[:, 0] -= mount_x * np.cos(lp[:, 2])
    centre[:, 1] -= mount_x * np.sin(lp[:, 2])
    out = np.full((len(odometry), 3), np.nan)
    out[idx] = align_start(centre, odometry[idx[0]])
    for k in np.flatnonzero(np.isnan(out[:, 0])):
        j = k - 1 if k > 0 else idx[0]
        out[k] = compose(out[j][None], relative(odometry[j], odometry[k])[None, None])[0, 0]
    out[:, 2] = wrap_angle(out[:, 2])
    return out
