"""The SLAM benchmark (issue 8): seconds per filter iteration, shared grid vs grid per particle.

Runs on a fixed simulated assault-course log (seed 0, 5 % motion noise) with the grid
widened to 15 x 15 m. The default load ("full") is the issue's: every iteration scores one
reading of each of the 6 sonars and 6 IR sensors (a sensor without a new reading repeats its
last one). Each configuration runs in its own subprocess so that its peak memory is its
own; JIT compile (or cache load) time is measured apart by a warm-up on a tiny map before
the timed iterations, and the shared grid runs the iterations once untimed first (its map's
memory mapped: see ``run_interleaved``). "cells/s" counts the cells the scoring traverses
(the lines of every reading, traced to the range plus the likelihood window) per second.
"""

from __future__ import annotations

import json
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from fastmap_cli.slam.sharedmap.dpmap import PHASES as MAP_PHASES

MAP_SIZE = 15.0


def make_log(path: Path, seed: int = 0) -> Path:
    from fastmap_cli.devices.sim.run import run_sim

    if not path.exists():
        run_sim("assault", path, seed=seed, progress=None)
    return path


def _cells_traced(its, params, geo, start) -> np.ndarray:
    """Cells the scoring traces per particle and iteration (from the dead-reckoned pose)."""
    from fastmap_cli.kinematics import integrate_pose
    from fastmap_cli.slam.models import observation as ob
    from fastmap_cli.slam.models.raytrace import trace

    pose = np.asarray(start, np.float64)
    out = []
    for it in its:
        n = 0
        for b in it.beams:
            tau = it.taus[int(b[ob.B_SLOT])]
            p = integrate_pose(pose, it.motion, tau * (it.t1 - it.t0))
            c, s = math.cos(p[2]), math.sin(p[2])
            ox, oy = p[0] + c * b[ob.B_MX] - s * b[ob.B_MY], p[1] + s * b[ob.B_MX] + c * b[ob.B_MY]
            length = ob.trace_length(b[ob.B_RANGE], b[ob.B_SIGMA], params.model.k_sigma, geo.resolution)
            for k in range(int(b[ob.B_LINES])):
                ang = ob.fan_angle(p[2] + b[ob.B_YAW], b[ob.B_HALF], int(b[ob.B_LINES]), k)
                n += len(trace(ox, oy, ang, length, geo.origin, geo.resolution, geo.shape)[0])
        out.append(n)
        pose = integrate_pose(pose, it.motion, it.t1 - it.t0)
    return np.asarray(out, np.float64)


def every_sensor(its, description: dict, params) -> list:
    """The iterations padded to one reading of every sensor (the "full" load).

    A sensor without a reading in an iteration repeats its last range (before its first:
    the middle of its range), taken at the iteration's last pose slot.
    """
    from dataclasses import replace

    from fastmap_cli.robot_description import sensor_mounts
    from fastmap_cli.slam.models import observation as ob
    from fastmap_cli.slam.models import sensor_models as sm

    kinds = [(ob.KIND_LINE, sensor_mounts(description, "ir"), params.ir, sm.ir_rows),
             (ob.KIND_FAN, sensor_mounts(description, "sonar"), params.sonar, sm.sonar_rows)]
    last = [np.full(len(m), (p.min_range + min(p.max_range, 3.0)) / 2) for _, m, p, _ in kinds]
    out = []
    for it in its:
        rows = [it.beams]
        taus = it.taus if len(it.taus) else np.array([1.0])
        for (kind, mounts, p, make), lr in zip(kinds, last):
            seen = np.zeros(len(mounts), bool)
            for b in it.beams[it.beams[:, ob.B_KIND] == kind]:
                i = np.flatnonzero(np.all(mounts == b[ob.B_MX:ob.B_YAW + 1], axis=1))
                if len(i):
                    seen[i[0]] = True
                    lr[i[0]] = b[ob.B_RANGE]
            miss = np.flatnonzero(~seen)
            if len(miss):
                rows.append(make(miss, lr[miss], np.full(len(miss), len(taus) - 1), mounts, p))
        out.append(replace(it, taus=taus, beams=np.concatenate(rows)))
    return out


