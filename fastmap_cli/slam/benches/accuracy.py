"""The accuracy benchmark (issue 13): trajectories and maps against the truth, met or MISSED.

A fixed suite of SLAM jobs, run one after the other in this process (one core):

- simulated courses (every bundled course), ``seeds`` seeds each, motion noise 5 %, 1,000
  particles with the course's prior map; the long loop also without a prior; with
  ``full``: 5 % and 10 % noise, 100, 1,000 and 10,000 particles, with and without prior;
- loop5, the original DP-SLAM's laser log (when a path to it is given), 50 particles for
  every seed and 1,000 particles for the first.

Each group of seeds gives one row: ATE / dead-reckoning ATE (median and worst), final pose
error, map precision / recall / F1, the share of changed objects found, seconds per
iteration; loop5 rows give scan consistency, the loop-closure score and offset and the run's
CPU seconds. ``targets(rows)`` turns the rows into the issue's target lines.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from fastmap_cli.slam.params import SlamParams

LONG_LOOP = "long_loop"
# courses made for this benchmark, driven by a robot that steers on its true pose (an operator
# watching): on dead reckoning it would leave the course; its commands still drift (fastmap sim --steer)
STEER_ON_TRUTH = ("long_loop", "rooms", "cluttered")
LOOP5_PARTICLES = 50


@dataclass(frozen=True)
class Case:
    """One row of the suite: a log family, a setting, several seeds."""

    kind: str                       # "sim" or "loop5"
    course: str                     # course name (sim) or "loop5"
    particles: int
    prior: bool = True
    noise: float = 0.05
    seeds: tuple[int, ...] = (1, 2, 3, 4, 5)
    sets: tuple[str, ...] = field(default=())

    @property
    def label(self) -> str:
        if self.kind == "loop5":
            return f"loop5 {self.particles}p"
        prior = "prior" if self.prior else "no prior"
        return f"{self.course} {int(round(self.noise * 100))}% {self.particles}p {prior}"


def bundled_courses() -> list[str]:
    from fastmap_cli.course import COURSES_DIR

    return sorted(p.stem for p in Path(COURSES_DIR).glob("*.yaml"))


def suite(courses: list[str], seeds: tuple[int, ...], full: bool = False, loop5: bool = True,
          sets: tuple[str, ...] = ()) -> list[Case]:
    """The default suite, or with ``full`` the whole grid of noise x particles x prior."""
    cases = []
    noises = (0.05, 0.10) if full else (0.05,)
    counts = (100, 1000, 10000) if full else (1000,)
    for course in courses:
        for noise in noises:
            for n in counts:
                cases.append(Case("sim", course, n, True, noise, seeds, sets))
                if full or course == LONG_LOOP:
                    cases.append(Case("sim", course, n, False, noise, seeds, sets))
    if loop5:
        cases.append(Case("loop5", "loop5", LOOP5_PARTICLES, False, 0.0, seeds, sets))
        cases.append(Case("loop5", "loop5", 1000, False, 0.0, seeds[:1], sets))
    return cases


def _sim_log(workdir: Path, course: str, seed: int, noise: float) -> Path:
    from fastmap_cli.devices.sim.run import run_sim

    path = workdir / f"{course}-n{int(round(noise * 100))}-s{seed}.mcap"
    if not path.exists():
        run_sim(course, path, seed=seed, progress=None, steer="truth" if course in STEER_ON_TRUTH else "estimate",
                overrides=(f"motion.translation_noise={noise}", f"motion.rotation_noise={noise}"))
    return path


def _loop5_log(workdir: Path, loop5_text: Path) -> Path:
    from fastmap_cli.importers.dpslam import import_dpslam

    path = workdir / "loop5.mcap"
    if not path.exists():
        import_dpslam(loop5_text, path)
    return path


def run_case(case: Case, workdir: Path, loop5_text: Path | None,
             progress: Callable[[str], None] | None = None) -> dict:
    """Run every seed of a case; returns its row (medians and worsts over the seeds). A
    simulated case also scores the map of each log's true path (``truth_map``)."""
    from fastmap_cli.slam.benches.truth_map import truth_path_scores
    from fastmap_cli.slam.run import run_slam

    runs = []
    for seed in case.seeds:
        if case.kind == "loop5":
            log = _loop5_log(workdir, loop5_text)
        else:
            log = _sim_log(workdir, case.course, seed, case.noise)
        params = SlamParams(particles=case.particles, seed=seed,
                            prior="auto" if case.prior else "none").with_overrides(case.sets)
        out = workdir / "runs" / f"{case.label.replace(' ', '_').replace('%', '')}-s{seed}"
        c0, w0 = time.process_time(), time.perf_counter()
        m = run_slam(log, params, out)
        m["cpu_seconds"] = time.process_time() - c0
        m["wall_seconds"] = time.perf_counter() - w0
        m["map_png"] = str(out / "map.png")
        if case.kind == "sim":
            m["truth_path"] = truth_path_scores(log, params)
        runs.append(m)
        if progress is not None:
            progress(f"  {case.label} seed {seed}: " + _one_line(case, m))
    return summarise(case, runs)


