"""Picture: a fastmap loop5 run's trajectory next to the original DP-SLAM's, mapped alike.

    python benchmarks/loop5_vs_dpslam.py loop5.mcap RUN_DIR OUT.png [REFERENCE.csv]

Both maps are the scores' map (``outputs.laser_scores``: prior at full weight, fixed beams):
one noise-free particle writing every scan at the trajectory's poses, so the two pictures
differ only by the trajectories.
Left: RUN_DIR/result.mcap's estimate (or, for a ``.csv``, another stored DP-SLAM trajectory); right:
DP-SLAM 0.1.1's stored trajectory (``fastmap_cli/slam/dpslam_loop5_trajectory.csv``, or REFERENCE.csv).
Prints both trajectories' scores.
"""

from __future__ import annotations

import math
import sys
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

from fastmap_cli.log import LogReader
from fastmap_cli.render import render_map_png
from fastmap_cli.slam import inputs, outputs
from fastmap_cli.slam.benches.dpslam_reference import TRAJECTORY, reference_poses
from fastmap_cli.slam.params import SlamParams


def run_trajectory(run_dir: Path) -> np.ndarray:
    msg = LogReader(run_dir / "result.mcap").read_topic("/slam/trajectory")[0][1]
    return np.array([[p["position"]["x"], p["position"]["y"],
                      2 * math.atan2(p["orientation"]["z"], p["orientation"]["w"])] for p in msg["poses"]])


def main(log: str, run_dir: str, out: str, reference: str = str(TRAJECTORY)) -> None:
    params = SlamParams(particles=50)
    job = inputs.load_job(log, params)
    mount = float(job.data.mount[0])

    def stored(path: str) -> tuple[str, np.ndarray]:
        return "DP-SLAM 0.1.1 " + Path(path).stem, reference_poses(job.reference, mount, Path(path))

    left = stored(run_dir) if run_dir.endswith(".csv") else ("fastmap", run_trajectory(Path(run_dir)))
    trajectories = dict([left, stored(reference)])
    geo = job.geometry
    panels = []
    with tempfile.TemporaryDirectory() as tmp:
        for k, (name, poses) in enumerate(trajectories.items()):
            s = outputs.laser_scores(job, params, poses)
            loop = s["loop"] or {}
            title = (f"{name}: scan consistency {s['scan_consistency']:.3f}, loop closure offset "
                     f"{loop.get('closure_offset_m', float('nan')):.2f} m")
            print(title)
            png = Path(tmp) / f"{k}.png"
            render_map_png(png, s["map"], geo.origin, geo.resolution, title=title,
                           trajectories={"estimate": poses})
            panels.append(Image.open(png).convert("RGB"))
    h = max(p.height for p in panels)
    sheet = Image.new("RGB", (sum(p.width for p in panels), h), "white")
    x = 0
    for p in panels:
        sheet.paste(p, (x, 0))
        x += p.width
    sheet.thumbnail((2400, 1400))
    sheet.save(out)


if __name__ == "__main__":
    if len(sys.argv) not in (4, 5):
        sys.exit(__doc__)
    main(*sys.argv[1:])
