"""Sweeps of the real SLAM over tiny simulated logs: pool vs Dask, dead workers, resume, errors."""

from __future__ import annotations

import csv
import glob
import json
import os
import signal
import threading
import time
from pathlib import Path

import pytest

from fastmap_cli.errors import UserError
from fastmap_cli.slam.flat_params import params_from_flat
from fastmap_cli.sweep.cli_glue import parse_sweep_options, run_sweep_command
from fastmap_cli.sweep.runner import run_sweep
from fastmap_cli.sweep.summary import MEASURED
from tests.cli_runner import run_cli as run

JOB_FILES = {"done.json", "map.png", "metrics.json", "result.mcap"}


@pytest.fixture(scope="session")
def tiny_logs(tmp_path_factory):
    """Two 3 s simulated runs of the corridor course (11 motion ticks each)."""
    d = tmp_path_factory.mktemp("logs")
    paths = []
    for seed in (1, 2):
        p = d / f"corridor{seed}.mcap"
        code, _, err = run(["sim", "corridor", "--duration", "3", "--seed", str(seed), "-q", "-o", str(p)])
        assert code == 0, err
        paths.append(str(p))
    return paths


def _volatile(column: str) -> bool:
    """Measurements of the run (time, memory, which worker), not results of the filter."""
    return column in MEASURED or "seconds" in column or column.endswith("peak_memory_mb")


def _results(rows):
    return [{k: v for k, v in r.items() if not _volatile(k)} for r in rows]


def _statuses(outdir: Path) -> list[str]:
    with open(outdir / "summary.csv", newline="") as f:
        return [r["status"] for r in csv.DictReader(f)]


def _killer(out: Path, killed: dict) -> threading.Thread:
    """A thread that SIGKILLs the worker process of the first job seen running in ``out``."""

    def kill_first_running():
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            for marker in glob.glob(str(out / "*" / "running.json")):
                try:
                    info = json.loads(Path(marker).read_text())
                except (OSError, ValueError):
                    continue
                killed["job_id"] = info["job_id"]
                os.kill(info["pid"], signal.SIGKILL)
                return
            time.sleep(0.005)

    t = threading.Thread(target=kill_first_running, daemon=True)
    t.start()
    return t


def test_pool_and_dask_give_the_same_eight_complete_rows(tiny_logs, tmp_path):
    from distributed import LocalCluster

    grid = parse_sweep_options(particles="4,8", resolution="0.05,0.1", sets=["motion.translation_noise=0.03,0.06"])
    pool = run_sweep(tiny_logs[:1], grid, tmp_path / "pool", jobs=2, seed=11)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        # a Dask worker killed mid-sweep: the scheduler reruns its task elsewhere, nothing is lost
        killed: dict = {}
        killer = _killer(tmp_path / "dask", killed)
        dask = run_sweep(tiny_logs[:1], grid, tmp_path / "dask", scheduler=cluster.scheduler_address, seed=11)
        killer.join()
    assert "job_id" in killed

    for res in (pool, dask):
        assert (res.total, res.done, res.failed, res.skipped) == (8, 8, 0, 0)
        assert all(r["status"] == "done" and r["error"] == "" for r in res.rows)
        assert _statuses(res.outdir) == ["done"] * 8
    assert pool.columns == dask.columns
    assert _results(pool.rows) == _results(dask.rows)
    assert len({r["seed"] for r in pool.rows}) == 8 and len({r["ate_m"] for r in pool.rows}) > 1
    for c in ("particles", "resolution", "motion.translation_noise", "seed", "ate_m", "map_f1",
              "seconds_per_iteration_mean", "seconds", "peak_memory_mb", "status", "error"):
        assert c in pool.columns
    assert all(r["peak_memory_mb"] > 10 and r["seconds"] > 0 for r in pool.rows + dask.rows)
    for r in pool.rows:  # every job folder is a complete slam OUTDIR, the same on both backends
        a, b = pool.outdir / r["job_id"], dask.outdir / r["job_id"]
        assert {p.name for p in a.iterdir()} == {p.name for p in b.iterdir()} == JOB_FILES
        assert (a / "map.png").read_bytes() == (b / "map.png").read_bytes()

    # a job folder is what a single slam run with that job's parameters writes
    row = pool.rows[5]
    params = {k: row[k] for k in ("particles", "resolution", "motion.translation_noise", "seed")}
    from fastmap_cli.slam.run import run_slam

    single = run_slam(tiny_logs[0], params_from_flat(params), tmp_path / "single")
    assert (tmp_path / "single" / "map.png").read_bytes() == (pool.outdir / row["job_id"] / "map.png").read_bytes()
    assert single["ate_m"] == row["ate_m"] and single["seed"] == row["seed"]

    # resume: the same sweep again runs nothing and gives the same table
    again = run_sweep(tiny_logs[:1], grid, tmp_path / "pool", jobs=2, seed=11)
    assert (again.done, again.skipped, again.failed) == (0, 8, 0)
    assert _results(again.rows) == _results(pool.rows)