def _one_line(case: Case, m: dict) -> str:
    if case.kind == "loop5":
        loop = m.get("loop") or {}
        nan = float("nan")
        return (f"scan consistency {m['scan_consistency']:.3f}, closure {loop.get('closure_score', nan):.2f}"
                f" (offset {loop.get('closure_offset_m', nan):.2f} m: along {loop.get('closure_along_m', nan):+.2f},"
                f" across {loop.get('closure_across_m', nan):+.2f}), {m['cpu_seconds']:.1f} s CPU")
    return (f"ATE {m['ate_m']:.3f} m (dead reckoning {m['dead_reckoning_ate_m']:.3f}),"
            f" F1 {m.get('map_f1', float('nan')):.2f}, {m['seconds_per_iteration_mean']:.3f} s/it")


def _object_found(obj: dict) -> bool:
    """A changed object is found when it is erased where the prior had it and mapped where the truth has it."""
    ok = True
    if obj.get("prior_cells", 0) > 0:
        ok &= bool(obj.get("erased"))
    if obj.get("true_cells", 0) > 0:
        ok &= bool(obj.get("detected"))
    return ok


def _found_share(runs: list[dict]) -> float:
    """Share of changed objects found over all runs."""
    found = [_object_found(obj) for m in runs for obj in m.get("changed_objects") or []]
    return sum(found) / len(found) if found else float("nan")


def _missed_objects(runs: list[dict]) -> dict[str, int]:
    """Changed object id -> in how many runs it was not found (objects found in every run left out)."""
    missed: dict[str, int] = {}
    for m in runs:
        for obj in m.get("changed_objects") or []:
            if not _object_found(obj):
                key = f"{obj['id']} ({obj['change']})"
                missed[key] = missed.get(key, 0) + 1
    return missed


