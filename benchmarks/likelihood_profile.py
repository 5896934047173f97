"""The readings' log-likelihood around the true path, per map setting (``slam.benches.likelihood_profile``).

    python benchmarks/likelihood_profile.py [--courses corridor,assault] [--seeds 1,2,3] [--prior none]
        [--per-sensor] [--variant NAME=GROUP.NAME=VALUE[,...]] [--png profile.png] [--workdir DIR]

Simulates each course and seed (5 % motion noise; logs are reused from --workdir), scores every
iteration's readings at the true poses moved forward, left or turned against the prior map, and
prints per variant and axis where the summed log-likelihood peaks and how far below the peak the
truth is (``--per-sensor``: also each sensor's readings alone). Default variants: the
defaults, ``map.align_prior`` and ``map.prior_surfaces`` (with --prior none only the defaults:
each iteration is then scored against the map written at the true path so far). With --png,
one panel per axis (the profiles of the first course and seed, peak at 0).
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
from pathlib import Path

import numpy as np

from fastmap_cli.slam import inputs, run
from fastmap_cli.slam.benches.likelihood_profile import one_sensor, peak, sensors, truth_profiles
from fastmap_cli.slam.models import observation as ob
from fastmap_cli.slam.params import SlamParams

OFFSETS = {"forward": np.linspace(-0.05, 0.05, 41), "left": np.linspace(-0.05, 0.05, 41),
           "turn": np.linspace(-0.12, 0.12, 49)}
# without a prior the pull reaches back a whole iteration's travel (0.2 m/s x 0.3 s)
NO_PRIOR_OFFSETS = {**OFFSETS, "forward": np.linspace(-0.15, 0.15, 61)}
VARIANTS = {"defaults": [], "align_prior": ["map.align_prior=true"], "prior_surfaces": ["map.prior_surfaces=true"]}


def axis_unit(axis: str) -> tuple[float, str]:
    """(factor from m or rad, unit) in which an axis's offsets are printed."""
    return (1000.0, "mrad") if axis == "turn" else (100.0, "cm")


def offsets_for(prior: str) -> dict[str, np.ndarray]:
    return OFFSETS if prior == "auto" else NO_PRIOR_OFFSETS


def profiles(log: Path, sets: list[str], prior: str, per_sensor: bool = False) -> dict[str, dict[str, np.ndarray]]:
    """{label: profiles}: "all" readings, and with ``per_sensor`` each sensor's alone."""
    offsets = offsets_for(prior)
    params = SlamParams(particles=max(len(v) for v in offsets.values()), prior=prior, seed=1).with_overrides(sets)
    job = inputs.load_job(log, params)
    jobs = {"all": job}
    if per_sensor:
        for kind, yaw in sensors(job):
            label = f"{'sonar' if kind == ob.KIND_FAN else 'IR'} {math.degrees(yaw) % 360:.0f}deg"
            jobs[label] = one_sensor(job, kind, yaw)
    return {label: truth_profiles(j, run.new_map(j, params.particles, params), offsets, write=prior == "none")
            for label, j in jobs.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--courses", default="corridor,assault")
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--variant", action="append", default=[], help="NAME=GROUP.NAME=VALUE[,...]")
    ap.add_argument("--prior", choices=("auto", "none"), default="auto",
                    help="none: no prior; each iteration is scored against the map written at the true path so far")
    ap.add_argument("--per-sensor", action="store_true", help="also a row per sensor (its readings alone)")
    ap.add_argument("--png", type=Path)
    ap.add_argument("--workdir", type=Path, default=Path("bench-profile"))
    a = ap.parse_args()
    variants = dict(VARIANTS) if a.prior == "auto" else {"defaults": []}
    for v in a.variant:
        name, _, sets = v.partition("=")
        variants[name] = [s for s in sets.split(",") if s]
    a.workdir.mkdir(parents=True, exist_ok=True)
    pictured: dict[str, dict[str, np.ndarray]] = {}
    case = None
    print(f"{'course':12s} {'seed':>4s} {'variant':16s} " + "  ".join(f"{ax + ' peak':>12s} {'truth -':>7s}"
                                                                      for ax in OFFSETS))
    for course in a.courses.split(","):
        for seed in (int(s) for s in a.seeds.split(",")):
            log = a.workdir / f"{course}-s{seed}.mcap"
            if not log.exists():
                subprocess.run([sys.executable, "-m", "fastmap_cli", "sim", course, "-o", str(log), "--seed", str(seed),
                                "-q"], check=True)
            for name, sets in variants.items():
                by_label = profiles(log, sets, a.prior, a.per_sensor)
                case = case or (course, seed)
                if case == (course, seed):
                    pictured[name] = by_label["all"]
                for label, prof in by_label.items():
                    cells = []
                    for ax, off in offsets_for(a.prior).items():
                        at, below = peak(off, prof[ax])
                        scale, unit = axis_unit(ax)
                        cells.append(f"{at * scale:+9.1f} {unit:>4s} {below:7.1f}")
                    row = name if label == "all" else f"  {label}"
                    print(f"{course:12s} {seed:4d} {row:16s} " + "  ".join(cells))
    if a.png and case:
        draw(a.png, case, pictured, offsets_for(a.prior), a.prior)


def draw(path: Path, case, profs: dict[str, dict[str, np.ndarray]], offsets: dict[str, np.ndarray],
         prior: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    for ax, (axis, off) in zip(axes, offsets.items()):
        scale, unit = axis_unit(axis)
        for name, prof in profs.items():
            ax.plot(off * scale, prof[axis] - prof[axis].max(), label=name)
        ax.axvline(0.0, color="k", lw=0.8)
        ax.set_xlabel(f"{axis} offset from the true pose ({unit})")
        ax.set_title(axis)
    axes[0].set_ylabel("summed log-likelihood − max")
    axes[0].legend()
    against = "prior map only" if prior == "auto" else "no prior: the map of the true path so far"
    fig.suptitle(f"{case[0]} seed {case[1]}: the readings scored at the true path, moved ({against})")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