def run_interleaved(log: Path, particles: int, resolution: float, impl: str, iterations: int, seed: int = 0,
                    readings: str = "full", threads: tuple[int, ...] = (1,),
                    warm_runs: int | None = None) -> list[dict]:
    """Time the shared grid at every thread count of ``threads`` on the same iterations, in
    this process; returns one row per thread count.

    With several counts the log is run once per count, each run switching the thread count
    every iteration (run k times iteration i on ``threads[(i + k) % T]``): the filter gives
    the same particles and maps on any number of threads, so every iteration is timed once on
    each count, and a change in the machine's speed (a shared host's load moves it by 10-50 %
    within minutes) falls on all counts alike. Peak memory is then the process's, for all.

    The shared grid first runs the iterations once untimed (``warm_runs``): a fresh process
    pays for the first touch of the memory its map grows into (page faults: at 1,000
    particles, 26,000 of them and 0.4 s of kernel time over 20 iterations, against 1,400 and
    0.02 s once mapped), once per run, and it does not shrink with threads, so a short cold
    run understates the threads' speed-up a long run sees (same code, same hour: 1,000
    particles 1.83x cold against 1.92x warm, 10,000 1.88x against 1.98x).
    """
    from fastmap_cli.slam import inputs as I
    from fastmap_cli.slam import run as R
    from fastmap_cli.slam.filters.particle import ParticleFilter
    from fastmap_cli.slam.models import observation as ob
    from fastmap_cli.slam.models.motion import OmniMotion
    from fastmap_cli.slam.params import SlamParams
    from fastmap_cli.slam.sharedmap.dpmap import GridGeometry, SharedMap
    from fastmap_cli.slam.sharedmap.reference import NaiveMap

    jit_s = R.warm_up(max(threads))
    params = SlamParams(particles=particles, resolution=resolution, prior="none", seed=seed)
    params.model.readings = "latest" if readings == "full" else readings
    data = I.read_log(log)
    its = I.build_iterations(data, params)
    its = its[:iterations] if iterations > 0 else its
    if readings == "full":
        its = every_sensor(its, data.description, params)
    start = np.asarray(data.course.start, np.float64)
    x0, y0, x1, y1 = data.course.world
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    geo = GridGeometry.covering(cx - MAP_SIZE / 2, cy - MAP_SIZE / 2, cx + MAP_SIZE / 2, cy + MAP_SIZE / 2, resolution)
    model = ob.model_from_params(params)
    cls = SharedMap if impl == "shared" else NaiveMap
    motion = OmniMotion(params.motion, float(data.description["wheels"]["base_radius"]))
    if impl == "naive":
        # warm the reference's own kernels too
        w = NaiveMap(2, GridGeometry(0, 0, 0.1, 8, 8), model)
        f = ParticleFilter(w, (0.4, 0.4, 0.0), np.random.default_rng(0), motion, params.filter)
        t = time.perf_counter()
        f.step(I.Iteration(0.0, 0.3, np.array([0.05, 0, 0]), np.zeros(1), _tiny_beam(its)))
        jit_s += time.perf_counter() - t
    seconds = np.zeros((len(threads), len(its)))
    phases = np.zeros((len(threads), len(PHASES)))   # summed seconds per thread count
    map_mb = 0.0
    if warm_runs is None:
        warm_runs = 1 if impl == "shared" else 0
    for k in range(-warm_runs, len(threads)):   # k < 0: untimed
        dpmap = cls(particles, geo, model, threads=max(threads))   # NaiveMap takes and ignores threads
        R.settle_memory()
        pf = ParticleFilter(dpmap, start, np.random.default_rng(seed), motion, params.filter, keep_history=False)
        for i, it in enumerate(its):
            c = (i + k) % len(threads)
            dpmap.threads = threads[c]
            before = phase_seconds(pf)
            step_s = pf.step(it).seconds
            if k >= 0:
                seconds[c, i] = step_s
                phases[c] += phase_seconds(pf) - before
        map_mb = max(map_mb, dpmap.nbytes() / 2**20)
        del pf, dpmap
    cells = _cells_traced(its, params, geo, start) * particles
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    shared = {  # what the rows of all thread counts have in common
        "impl": impl, "particles": particles, "resolution": resolution, "iterations": len(its),
        "map_cells": geo.n_cells, "readings": readings,
        "beams_per_iteration": float(np.mean([len(i.beams) for i in its])),
        "sonar_per_iteration": float(np.mean([np.sum(i.beams[:, 0] == 1) for i in its])),
        "ir_per_iteration": float(np.mean([np.sum(i.beams[:, 0] == 0) for i in its])),
        "jit_s": jit_s, "peak_memory_mb": peak, "map_memory_mb": map_mb,
    }
    return [{**shared, "threads": t, "interleaved_with": [u for u in threads if u != t],
             "mean_s": float(sec.mean()), "p95_s": float(np.percentile(sec, 95)),
             "cells_per_s": float(cells.sum() / sec.sum()), "phase_ms": phase_ms(ph, sec)}
            for t, sec, ph in zip(threads, seconds, phases)]