def summarise(case: Case, runs: list[dict]) -> dict:
    row = {"case": case.label, "kind": case.kind, "course": case.course, "particles": case.particles,
           "prior": case.prior, "noise": case.noise, "seeds": list(case.seeds),
           "diverged": [m["seed"] for m in runs if m.get("diverged")],
           "seconds_per_iteration": float(np.median([m["seconds_per_iteration_mean"] for m in runs])),
           "maps": [m["map_png"] for m in runs]}
    if case.kind == "loop5":
        cons = [m["scan_consistency"] for m in runs]
        loops = [m.get("loop") or {} for m in runs]
        row.update({"scan_consistency_median": float(np.median(cons)), "scan_consistency_worst": float(np.min(cons)),
                    "closure_score": [lp.get("closure_score") for lp in loops],
                    "closure_offset_m": [lp.get("closure_offset_m") for lp in loops],
                    "closure_across_m": [lp.get("closure_across_m") for lp in loops],
                    "cpu_seconds_worst": float(np.max([m["cpu_seconds"] for m in runs])),
                    "scan_consistency": cons})
        return row
    ratio = [m["ate_m"] / m["dead_reckoning_ate_m"] for m in runs]
    row.update({
        "ate_ratio_median": float(np.median(ratio)), "ate_ratio_worst": float(np.max(ratio)),
        "ate_m_median": float(np.median([m["ate_m"] for m in runs])),
        "final_pose_error_m_median": float(np.median([m["final_pose_error_m"] for m in runs])),
        "map_precision_median": float(np.median([m.get("map_precision", np.nan) for m in runs])),
        "map_recall_median": float(np.median([m.get("map_recall", np.nan) for m in runs])),
        "map_f1_median": float(np.median([m.get("map_f1", np.nan) for m in runs])),
        "map_f1_worst": float(np.min([m.get("map_f1", np.nan) for m in runs])),
        "changed_found_share": _found_share(runs),
        "changed_missed": _missed_objects(runs),
        "ate_ratio": ratio,
    })
    truth = [m["truth_path"] for m in runs if "truth_path" in m]
    if truth:   # the sensors' and map model's limit: the same scores for the true path's map
        row.update({"truth_map_f1_median": float(np.median([t.get("map_f1", np.nan) for t in truth])),
                    "truth_changed_found_share": _found_share(truth),
                    "truth_changed_missed": _missed_objects(truth)})
    return row


def _share(x: float) -> str:
    return "-" if np.isnan(x) else f"{100 * x:.0f}%"


def format_table(rows: list[dict]) -> str:
    sim = [r for r in rows if r["kind"] == "sim"]
    out = []
    if sim:
        out.append(f"{'case':<42} {'ATE/DR med':>10} {'worst':>6} {'ATE m':>6} {'final m':>7} {'P':>5} {'R':>5}"
                   f" {'F1':>5} {'changed':>7} {'F1*':>5} {'chg*':>5} {'s/it':>6}")
        for r in sim:
            out.append(f"{r['case']:<42} {r['ate_ratio_median']:>10.2f} {r['ate_ratio_worst']:>6.2f}"
                       f" {r['ate_m_median']:>6.3f} {r['final_pose_error_m_median']:>7.3f}"
                       f" {r['map_precision_median']:>5.2f} {r['map_recall_median']:>5.2f} {r['map_f1_median']:>5.2f}"
                       f" {_share(r['changed_found_share']):>7} {r.get('truth_map_f1_median', np.nan):>5.2f}"
                       f" {_share(r.get('truth_changed_found_share', np.nan)):>5} {r['seconds_per_iteration']:>6.3f}")
        out.append("F1*, chg*: the same scores for the map written at the true path (what the sensors and the"
                   " map model can show at best)")
        for r in sim:
            for key, whose in (("changed_missed", "changed objects not found"),
                               ("truth_changed_missed", "not found with the true path either")):
                if r.get(key):
                    out.append(f"{r['case']}: {whose} (in how many of {len(r['seeds'])} seeds): "
                               + ", ".join(f"{k} {v}" for k, v in sorted(r[key].items())))
    for r in rows:
        if r["kind"] == "reference":
            out.append(f"{r['case']}: scan consistency {r['scan_consistency']:.3f}; closure score"
                       f" {r['closure_score']:.2f}; closure offset {r['closure_offset_m']:.2f} m"
                       f" (along {r['closure_along_m']:+.2f}, across {r['closure_across_m']:+.2f})")
        if r["kind"] != "loop5":
            continue
        cons = " ".join(f"{c:.3f}" for c in r["scan_consistency"])
        clo = " ".join("-" if c is None else f"{c:.2f}" for c in r["closure_score"])
        off = " ".join("-" if c is None else f"{c:.2f}" for c in r["closure_offset_m"])
        across = " ".join("-" if c is None else f"{c:+.2f}" for c in r["closure_across_m"])
        out.append(f"{r['case']}: scan consistency per seed {cons}; closure score {clo}; closure offset (m) {off}"
                   f" (across the heading {across});"
                   f" worst CPU {r['cpu_seconds_worst']:.1f} s; {r['seconds_per_iteration']:.3f} s/it")
    return "\n".join(out)


