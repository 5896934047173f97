"""How far a run's heading wanders from the truth, against dead reckoning's.

Usage: python benchmarks/heading_drift.py RUN_DIR [RUN_DIR ...] [--window 40] [--png drift.png]

Each RUN_DIR is the output of ``fastmap slam`` on a simulator log (it has ``/truth/pose``).
Prints, per run, the RMS change of the heading error over every ``--window`` iterations (a
random walk's step: the estimate's and dead reckoning's) and the largest heading error; with
``--png``, a plot of both heading errors (degrees) over time. Without a prior map, an estimate
whose heading steps by as much as the motion model's proposal (``motion.noise_scale`` x the
simulated wheel mismatch) is a random walk the readings do not hold.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from loop5_vs_dpslam import run_trajectory  # noqa: E402

from fastmap_cli.slam import inputs  # noqa: E402
from fastmap_cli.slam.evaluation import metrics  # noqa: E402
from fastmap_cli.slam.params import SlamParams  # noqa: E402


def heading_errors(run_dir: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(times s (K,), estimate's heading error rad (K,), dead reckoning's (K,)) of a run."""
    log = json.loads((run_dir / "metrics.json").read_text())["log"]
    job = inputs.load_job(log, SlamParams(prior="none"))
    if job.data.truth is None:
        raise SystemExit(f"{log}: no /truth/pose (not a simulator log)")
    truth = metrics.interpolate_poses(job.times, job.data.truth_t, job.data.truth)
    est = run_trajectory(run_dir)
    th = np.unwrap(truth[:, 2])
    return job.times - job.times[0], np.unwrap(est[:, 2]) - th, np.unwrap(job.reference[:, 2]) - th


def step_rms(err: np.ndarray, window: int) -> float:
    """RMS change of ``err`` over consecutive windows of ``window`` samples."""
    d = np.diff(err[::window])
    return float(np.sqrt(np.mean(d * d))) if len(d) else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--window", type=int, default=40, help="iterations per random-walk step")
    ap.add_argument("--png", type=Path)
    a = ap.parse_args()
    rows = []
    print(f"{'run':48s} {'step RMS deg: estimate':>23s} {'dead reckoning':>15s} {'max |error| deg: estimate':>26s} "
          f"{'dead reckoning':>15s}")
    for run in a.runs:
        t, e, d = heading_errors(run)
        rows.append((run, t, e, d))
        print(f"{run.name:48s} {math.degrees(step_rms(e, a.window)):23.1f} {math.degrees(step_rms(d, a.window)):15.1f} "
              f"{math.degrees(np.max(np.abs(e))):26.0f} {math.degrees(np.max(np.abs(d))):15.0f}")
    if a.png:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(len(rows), 1, figsize=(8, 2.6 * len(rows)), sharex=True, squeeze=False)
        for ax, (run, t, e, d) in zip(axes[:, 0], rows):
            ax.plot(t, np.degrees(e), color="tab:red", label="estimate")
            ax.plot(t, np.degrees(d), color="tab:orange", label="dead reckoning")
            ax.axhline(0.0, color="0.6", lw=0.8)
            ax.set_ylabel("heading error (deg)")
            ax.set_title(run.name, fontsize=9)
            ax.legend(loc="lower left", fontsize=8)
        axes[-1, 0].set_xlabel("time (s)")
        fig.tight_layout()
        fig.savefig(a.png, dpi=110)
        print(f"wrote {a.png}")


if __name__ == "__main__":
    main()