# where an iteration's time goes: the filter's motion step, then the shared map's steps
PHASES = ("motion",) + MAP_PHASES


def phase_seconds(pf) -> np.ndarray:
    """The seconds filter ``pf`` has spent so far in each of ``PHASES`` (zeros for a map
    that does not time its steps: the reference)."""
    spent = getattr(pf.map, "phase_s", {})
    return np.array([pf.motion_s] + [spent.get(name, 0.0) for name in MAP_PHASES])


def phase_ms(summed: np.ndarray, seconds: np.ndarray) -> dict:
    """Milliseconds per iteration in each phase, and ``other`` (what the iteration spent
    outside them: weights, resampling, bookkeeping)."""
    n = max(len(seconds), 1)
    out = {name: 1000.0 * float(v) / n for name, v in zip(PHASES, summed)}
    out["other"] = 1000.0 * float(seconds.sum() - summed.sum()) / n
    return out


def _tiny_beam(its):
    for it in its:
        if len(it.beams):
            b = it.beams[:1].copy()
            b[:, 1] = 0
            return b
    raise RuntimeError("log has no readings")


def naive_bytes(particles: int, resolution: float) -> int:
    n = int(math.ceil(MAP_SIZE / resolution)) ** 2
    return particles * n * 12


def run_table(particles=(10, 100, 1000, 10000), resolutions=(0.05, 0.10), iterations: int = 0,
              reference: bool = True, reference_max_gb: float = 6.0, log: Path | None = None,
              progress=print, readings: str = "full", threads=(1,), interleave: bool = True) -> list[dict]:
    """Every configuration in its own subprocess; rows for the shared grid (one per thread
    count: with ``interleave``, timed in one process on alternate iterations, see
    ``run_interleaved``; else each in its own process, one after the other) and the
    reference (one thread)."""
    tmp = Path(tempfile.gettempdir()) / "fastmap-bench"
    tmp.mkdir(exist_ok=True)
    log = make_log(log or tmp / "assault-seed0.mcap")
    rows = []
    together = interleave and len(threads) > 1
    for res in resolutions:
        for n in particles:
            runs = [("shared", tuple(threads))] if together else [("shared", (t,)) for t in threads]
            if reference:
                runs.append(("naive", (1,)))
            for impl, ts in runs:
                if impl == "naive" and naive_bytes(n, res) > reference_max_gb * 2**30:
                    rows.append({"impl": impl, "particles": n, "resolution": res, "threads": 1, "skipped":
                                 f"needs {naive_bytes(n, res) / 2**30:.1f} GiB of grids (> {reference_max_gb:g})"})
                    progress(f"  {impl:6s} N={n:<6d} res={res:.2f}: skipped ({rows[-1]['skipped']})")
                    continue
                cmd = [sys.executable, "-m", "fastmap_cli.slam.benches.benchmark", "--one", str(log), str(n), str(res),
                       impl, str(iterations), readings, ",".join(map(str, ts))]
                env = dict(os.environ, NUMBA_NUM_THREADS=str(max(ts)), OMP_NUM_THREADS="1")
                done = subprocess.run(cmd, capture_output=True, text=True, env=env)
                if done.returncode != 0:
                    raise RuntimeError(f"benchmark run failed: {done.stderr.strip().splitlines()[-1:]}")
                for row in json.loads(done.stdout.strip().splitlines()[-1]):
                    rows.append(row)
                    progress(f"  {impl:6s} N={n:<6d} res={res:.2f} threads={row['threads']}: {row['mean_s']:.4f} "
                             f"s/iteration (p95 {row['p95_s']:.4f}), {row['peak_memory_mb']:.0f} MB")
    by = {(r["particles"], r["resolution"]): r for r in rows if r["impl"] == "naive" and "mean_s" in r}
    one = {(r["particles"], r["resolution"]): r for r in rows if r["impl"] == "shared" and r["threads"] == 1}
    for r in rows:
        if r["impl"] == "shared" and r["threads"] == 1 and (r["particles"], r["resolution"]) in by:
            r["speedup_vs_reference"] = by[(r["particles"], r["resolution"])]["mean_s"] / r["mean_s"]
        if r["impl"] == "shared" and "mean_s" in r and (r["particles"], r["resolution"]) in one:
            r["speedup_vs_1_thread"] = one[(r["particles"], r["resolution"])]["mean_s"] / r["mean_s"]
    return rows