# The original DP-SLAM's own loop5 trajectory (its closed rectangle; ``dpslam_reference``) scores
# 0.49 at zero shift and fits best 0.025 m away: the first pass's pre-turn scans see the far
# corridor at grazing angles, so even a closed loop puts half the last pass's endpoints off
# their thin walls. The score line sits below that; the offset decides.
CLOSED_SCORE = 0.4     # closure_score at least this: the last pass's endpoints land on the first pass's walls
CLOSED_OFFSET = 0.15   # m: and shifting the last pass does not fit it better by more than this


def _closed(score, offset) -> bool:
    return score is not None and offset is not None and score >= CLOSED_SCORE and offset <= CLOSED_OFFSET


def targets(rows: list[dict]) -> list[str]:
    """One line per issue-13 target that these rows measure: 'met' or 'MISSED' and the numbers."""
    lines = []

    def say(ok: bool, text: str) -> None:
        lines.append(f"{'met   ' if ok else 'MISSED'} {text}")

    prior_1k = [r for r in rows if r["kind"] == "sim" and r["prior"] and r["particles"] == 1000
                and r["noise"] == 0.05]
    for r in prior_1k:
        say(r["ate_ratio_median"] <= 0.3 and r["ate_ratio_worst"] <= 0.6,
            f"{r['case']}: ATE <= 0.3 x dead reckoning (median {r['ate_ratio_median']:.2f}), <= 0.6 x worst"
            f" ({r['ate_ratio_worst']:.2f})")
        say(r["map_f1_median"] >= 0.9, f"{r['case']}: map F1 >= 0.9 (median {r['map_f1_median']:.2f})")
        if not np.isnan(r["changed_found_share"]):
            say(r["changed_found_share"] >= 0.9,
                f"{r['case']}: >= 90 % of changed objects found ({100 * r['changed_found_share']:.0f} %;"
                f" the true path's map: {_share(r.get('truth_changed_found_share', np.nan))})")
    loops = {r["particles"]: r for r in rows if r["kind"] == "sim" and r["course"] == LONG_LOOP and not r["prior"]
             and r["noise"] == 0.05}
    for n, bound in ((10000, 0.5), (1000, 0.7)):
        if n in loops:
            r = loops[n]
            say(r["ate_ratio_median"] <= bound,
                f"{r['case']}: ATE <= {bound} x dead reckoning (median {r['ate_ratio_median']:.2f})")
            say(r["map_f1_median"] >= 0.5, f"{r['case']}: map F1 >= 0.5 (median {r['map_f1_median']:.2f})")
    if len(loops) > 1:
        ns = sorted(loops)
        ok = all(loops[b]["ate_ratio_median"] <= loops[a]["ate_ratio_median"] for a, b in zip(ns, ns[1:]))
        say(ok, f"{LONG_LOOP} no prior: more particles never worse (" + ", ".join(
            f"{n}: {loops[n]['ate_ratio_median']:.2f}" for n in ns) + ")")
    for r in rows:
        if r["kind"] != "loop5":
            continue
        if r["particles"] == LOOP5_PARTICLES:
            closed = [_closed(s, o) for s, o in zip(r["closure_score"], r["closure_offset_m"])]
            say(all(closed), f"loop5 {LOOP5_PARTICLES}p: loop closed with single walls on every seed "
                f"({sum(closed)} of {len(closed)}; closure score >= {CLOSED_SCORE}, offset <= {CLOSED_OFFSET} m)")
            say(r["scan_consistency_worst"] >= 0.95,
                f"loop5 {LOOP5_PARTICLES}p: scan consistency >= 0.95 on every seed"
                f" (worst {r['scan_consistency_worst']:.3f})")
            say(r["cpu_seconds_worst"] <= 12.0,
                f"loop5 {LOOP5_PARTICLES}p: whole run <= 12 s CPU (worst {r['cpu_seconds_worst']:.1f} s)")
        elif r["particles"] == 1000:
            say(r["scan_consistency_worst"] >= 0.96,
                f"loop5 1000p: scan consistency >= 0.96 (worst {r['scan_consistency_worst']:.3f})")
    seeded = [r for r in rows if r["kind"] == "reference" and r.get("seed") is not None]
    if seeded:   # the yardstick, not a target: how reliably the original itself closes loop5
        closed = [_closed(r["closure_score"], r["closure_offset_m"]) for r in seeded]
        lines.append(f"(ref)  original DP-SLAM as shipped: loop closed on {sum(closed)} of {len(closed)} of its seeds"
                     " (offsets " + " ".join(f"{r['closure_offset_m']:.2f}" for r in seeded) + " m)")
    diverged = [(r["case"], s) for r in rows for s in r["diverged"]]
    say(not diverged, "no run diverges" + (f" (diverged: {diverged})" if diverged else ""))
    return lines


