"""Threads (issue 16): the map kernels on T threads give the results of one thread, bit for bit."""

from __future__ import annotations

import json

import numpy as np
import pytest
from numba import njit, prange

from fastmap_cli.cores import threads_per_job
from fastmap_cli.errors import UserError
from fastmap_cli.slam.filters.particle import ParticleFilter
from fastmap_cli.slam.inputs import load_job
from fastmap_cli.slam.params import SlamParams
from fastmap_cli.slam.run import run_slam
from fastmap_cli.slam.sharedmap import dpmap, threaded
from fastmap_cli.slam.sharedmap.atomic_counter import fetch_add
from fastmap_cli.slam.sharedmap.dpmap import SharedMap
from tests.cli_runner import run_cli
from tests.test_slam_mechanisms import CORRIDOR_30, assert_pinned, digest, pinned_logs

# what may differ between two runs of the same job: the clock and the process's memory
TIMING = {"seconds_per_iteration_mean", "seconds_per_iteration_p95", "seconds_total", "jit_seconds",
          "peak_memory_mb"}


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    return pinned_logs(tmp_path_factory.mktemp("threads"))


@pytest.fixture
def threaded_calls(monkeypatch):
    """Threads for every step, however small (these jobs are below the size where they pay),
    counting the calls of the threaded kernels (``_absorb_pairs``: merges of pruning on threads)."""
    calls = {"evaluate": 0, "insert": 0, "_absorb_pairs": 0}
    monkeypatch.setattr(dpmap, "PARALLEL_MIN_CELLS", 0)   # read by every new SharedMap
    def counting(name):
        kernel = getattr(threaded, name)

        def counted(*args, **kw):
            calls[name] += 1
            return kernel(*args, **kw)
        return counted

    for name in calls:
        monkeypatch.setattr(threaded, name, counting(name))
    return calls


def _same_run(a, b) -> None:
    assert digest(a / "result.mcap") == digest(b / "result.mcap")
    ma, mb = (json.loads((d / "metrics.json").read_text()) for d in (a, b))
    assert {k: v for k, v in ma.items() if k not in TIMING} == {k: v for k, v in mb.items() if k not in TIMING}
    assert (a / "map.png").read_bytes() == (b / "map.png").read_bytes()


def test_two_threads_keep_the_pinned_results_of_one(logs, tmp_path, threaded_calls):
    """The digest pinned in test_slam_mechanisms (one thread, commit 848dfa0), now on 2 and 3 threads."""
    p = SlamParams(particles=30, seed=5)
    for t in (1, 2, 3):
        run_slam(logs["corridor"], p, tmp_path / f"t{t}", threads=t)
    assert threaded_calls["evaluate"] >= 40 and threaded_calls["insert"] >= 40
    assert threaded_calls["_absorb_pairs"] >= 10
    assert_pinned(tmp_path / "t2" / "result.mcap", CORRIDOR_30)
    _same_run(tmp_path / "t1", tmp_path / "t2")
    _same_run(tmp_path / "t1", tmp_path / "t3")


def test_prior_surfaces_on_threads(logs, tmp_path, threaded_calls):
    """``map.prior_surfaces`` changes the scores (not the pinned results) and gives the same
    results on 1 and 2 threads."""
    p = SlamParams(particles=30, seed=5).with_overrides(["map.prior_surfaces=true"])
    for t in (1, 2):
        run_slam(logs["corridor"], p, tmp_path / f"t{t}", threads=t)
    assert threaded_calls["evaluate"] >= 15
    assert digest(tmp_path / "t1" / "result.mcap") not in CORRIDOR_30
    _same_run(tmp_path / "t1", tmp_path / "t2")


def test_laser_candidates_and_two_levels_on_threads(logs, tmp_path, threaded_calls):
    """The laser defaults (candidates culled in passes: scored on one thread, written on
    threads), candidates without culling (scored on threads too), the hierarchy, and
    no-return readings as free space."""
    p = SlamParams(particles=12, seed=3, resolution=0.1)
    no_cull = p.with_overrides(["laser.cull=0"])
    two = p.with_overrides(["hierarchy.segment=6", "hierarchy.particles=4", "hierarchy.candidates=3"])
    free = no_cull.with_overrides(["laser.no_return_range=7.95"])   # the excerpt has 85 no-returns
    for name, params in (("cull", p), ("nocull", no_cull), ("two", two), ("free", free)):
        before = dict(threaded_calls)
        for t in (1, 2):
            run_slam(logs["excerpt"], params, tmp_path / f"{name}{t}", threads=t)
        _same_run(tmp_path / f"{name}1", tmp_path / f"{name}2")
        assert threaded_calls["insert"] - before["insert"] >= 15, name
        if name in ("nocull", "free"):
            assert threaded_calls["evaluate"] - before["evaluate"] >= 15


def _filter_run(job, params, threads, reserve, steps, pool_slots=None):
    m = SharedMap(params.particles, job.geometry, job.model, prior_d=job.prior[0], prior_h=job.prior[1],
                  threads=threads, reserve=reserve, pool_slots=pool_slots)
    pf = ParticleFilter(m, job.start, np.random.default_rng(7), job.motion, job.filter_params)
    for it in job.iterations[:steps]:
        pf.step(it)
    return m, pf