# issue 8's targets at 5 cm on the 15 x 15 m map: seconds per iteration, and memory at 10,000
TARGETS = {1000: 0.10, 10000: 1.0}
TARGET_RATIO = 11.0
TARGET_MEMORY_MB = 2048.0


# issue 16's, with 2 threads on this 2-core machine: speed-up over 1 thread, seconds per iteration
THREAD_SPEEDUP = 1.8
THREAD_TARGETS = {1000: 0.05, 10000: 0.5}


def target_lines(rows: list[dict]) -> list[str]:
    """One line per target of issues 8 (one thread) and 16 (two threads) that these rows
    measure: the number and met / missed."""
    shared = {r["particles"]: r for r in rows if r["impl"] == "shared" and "mean_s" in r and r["resolution"] == 0.05
              and r.get("threads", 1) == 1}
    two = {r["particles"]: r for r in rows if r["impl"] == "shared" and "mean_s" in r and r["resolution"] == 0.05
           and r.get("threads") == 2}
    out = []

    def verdict(ok: bool) -> str:
        return "met" if ok else "MISSED"

    for n, limit in TARGETS.items():
        if n in shared:
            t = shared[n]["mean_s"]
            out.append(f"target {n} particles <= {limit:g} s/iteration: {t:.3f} s, {verdict(t <= limit)}")
    if 1000 in shared and 10000 in shared:
        ratio = shared[10000]["mean_s"] / shared[1000]["mean_s"]
        out.append(f"target time(10000) / time(1000) <= {TARGET_RATIO:g}: {ratio:.1f}, "
                   f"{verdict(ratio <= TARGET_RATIO)}")
    if 10000 in shared:
        mb = shared[10000]["peak_memory_mb"]
        out.append(f"target memory at 10000 <= 2 GiB: {mb:.0f} MB, {verdict(mb <= TARGET_MEMORY_MB)}")
    ups = [(n, r["speedup_vs_reference"]) for n, r in sorted(shared.items())
           if n >= 100 and "speedup_vs_reference" in r]
    if ups:
        faster = all(u > 1.0 for _, u in ups)
        growing = all(b[1] > a[1] for a, b in zip(ups, ups[1:]))
        out.append("target faster than the reference at >= 100, growing with N: "
                   + ", ".join(f"{u:.1f}x" for _, u in ups) + f", {verdict(faster and growing)}")
    for n, limit in THREAD_TARGETS.items():
        if n in two:
            r = two[n]
            if "speedup_vs_1_thread" in r:
                up = r["speedup_vs_1_thread"]
                out.append(f"target 2 threads >= {THREAD_SPEEDUP:g}x 1 thread at {n} particles: {up:.2f}x, "
                           f"{verdict(up >= THREAD_SPEEDUP)}")
            out.append(f"target {n} particles on 2 threads <= {limit:g} s/iteration: {r['mean_s']:.3f} s, "
                       f"{verdict(r['mean_s'] <= limit)}")
    if 10000 in two:
        mb = two[10000]["peak_memory_mb"]
        out.append(f"target memory at 10000 on 2 threads <= 2 GiB: {mb:.0f} MB, {verdict(mb <= TARGET_MEMORY_MB)}")
    return out


