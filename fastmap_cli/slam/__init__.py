"""DP-SLAM for infrared lines and sonar fans with a global prior map (thesis chapter 4).

Sub-packages, bottom up:

- ``models``: the sensor and motion models: ``raytrace`` (grid traversal with the distance in
  each cell), ``observation`` (opacity, stop probabilities, the likelihood of a line),
  ``scoring`` (one particle's readings against a dense map), ``sensor_models`` (IR ADC and
  sonar ticks to metres, beam tables), ``laser`` (laser scans), ``motion`` (omni-wheel motion
  from pot codes), ``odometry`` (rot-trans-rot and DP-SLAM's C/D/T model with drift terms).
- ``sharedmap``: the ONE grid all particles share: ``ancestry`` (the tree), ``grid`` (per node
  hash tables of cell entries), ``walk`` (laying node entries over the root's dense arrays),
  ``dp_kernels`` (score and write through the tree), ``dpmap`` (the Python object), ``prior``
  (the global map under the root), ``occupancy`` (a map as 0..1 / NaN), ``reference`` (a naive
  grid per particle, same maths, for tests and the benchmark).
- ``filters``: ``particle`` (propose, weigh, resample, write; candidate over-sampling and
  culling), ``resampling`` (log weights, ESS, systematic and distinct resampling),
  ``divergence`` (the guard that tells when an estimate left the grid or collapsed).

The job, on top: ``params`` / ``flat_params`` (parameters), ``inputs`` (a log turned into
iterations, grid, prior and motion model; ``budget`` and ``log_checks`` refuse what cannot
run), ``run`` (``run_slam``: inputs -> map and filter -> loop -> outputs), ``outputs``
(result.mcap, metrics.json, map.png; ``map_updates``, ``foxglove_topics``).

Below the job's outputs, ``evaluation``: how good a result is: ``metrics`` (errors and map
scores against the truth), ``consistency`` (scan consistency and loop closure of a laser
trajectory), ``sim_facts`` (the simulator's facts about a run).

On top of the job, ``benches``: what runs jobs to measure them: ``benchmark`` (speed),
``accuracy`` (the accuracy suite and its targets), ``truth_map`` (the map of the true path:
what the sensors can show at best), ``likelihood_profile`` (the readings scored around the
true path), ``dpslam_reference`` (the original DP-SLAM's loop5 trajectories as a yardstick).
"""

import hashlib as _hashlib
from pathlib import Path as _Path

# numba's on-disk cache (cache=True) is keyed on each function's own source file only; a
# kernel that inlines helpers from another module keeps stale machine code when only the
# helper's file changes. So: one hash over all kernel sources, and the package's numba
# cache files are dropped whenever it changes.
_KERNEL_SOURCES = ("models/raytrace.py", "models/observation.py", "models/scoring.py", "models/motion.py",
                   "sharedmap/grid.py", "sharedmap/ancestry.py", "sharedmap/walk.py", "sharedmap/dp_kernels.py",
                   "sharedmap/threaded.py", "sharedmap/reference.py", "filters/resampling.py")
_KERNEL_DIRS = ("models", "sharedmap", "filters")


def _refresh_numba_cache() -> None:
    here = _Path(__file__).resolve().parent
    try:
        digest = _hashlib.sha256(b"".join((here / n).read_bytes() for n in _KERNEL_SOURCES)).hexdigest()
        stamp = here / "__pycache__" / "kernels.sha256"
        if stamp.exists() and stamp.read_text().strip() == digest:
            return
        for d in _KERNEL_DIRS:
            cache = here / d / "__pycache__"
            for f in list(cache.glob("*.nbi")) + list(cache.glob("*.nbc")):
                f.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(digest + "\n")
    except OSError:
        pass  # read-only install: numba falls back to compiling in memory


_refresh_numba_cache()
