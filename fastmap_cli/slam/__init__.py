"""DP-SLAM for infrared lines and sonar fans with a global prior map (thesis chapter 4).

Modules, bottom up:

- ``params``: the parameters of one job (a dataclass tree, ``--set group.name=value``).
- ``flat_params``: a job's parameters from the flat form of the command line and the sweep.
- ``sensor_models``: raw values (IR ADC, sonar ticks) to metres, per-beam noise, beam tables.
- ``motion``: omni-wheel motion sampled from pot codes with proportional noise.
- ``raytrace``: grid traversal (Amanatides-Woo) with the distance travelled in each cell.
- ``observation``: opacity, stop probabilities and the measurement likelihood of a line.
- ``ancestry``: the ancestry tree (prune, merge, Euler-tour intervals, invariants).
- ``grid``: the ONE shared grid: per node hash tables of cell entries in pooled arrays.
- ``scoring``: one particle's readings scored against a dense map (shared by both maps).
- ``walk``: the depth-first walk that lays each node's entries over the root's dense arrays.
- ``dp_kernels``: the numba kernels that score particles against, and write into, the grid.
- ``dpmap``: the Python object tying tree and grid together (evaluate / commit / maps).
- ``reference``: a naive grid-per-particle implementation of the same maths (tests, benchmark).
- ``prior``: the global map laid in under the root node.
- ``filters``: the particle filter (``particle``: propose, weigh, resample, write) and its
  resampling schemes (``resampling``: log weights, ESS, systematic and distinct resampling).
- ``divergence``: the guard that tells when a run's estimate left the grid or collapsed.
- ``occupancy``: a particle's map as an occupancy array (d, h counts to 0..1, NaN unknown).
- ``metrics``: trajectory and map errors against the truth.
- ``inputs``: a log turned into iterations (each with its own motion), grid, prior, motion model.
- ``outputs``: result.mcap, the final maps, metrics.json, map.png.
- ``run``: one job: inputs -> map and filter -> the loop -> outputs (``run_slam``).
- ``consistency``: scan consistency and loop closure of a trajectory (laser logs).
- ``benchmark``: seconds per iteration, shared grid vs the reference (``fastmap bench``).
"""

import hashlib as _hashlib
from pathlib import Path as _Path

# numba's on-disk cache (cache=True) is keyed on each function's own source file only; a
# kernel that inlines helpers from another module keeps stale machine code when only the
# helper's file changes. So: one hash over all kernel sources, and the package's numba
# cache files are dropped whenever it changes.
_KERNEL_SOURCES = ("raytrace.py", "observation.py", "grid.py", "ancestry.py", "dp_kernels.py", "reference.py",
                   "motion.py", "scoring.py", "walk.py")


def _refresh_numba_cache() -> None:
    here = _Path(__file__).resolve().parent
    try:
        digest = _hashlib.sha256(b"".join((here / n).read_bytes() for n in _KERNEL_SOURCES)).hexdigest()
        cache = here / "__pycache__"
        stamp = cache / "kernels.sha256"
        if stamp.exists() and stamp.read_text().strip() == digest:
            return
        cache.mkdir(exist_ok=True)
        for f in list(cache.glob("*.nbi")) + list(cache.glob("*.nbc")):
            f.unlink(missing_ok=True)
        stamp.write_text(digest + "\n")
    except OSError:
        pass  # read-only install: numba falls back to compiling in memory


_refresh_numba_cache()