def test_every_particles_map_is_the_same_when_tables_fill_up(logs, threaded_calls):
    """With tiny first tables every survivor fills its table and resumes in later rounds:
    still every particle's map, and the tree, as with one thread."""
    params = SlamParams(particles=40, seed=1)
    job = load_job(logs["corridor"], params)
    one, pf1 = _filter_run(job, params, 1, 1.0, 25)
    assert threaded_calls["insert"] == 0
    # (2, 1.0) on a small pool: it fills while the first tables are handed out (their blocks
    # not yet emptied) and is grown or compacted under them
    for threads, reserve, slots in ((2, 0.02, None), (4, 1.0, None), (2, 1.0, 1 << 14)):
        many, pf = _filter_run(job, params, threads, reserve, 25, slots)
        assert many.check() == []
        np.testing.assert_array_equal(pf.poses, pf1.poses)
        np.testing.assert_array_equal(many.node, one.node)
        assert many.grid_entries == one.grid_entries
        for j in range(params.particles):
            for a, b in zip(one.cell_values(j), many.cell_values(j)):
                np.testing.assert_array_equal(a, b)
    assert threaded_calls["insert"] >= 2 * 15 and threaded_calls["_absorb_pairs"] >= 10


def test_any_cut_into_pieces_gives_the_same_maps(logs, threaded_calls, monkeypatch):
    """However many pieces a walk is cut into (one per thread, or more, taken as threads come
    free), every particle's map and pose are those of one thread."""
    params = SlamParams(particles=40, seed=2)
    job = load_job(logs["corridor"], params)
    one, pf1 = _filter_run(job, params, 1, 1.0, 20)
    for per_thread in (1, 7):
        monkeypatch.setattr(threaded, "PIECES_PER_THREAD", per_thread)
        many, pf = _filter_run(job, params, 2, 1.0, 20)
        np.testing.assert_array_equal(pf.poses, pf1.poses)
        np.testing.assert_array_equal(pf.logw, pf1.logw)
        for j in range(0, params.particles, 3):
            for a, b in zip(one.cell_values(j), many.cell_values(j)):
                np.testing.assert_array_equal(a, b)
    assert threaded_calls["evaluate"] >= 2 * 15


@njit(parallel=True)
def _take_all(workers, n):
    counter = np.zeros(1, np.int64)
    taken = np.zeros(n, np.int64)
    by = np.zeros(workers, np.int64)
    for w in prange(workers):
        while True:
            c = fetch_add(counter, 0, 1)
            if c >= n:
                break
            taken[c] += 1
            by[w] += 1
    return taken, by, counter


def test_the_atomic_counter_hands_out_every_piece_once():
    taken, by, final = _take_all(2, 200_000)
    assert (taken == 1).all()
    assert by.sum() == 200_000 and final[0] == 200_000 + 2   # each worker's last take finds none left


def test_threads_per_job_never_oversubscribes():
    assert threads_per_job(None, 1, cores=8) == 8
    assert threads_per_job(None, 3, cores=8) == 2
    assert threads_per_job(None, 16, cores=8) == 1
    assert threads_per_job(4, 2, cores=8) == 4
    assert threads_per_job(1, 16, cores=8) == 1
    with pytest.raises(UserError, match="4 jobs x 4 threads is more than the 8 cores"):
        threads_per_job(4, 4, cores=8)
    with pytest.raises(UserError, match="at least 1"):
        threads_per_job(0, 1, cores=8)


def test_bad_threads_is_one_line(logs, tmp_path):
    code, out, err = run_cli(["slam", str(logs["corridor"]), "--threads", "0", "-o", str(tmp_path / "o")])
    assert code == 2 and "--threads: must be at least 1, got 0" in err and "Traceback" not in err + out
    assert not (tmp_path / "o").exists()


def test_a_sweep_refuses_more_threads_than_cores(logs, tmp_path):
    code, out, err = run_cli(["slam", str(logs["corridor"]), "--particles", "5,6", "--jobs", "2", "--threads", "4096",
                              "-o", str(tmp_path / "sweep")])
    assert code == 2 and "2 jobs x 4096 threads is more than the" in err and "Traceback" not in err + out
    assert not (tmp_path / "sweep").exists()


WARM_CHECK = """
import sys
from numba.core.registry import CPUDispatcher
from fastmap_cli.slam import run as R
from fastmap_cli.slam.params import SlamParams

def compiled():
    return {(m.__name__, n) for m in list(sys.modules.values()) if m and m.__name__.startswith("fastmap_cli")
            for n, f in vars(m).items() if isinstance(f, CPUDispatcher) and f.signatures}

threads = int(sys.argv[3])
seconds = R.warm_up(threads)
assert 0.0 < seconds < 900.0, seconds   # what it returns: the seconds it took
before = compiled()
R.run_slam(sys.argv[1], SlamParams(particles=200, seed=1), sys.argv[2], threads=threads)
print(sorted(compiled() - before))
"""


@pytest.mark.parametrize("threads", [1, 2])
def test_the_warm_up_compiles_every_kernel_a_run_calls(logs, tmp_path, threads):
    """A kernel first called inside the timed iterations would compile there (10 s, once
    after each kernel change): in a fresh process, a run on T threads after ``warm_up(T)``
    compiles (or loads) nothing new."""
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", WARM_CHECK, str(logs["corridor"]), str(tmp_path / "o"),
                          str(threads)], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "[]", out