def test_killed_worker_fails_only_its_job_and_the_rerun_finishes(tiny_logs, tmp_path):
    grid = parse_sweep_options(particles="4,8", resolution="0.05,0.1")
    out = tmp_path / "sweep"
    killed: dict = {}
    killer = _killer(out, killed)
    first = run_sweep(tiny_logs, grid, out, jobs=2, seed=5)
    killer.join()
    assert "job_id" in killed
    assert (first.total, first.done, first.failed) == (8, 7, 1)
    failed = [r for r in first.rows if r["status"] == "failed"]
    assert failed[0]["job_id"] == killed["job_id"]
    assert "worker process died" in failed[0]["error"] and "SIGKILL" in failed[0]["error"]
    assert sorted(_statuses(out)) == ["done"] * 7 + ["failed"]
    assert not (out / killed["job_id"] / "done.json").exists()
    assert json.loads((out / killed["job_id"] / "failed.json").read_text())["status"] == "failed"

    second = run_sweep(tiny_logs, grid, out, jobs=2, seed=5)
    assert (second.done, second.skipped, second.failed) == (1, 7, 0)
    assert _statuses(out) == ["done"] * 8
    redone = next(r for r in second.rows if r["job_id"] == killed["job_id"])
    assert {p.name for p in (out / killed["job_id"]).iterdir()} == JOB_FILES
    assert redone["ate_m"] is not None
    # the other seven rows are the ones from the first run, untouched
    firsts = {r["job_id"]: r for r in first.rows}
    assert all(_results([r]) == _results([firsts[r["job_id"]]]) for r in second.rows if r["job_id"] != killed["job_id"])


def test_a_job_that_raises_is_a_failed_row_and_the_others_go_on(tiny_logs, tmp_path):
    bad = tmp_path / "broken.mcap"
    bad.write_bytes(b"this is not an MCAP file at all" * 10)
    grid = parse_sweep_options(particles="4")
    out = tmp_path / "sweep"
    with pytest.raises(UserError) as e:
        run_sweep_command([tiny_logs[0], str(bad)], grid, out, jobs=2, seed=1, progress=False)
    assert "1 of 2 jobs failed" in e.value.one_line() and "\n" not in e.value.one_line()
    rows = {r["log"]: r for r in csv.DictReader(open(out / "summary.csv", newline=""))}
    assert rows["corridor1.mcap"]["status"] == "done" and rows["corridor1.mcap"]["ate_m"] != ""
    assert rows["broken.mcap"]["status"] == "failed" and "broken.mcap" in rows["broken.mcap"]["error"]
    failed = json.loads((out / rows["broken.mcap"]["job_id"] / "failed.json").read_text())
    assert "Traceback" in failed["traceback"]


@pytest.mark.parametrize("kwargs,needle", [
    ({"particles": "ten"}, "--particles: 'ten' is not a whole number"),
    ({"particles": "4", "sets": ["motion.bogus=1,2"]}, "unknown parameter"),
    ({"particles": "4", "sets": ["nogroup.x=1,2"]}, "unknown group"),
])
def test_bad_values_stop_the_sweep_before_any_job(tiny_logs, tmp_path, kwargs, needle):
    out = tmp_path / "sweep"
    with pytest.raises(UserError) as e:
        grid = parse_sweep_options(**kwargs)
        run_sweep_command(tiny_logs, grid, out, jobs=2, progress=False)
    assert needle in e.value.one_line()
    assert not out.exists()


def test_missing_log_is_a_user_error_before_any_job(tiny_logs, tmp_path):
    with pytest.raises(UserError, match="no such log file"):
        run_sweep([tiny_logs[0], str(tmp_path / "nope.mcap")], parse_sweep_options(particles="4"), tmp_path / "o")
    assert not (tmp_path / "o").exists()


def _alive(pid: int) -> bool:
    """True if process ``pid`` exists and is not a zombie (waiting to be reaped)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return True


INTERRUPTED_SWEEP = """
import sys
from fastmap_cli.sweep.cli_glue import parse_sweep_options, run_sweep_command
if __name__ == "__main__":
    try:
        run_sweep_command(sys.argv[2:], parse_sweep_options(particles=",".join(str(n) for n in range(60, 160, 10))),
                          sys.argv[1], jobs=1, seed=3)
    except KeyboardInterrupt:
        sys.exit(130)
"""


def test_interrupted_sweep_keeps_what_is_done_and_the_rerun_finishes(tiny_logs, tmp_path):
    import subprocess
    import sys

    script = tmp_path / "sweep_script.py"
    script.write_text(INTERRUPTED_SWEEP)
    out = tmp_path / "sweep"
    proc = subprocess.Popen([sys.executable, str(script), str(out), tiny_logs[0]], stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not glob.glob(str(out / "*" / "done.json")) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.01)
    running = [json.loads(Path(m).read_text())["pid"] for m in glob.glob(str(out / "*" / "running.json"))]
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    statuses = _statuses(out)
    assert len(statuses) == 10 and "done" in statuses and "pending" in statuses, statuses
    n_done = statuses.count("done")
    assert not [pid for pid in running if _alive(pid)]  # the worker processes stopped with the sweep
    again = run_sweep([tiny_logs[0]], parse_sweep_options(particles=",".join(str(n) for n in range(60, 160, 10))),
                      out, jobs=2, seed=3)
    assert again.skipped == n_done and again.done == 10 - n_done and again.failed == 0
    assert _statuses(out) == ["done"] * 10
