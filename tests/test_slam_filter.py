"""DP-SLAM on simulated logs: scoring, localisation in a known map, particles vs accuracy."""

from __future__ import annotations

import numpy as np
import pytest

from fastmap_cli.course import load_course
from fastmap_cli.devices.sim.run import run_sim
from fastmap_cli.slam import inputs as I
from fastmap_cli.slam import run as R
from fastmap_cli.slam.evaluation.metrics import interpolate_poses
from fastmap_cli.slam.filters.resampling import effective_sample_size, log_normalise, low_variance_resample
from fastmap_cli.slam.models import observation as ob
from fastmap_cli.slam.params import SlamParams
from fastmap_cli.slam.sharedmap.dpmap import SharedMap
from fastmap_cli.slam.sharedmap.prior import prior_arrays, prior_surfaces


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("slamlogs")
    noisy = d / "noisy.mcap"
    ideal = d / "ideal.mcap"
    run_sim("assault", noisy, seed=1, progress=None)
    run_sim("assault", ideal, seed=1, ideal=True, progress=None)
    return {"noisy": noisy, "ideal": ideal}


def test_low_variance_resampling():
    rng = np.random.default_rng(0)
    logw = log_normalise(np.array([np.log(0.5), np.log(0.25), np.log(0.25), -np.inf]))
    idx = low_variance_resample(logw, rng)
    assert np.all(np.diff(idx) >= 0)
    assert np.bincount(idx, minlength=4).tolist() == [2, 1, 1, 0]
    assert np.isclose(effective_sample_size(log_normalise(np.zeros(10))), 10.0)
    assert np.isclose(effective_sample_size(log_normalise(np.array([0.0, -np.inf, -np.inf]))), 1.0)
    # all -inf falls back to uniform weights instead of NaN
    assert np.allclose(np.exp(log_normalise(np.full(4, -np.inf))), 0.25)


def test_true_pose_scores_higher_than_displaced_ones(logs):
    """Noise-free readings in the true map: the true trajectory beats displaced copies.

    Per iteration a 10 cm shift along a wall can be invisible at 5 cm cells, so the
    claim is: summed over the run the true poses win against every displacement, and in
    nearly every iteration they beat most of the displaced poses.
    """
    params = SlamParams(prior="auto")
    data = I.read_log(logs["ideal"])
    course = load_course("assault")
    its = I.build_iterations(data, params)
    geo = I.make_geometry(course, course.start, None, params)
    pd, ph = prior_arrays(course, geo, params.map)
    offsets = np.array([[0, 0, 0], [0.1, 0, 0], [-0.1, 0, 0], [0, 0.1, 0], [0, -0.1, 0],
                        [0, 0, 0.1], [0, 0, -0.1], [0.07, 0.07, 0.07]])
    model = ob.model_from_params(params)
    total = np.zeros(len(offsets))
    majority = tested = 0
    for it in its:
        if len(it.beams) == 0:
            continue
        m = SharedMap(len(offsets), geo, model, prior_d=pd, prior_h=ph)
        t_slots = it.t0 + it.taus * (it.t1 - it.t0)
        true = interpolate_poses(t_slots, data.truth_t, data.truth)
        loglik, _, _ = m.evaluate(true[None, :, :] + offsets[:, None, :], it.beams)
        total += loglik
        majority += np.mean(loglik[0] > loglik[1:]) > 0.5
        tested += 1
    assert tested >= 50
    assert np.all(total[0] > total[1:] + 20.0), total - total[0]
    assert majority >= 0.9 * tested


def _run(log, tmp_path, **kw):
    overrides = kw.pop("overrides", [])
    p = SlamParams(**kw).with_overrides(overrides)
    p.output.png = False
    return R.run_slam(log, p, tmp_path / f"out-{p.particles}-{p.seed}-{p.prior}")


def test_localisation_in_known_map_converges(logs, tmp_path):
    m = _run(logs["noisy"], tmp_path, particles=50, prior="auto", seed=0)
    assert m["dead_reckoning_ate_m"] > 0.2           # the 5 % motion noise really drifts
    assert m["ate_m"] < 0.25 * m["dead_reckoning_ate_m"]
    assert m["final_pose_error_m"] < 0.1
    assert m["map_f1"] > 0.8


def test_more_particles_lower_ate(logs, tmp_path):
    few = [_run(logs["noisy"], tmp_path, particles=3, prior="auto", seed=s)["ate_m"] for s in range(3)]
    many = [_run(logs["noisy"], tmp_path, particles=30, prior="auto", seed=s)["ate_m"] for s in range(3)]
    assert np.mean(many) < np.mean(few)
    assert np.median(many) < np.median(few)


def test_same_seed_same_result(logs, tmp_path):
    a = _run(logs["noisy"], tmp_path / "a", particles=20, prior="none", seed=5)
    b = _run(logs["noisy"], tmp_path / "b", particles=20, prior="none", seed=5)
    assert a["ate_m"] == b["ate_m"] and a["grid_entries"] == b["grid_entries"]
    ra = (tmp_path / "a" / "out-20-5-none" / "result.mcap")
    rb = (tmp_path / "b" / "out-20-5-none" / "result.mcap")
    from fastmap_cli.log import LogReader

    ma = [(t, msg) for t, msg in LogReader(ra).read_topic("/slam/pose")]
    mb = [(t, msg) for t, msg in LogReader(rb).read_topic("/slam/pose")]
    assert ma == mb


def test_the_filter_keeps_many_parents(logs, tmp_path):
    m = _run(logs["noisy"], tmp_path, particles=40, prior="auto", seed=2)
    assert m["resampled_iterations"] > 0
    # the thesis's failure: no particle ever had more than one child
    assert m["mean_distinct_parents_when_resampled"] < 40
    assert m["min_distinct_parents_when_resampled"] >= 2


def _summed_loglik(data, its, geo, course, params, offsets, surfaces):
    ps, walls = prior_surfaces(course, geo) if surfaces else (None, None)
    pd, ph = prior_arrays(course, geo, params.map, walls=walls)
    model = ob.model_from_params(params)
    total = np.zeros(len(offsets))
    for it in its:
        if len(it.beams) == 0:
            continue
        m = SharedMap(len(offsets), geo, model, prior_d=pd, prior_h=ph, prior_s=ps)
        true = interpolate_poses(it.t0 + it.taus * (it.t1 - it.t0), data.truth_t, data.truth)
        total += m.evaluate(true[None, :, :] + offsets[:, None, :], it.beams)[0]
    return total


def test_prior_surfaces_place_the_true_pose_within_a_cell(logs):
    """Noise-free readings in the true map, shifts of 2 cm (less than half a 5 cm cell) and
    1.5 degrees: with the prior's walls as lines (``map.prior_surfaces``) the true
    trajectory beats every shift, by more than it does when a stop is expected mid-piece."""
    params = SlamParams(prior="auto")
    data = I.read_log(logs["ideal"])
    course = load_course("assault")
    its = I.build_iterations(data, params)
    geo = I.make_geometry(course, course.start, None, params)
    offsets = np.array([[0, 0, 0], [0.02, 0, 0], [-0.02, 0, 0], [0, 0.02, 0], [0, -0.02, 0],
                        [0, 0, 0.026], [0, 0, -0.026]])
    lines = _summed_loglik(data, its, geo, course, params, offsets, True)
    cells = _summed_loglik(data, its, geo, course, params, offsets, False)
    assert np.all(lines[0] > lines[1:]), lines - lines[0]
    assert np.min(lines[0] - lines[1:]) > np.min(cells[0] - cells[1:]), (lines - lines[0], cells - cells[0])
