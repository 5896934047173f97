"""The accuracy mechanisms (issue 13): off, today's results bit for bit; on, what they promise.

The pinned digests were computed with the code before these mechanisms existed (commit
848dfa0) on the same inputs: the flat filter must keep giving exactly those results.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from fastmap_cli.devices.sim.run import run_sim
from fastmap_cli.importers.dpslam import import_dpslam
from fastmap_cli.slam.filters.divergence import ESS_RUN, DivergenceGuard
from fastmap_cli.slam.filters.particle import StepStats
from fastmap_cli.slam.filters.resampling import draw_distinct, log_normalise
from fastmap_cli.slam.params import SlamParams
from fastmap_cli.slam.run import run_slam
from fastmap_cli.slam.sharedmap.dpmap import GridGeometry

EXCERPT = Path(__file__).parent / "data" / "loop5_excerpt.log"
# the flat filter on every 2nd beam (laser.beam_step's default before issue 13's speed-up)
FLAT_LASER = ("laser.candidates=1", "laser.resample=ess", "odometry.model=rtr", "laser.beam_step=2",
              "laser.prior_cells=0", "laser.prior_weight=1")


# the laser cell prior and the high level's defaults before DP-SLAM's (laser.prior_cells, hierarchy.*)
OLD_HIGH_LEVEL = ("laser.prior_cells=0", "hierarchy.likelihood_power=0.05", "hierarchy.beam_step=3",
                  "hierarchy.sigma_xy=0.03", "hierarchy.sigma_theta=0.01", "hierarchy.laser_sigma=0")


def digest(result: Path) -> str:
    h = hashlib.sha256()
    with open(result, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(topics=["/slam/pose", "/slam/map", "/slam/particles"]):
            h.update(channel.topic.encode())
            h.update(message.data)
    return h.hexdigest()


# The pinned results, one digest per kind of host: a run's last bits depend on the host (not
# on the numba / numpy versions tried; likely numpy's array math - np.sin, np.cos, np.power on
# arrays - which numpy chooses by CPU, AVX-512 or not). Commit 848dfa0's code, run again on each
# host, gives that host's digest; a change to the results changes the digest on every host.
CORRIDOR_30 = ("dd8ef94790ba412cbbd7acd48d96db163ca3269ce5c824b00869b9cb4cec3c55",   # 2026-12-15 host
               "bd7dd5508b33ff1d2989dfa7cacb08567b692e8d5e80e31d97ce222b92d57cda")   # AMD EPYC, AVX2 (2026-12-22)


def assert_pinned(result: Path, known: tuple[str, ...]) -> None:
    got = digest(result)
    assert got in known, f"{result}: digest {got[:16]}... is none of the pinned {[k[:16] for k in known]}"


def pinned_logs(d: Path) -> dict:
    """The logs the pinned digests were taken on: corridor seed 2 (the simulator's sonar count of
    then, ``sonar.tick_phase=0``) and the loop5 excerpt."""
    corridor = d / "corridor2.mcap"
    run_sim("corridor", corridor, seed=2, overrides=("sonar.tick_phase=0",), progress=None)
    excerpt = d / "excerpt.mcap"
    import_dpslam(EXCERPT, excerpt)
    return {"corridor": corridor, "excerpt": excerpt}


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("mechanisms")
    assault = {}
    for s in (1, 2, 3, 4):
        assault[s] = d / f"assault{s}.mcap"
        run_sim("assault", assault[s], seed=s, progress=None)
    return {**pinned_logs(d), "assault": assault}


def test_flat_filter_gives_the_results_of_before(logs, tmp_path):
    p = SlamParams(particles=30, seed=5)
    run_slam(logs["corridor"], p, tmp_path / "a")
    assert_pinned(tmp_path / "a" / "result.mcap", CORRIDOR_30)
    p = SlamParams(particles=20, seed=3, resolution=0.1).with_overrides(FLAT_LASER)
    run_slam(logs["excerpt"], p, tmp_path / "b")
    assert digest(tmp_path / "b" / "result.mcap") == "692972a789bfccf7538fe0359cd1c7789f7a4c2ac0efe0bcd2c6d87349cdae17"


def test_mechanisms_at_their_neutral_values_change_nothing(logs, tmp_path):
    """Stall 0, drift 0 and a cull that keeps every candidate give the same run as without."""
    base = SlamParams(particles=10, seed=1).with_overrides(["filter.candidates=4", "filter.resample=distinct"])
    run_slam(logs["corridor"], base, tmp_path / "a")
    same = base.with_overrides(["motion.stall_probability=0", "motion.stall_prior=0", "motion.stall_persist=0",
                                "filter.cull=1e9"])
    run_slam(logs["corridor"], same, tmp_path / "b")
    assert digest(tmp_path / "a" / "result.mcap") == digest(tmp_path / "b" / "result.mcap")
    laser = SlamParams(particles=5, seed=1, resolution=0.1).with_overrides(["laser.cull=0"])
    run_slam(logs["excerpt"], laser, tmp_path / "c")
    run_slam(logs["excerpt"], laser.with_overrides(["odometry.drift_turn_sigma=0", "laser.cull=1e9"]), tmp_path / "d")
    assert digest(tmp_path / "c" / "result.mcap") == digest(tmp_path / "d" / "result.mcap")


def test_more_candidates_give_a_lower_ate(logs, tmp_path):
    """Assault course with its prior, 20 particles, 4 seeds: 10 candidates per particle beat one
    candidate (median ATE), and on at least 3 of the 4 seeds. (With distinct survivors as well
    they do not, since the simulator's sonar count lost its half-tick bias: see README.)"""
    ate = {1: [], 10: []}
    for s, log in logs["assault"].items():
        for k in ate:
            sets = [f"filter.candidates={k}"]
            m = run_slam(log, SlamParams(particles=20, seed=s).with_overrides(sets), tmp_path / f"k{k}-s{s}")
            ate[k].append(m["ate_m"])
    assert np.median(ate[10]) < np.median(ate[1]), ate
    assert sum(a < b for a, b in zip(ate[10], ate[1])) >= 3, ate


def test_draw_distinct_makes_n_distinct_particles_and_all_proposals():
    rng = np.random.default_rng(0)
    logw = log_normalise(np.log(rng.random(200)))
    idx, children = draw_distinct(logw, 20, 200, rng)
    assert len(idx) == 20 == len(np.unique(idx)) and np.all(np.diff(idx) > 0)
    assert children.sum() == 200
    # one pose holds all the weight: it is drawn every time, the others fill up without proposals
    peaked = log_normalise(np.where(np.arange(50) == 7, 0.0, -np.inf))
    idx, children = draw_distinct(peaked, 5, 50, rng)
    assert 7 in idx and len(idx) == 5 and children[list(idx).index(7)] == 50 and children.sum() == 50


def _stats(x=1.0, y=1.0, ess=10.0, underflow=False):
    return StepStats(ess=ess, distinct_parents=5, resampled=True, best=0, best_pose=np.array([x, y, 0.0]),
                     best_log_weight=0.0, seconds=0.0, underflow=underflow)


def test_divergence_guard_fires_once_and_says_why():
    geo = GridGeometry(0.0, 0.0, 0.1, 50, 50)    # 5 x 5 m
    g = DivergenceGuard(geo, 100)
    assert not any(g.update(k, _stats()) for k in range(200))
    assert g.report() == {"diverged": False, "diverged_iteration": None, "diverged_reason": None}
    assert g.update(200, _stats(x=7.0)) and not g.update(201, _stats(x=8.0))
    assert g.report() == {"diverged": True, "diverged_iteration": 200, "diverged_reason": "left_grid"}
    assert "left the grid" in g.message()
    g = DivergenceGuard(geo, 100)
    assert g.update(3, _stats(underflow=True)) and g.report()["diverged_reason"] == "weights_underflow"
    g = DivergenceGuard(geo, 100)
    fired = [k for k in range(ESS_RUN + 5) if g.update(k, _stats(ess=1.0))]
    assert fired == [ESS_RUN - 1] and g.report()["diverged_reason"] == "ess_collapsed"


def test_guard_fires_on_a_kidnapped_robot_and_not_on_a_bundled_course(logs, tmp_path):
    """The robot drives 4.4 m north, but a prior map whose world ends 1.5 m north of the start
    says it is somewhere else: the estimate leaves the grid (world + 0.5 m margin), as a
    kidnapped robot's would. The same run against the true course stays quiet."""
    m = run_slam(logs["assault"][1], SlamParams(particles=20, seed=1), tmp_path / "ok")
    assert m["diverged"] is False
    wrong = tmp_path / "wrong_world.yaml"
    wrong.write_text("""name: wrong_world
description: The assault course's start, in a world that ends 1.5 m north of it.
world: {xmin: 0.0, ymin: 0.0, xmax: 6.0, ymax: 1.8}
objects:
  - {id: wall_south, shape: polyline, material: wood, points: [[0.1, 0.05], [5.9, 0.05]]}
robot:
  start: {x: 2.575, y: 0.30, theta: 1.5707963}
  speed: 0.2
  waypoints:
    - [2.575, 1.40]
""")
    warned = []
    p = SlamParams(particles=20, seed=1, prior=str(wrong)).with_overrides(["map.margin=0.5"])
    m = run_slam(logs["assault"][1], p, tmp_path / "kidnapped", warn=warned.append)
    assert m["diverged"] is True and m["diverged_reason"] == "left_grid", m
    assert len(warned) == 1 and "diverged at iteration" in warned[0]


def test_hierarchy_with_one_segment_is_the_flat_filter(logs, tmp_path):
    p = SlamParams(particles=5, seed=2, resolution=0.1).with_overrides(["hierarchy.segment=0"])
    run_slam(logs["excerpt"], p, tmp_path / "flat")
    run_slam(logs["excerpt"], p.with_overrides(["hierarchy.segment=1000"]), tmp_path / "one")
    run_slam(logs["excerpt"], p.with_overrides(["hierarchy.segment=-1"]), tmp_path / "auto")   # 40 > 20 scans
    assert digest(tmp_path / "flat" / "result.mcap") == digest(tmp_path / "one" / "result.mcap")
    assert digest(tmp_path / "flat" / "result.mcap") == digest(tmp_path / "auto" / "result.mcap")


def test_two_levels_give_a_whole_trajectory_and_a_map(logs, tmp_path):
    p = SlamParams(particles=5, seed=2, resolution=0.1).with_overrides(
        ["hierarchy.segment=6", "hierarchy.particles=4", "hierarchy.candidates=3"])
    m = run_slam(logs["excerpt"], p, tmp_path / "two")
    assert m["iterations"] == 20 and m["scan_consistency"] > 0.9 and m["segment"] == 6, m
    with open(tmp_path / "two" / "result.mcap", "rb") as f:
        topics = [c.topic for _, c, _ in make_reader(f).iter_messages()]
    assert topics.count("/slam/pose") == 20 and "/slam/map" in topics


def test_two_levels_without_replay_give_the_results_of_before(logs, tmp_path):
    """hierarchy.replay=0: each segment's map starts empty, as before the replay existed (with
    the laser cell prior and the high level's settings of then: OLD_HIGH_LEVEL)."""
    p = SlamParams(particles=5, seed=2, resolution=0.1).with_overrides(
        ["hierarchy.segment=6", "hierarchy.particles=4", "hierarchy.candidates=3", "hierarchy.replay=0",
         *OLD_HIGH_LEVEL])
    run_slam(logs["excerpt"], p, tmp_path / "two")
    assert digest(tmp_path / "two" / "result.mcap") == "52b510845e8c4ebfcc0296b753ac4d18d4b47dea8f3bd3124bfc51e39ca619c1"
    run_slam(logs["excerpt"], p.with_overrides(["hierarchy.replay=0.5"]), tmp_path / "replay")
    assert digest(tmp_path / "replay" / "result.mcap") != digest(tmp_path / "two" / "result.mcap")


def test_replay_writes_the_last_scans_as_one_particle_at_those_poses_would(logs):
    """A new segment's map after the replay holds, for every particle, what one particle
    writing the replayed scans at their poses holds (consistency.trajectory_map)."""
    from fastmap_cli.slam.evaluation import consistency as cs
    from fastmap_cli.slam.inputs import load_job
    from fastmap_cli.slam.run import new_map, replay_segment
    from fastmap_cli.slam.sharedmap import occupancy

    p = SlamParams(particles=4, seed=1, resolution=0.1)
    job = load_job(logs["excerpt"], p)
    its = job.iterations[:6]
    poses = job.reference[:6] + np.array([0.05, -0.02, 0.01])     # any poses will do
    slots = np.concatenate([poses, poses])                           # 1 slot per scan, then the ends
    m = new_map(job, 4, p)
    replay_segment(m, its, slots, 0.5)
    want = cs.trajectory_map(poses[3:], [it.beams for it in its[3:]], job.geometry, job.model)
    for j in range(4):
        np.testing.assert_array_equal(occupancy.particle_occupancy(m, j), want)
    assert np.isfinite(want).sum() > 100


def test_segment_paths_move_rigidly_with_their_frame():
    from fastmap_cli.slam.filters.hierarchy import compose, relative

    rng = np.random.default_rng(4)
    path = np.cumsum(rng.normal(0, 0.1, (1, 7, 3)), axis=1)
    origin = np.array([1.0, -2.0, 0.7])
    rel = relative(origin, path)
    assert np.allclose(compose(origin[None], rel), path)
    turned = compose(np.array([[1.0, -2.0, 0.7 + 0.1]]), rel)
    # the whole path turned by 0.1 rad about the origin: distances to it unchanged
    assert np.allclose(np.hypot(*(turned[0, :, :2] - origin[:2]).T), np.hypot(*(path[0, :, :2] - origin[:2]).T))


def test_high_level_sigma_replaces_the_segment_readings_noise(logs):
    """hierarchy.laser_sigma: the high level scores the segment's readings with that range
    noise (DP-SLAM's broad high-level model); 0 leaves the low level's."""
    from fastmap_cli.slam.inputs import load_job
    from fastmap_cli.slam.models import observation as ob
    from fastmap_cli.slam.run import segment_iteration

    job = load_job(logs["excerpt"], SlamParams(particles=4, seed=1, resolution=0.1))
    its = job.iterations[:6]
    same = segment_iteration(its, 2)
    broad = segment_iteration(its, 2, 0.41)
    assert np.all(broad.beams[:, ob.B_SIGMA] == 0.41)
    assert np.array_equal(np.delete(broad.beams, ob.B_SIGMA, axis=1), np.delete(same.beams, ob.B_SIGMA, axis=1))
    assert not np.any(same.beams[:, ob.B_SIGMA] == 0.41)


def test_the_default_segment_is_two_levels_on_laser_logs_only():
    from fastmap_cli.errors import UserError

    p = SlamParams()
    assert p.segment_for("laser") == 40 and p.segment_for("omni") == 0
    q = p.with_overrides(["hierarchy.segment=0"])
    assert q.segment_for("laser") == 0 and q.segment_for("omni") == 0
    assert p.with_overrides(["hierarchy.segment=12"]).segment_for("omni") == 12
    with pytest.raises(UserError, match="hierarchy.segment"):
        p.with_overrides(["hierarchy.segment=-2"])