def run_accuracy(workdir: Path, seeds: tuple[int, ...], full: bool = False, loop5_text: Path | None = None,
                 courses: list[str] | None = None, sets: tuple[str, ...] = (),
                 progress: Callable[[str], None] | None = None) -> tuple[list[dict], list[str]]:
    """Run the suite in ``workdir`` (logs are simulated once and reused); returns (rows, target lines)."""
    workdir.mkdir(parents=True, exist_ok=True)
    cases = suite(courses if courses is not None else bundled_courses(), seeds, full, loop5_text is not None, sets)
    rows = []
    for k, case in enumerate(cases):
        if progress is not None:
            progress(f"[{k + 1}/{len(cases)}] {case.label}, seeds {','.join(map(str, case.seeds))}")
        rows.append(run_case(case, workdir, loop5_text, progress))
    if loop5_text is not None:
        from fastmap_cli.slam.benches import dpslam_reference as ref

        log = _loop5_log(workdir, loop5_text)
        for seed, path in ref.SEEDED_TRAJECTORIES.items():
            rows.append(reference_row(log, path,
                                      f"loop5 original DP-SLAM 0.1.1, as shipped (two levels, 50 + 50), seed {seed}",
                                      seed))
        rows.append(reference_row(log, ref.FLAT_TRAJECTORY, "loop5 original DP-SLAM 0.1.1, its flat filter (50)"))
    return rows, targets(rows)


def reference_row(loop5_log: Path, trajectory: Path, label: str, seed: int | None = None) -> dict:
    """A stored trajectory of the original DP-SLAM on loop5, scored as the loop5 rows are (no
    run: its poses are stored, ``dpslam_reference``); ``seed``: DP-SLAM's, for its shipped runs."""
    from fastmap_cli.slam import inputs, outputs
    from fastmap_cli.slam.benches.dpslam_reference import reference_poses

    params = SlamParams(particles=LOOP5_PARTICLES)
    job = inputs.load_job(loop5_log, params)
    scores = outputs.laser_scores(job, params, reference_poses(job.reference, float(job.data.mount[0]), trajectory))
    loop = scores["loop"] or {}
    return {"case": label, "kind": "reference", "seed": seed,
            "diverged": [], "scan_consistency": scores["scan_consistency"],
            "closure_score": loop.get("closure_score"), "closure_offset_m": loop.get("closure_offset_m"),
            "closure_across_m": loop.get("closure_across_m"), "closure_along_m": loop.get("closure_along_m")}