def format_table(rows: list[dict]) -> str:
    head = (f"{'impl':7s} {'N':>6s} {'res':>5s} {'thr':>3s} {'sonar+ir':>8s} {'mean s/it':>10s} {'p95 s/it':>9s} "
            f"{'Mcells/s':>9s} {'peak MB':>8s} {'jit s':>6s} {'vs ref':>7s} {'vs 1 thr':>8s}")
    lines = [head, "-" * len(head)]
    for r in rows:
        if "skipped" in r:
            lines.append(f"{r['impl']:7s} {r['particles']:>6d} {r['resolution']:>5.2f}  skipped: {r['skipped']}")
            continue
        sp = f"{r['speedup_vs_reference']:.1f}x" if "speedup_vs_reference" in r else ""
        st = f"{r['speedup_vs_1_thread']:.2f}x" if "speedup_vs_1_thread" in r and r.get("threads", 1) > 1 else ""
        beams = f"{r['sonar_per_iteration']:.1f}+{r['ir_per_iteration']:.1f}"
        lines.append(f"{r['impl']:7s} {r['particles']:>6d} {r['resolution']:>5.2f} {r.get('threads', 1):>3d} "
                     f"{beams:>8s} {r['mean_s']:>10.4f} {r['p95_s']:>9.4f} {r['cells_per_s'] / 1e6:>9.1f} "
                     f"{r['peak_memory_mb']:>8.0f} {r['jit_s']:>6.2f} {sp:>7s} {st:>8s}")
    timed = [r for r in rows if r["impl"] == "shared" and "phase_ms" in r]
    if timed:
        lines.append("where an iteration's time goes (ms): " + ", ".join(PHASES) + ", other")
        for r in timed:
            ms = r["phase_ms"]
            lines.append(f"  N={r['particles']} res={r['resolution']:.2f} threads={r.get('threads', 1)}: "
                         + " ".join(f"{name} {ms[name]:.1f}" for name in PHASES + ("other",)))
    shared = {(r["particles"], r["resolution"]): r for r in rows if r["impl"] == "shared" and "mean_s" in r
              and r.get("threads", 1) == 1}
    for res in sorted({k[1] for k in shared}):
        if (1000, res) in shared and (10000, res) in shared:
            ratio = shared[(10000, res)]["mean_s"] / shared[(1000, res)]["mean_s"]
            lines.append(f"time(10000) / time(1000) at {res:.2f} m: {ratio:.1f}")
        ups = [(n, r["speedup_vs_reference"]) for (n, rr), r in sorted(shared.items())
               if rr == res and "speedup_vs_reference" in r]
        if ups:
            lines.append(f"speed-up over the reference at {res:.2f} m: "
                         + ", ".join(f"{u:.1f}x at N={n}" for n, u in ups))
    return "\n".join(lines + target_lines(rows))


def main(argv=None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "--one":
        log, n, res, impl, iters, readings = argv[1], int(argv[2]), float(argv[3]), argv[4], int(argv[5]), argv[6]
        threads = tuple(int(t) for t in argv[7].split(",")) if len(argv) > 7 else (1,)
        print(json.dumps(run_interleaved(Path(log), n, res, impl, iters, readings=readings, threads=threads)))
        return
    raise SystemExit("use benchmarks/bench_slam.py or `fastmap bench`")


if __name__ == "__main__":
    main()
