"""Stalls that last (``motion.stall_persist``) proposed more often than they happen
(``motion.stall_prior``): the pinned robot is tracked, the proposals' weights stay unbiased."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from fastmap_cli.devices.sim.run import run_sim
from fastmap_cli.slam.models.motion import OmniMotion, stall_correction
from fastmap_cli.slam.params import MotionParams, SlamParams
from fastmap_cli.slam.run import run_slam

STICKY = ["motion.stall_probability=0.05", "motion.stall_prior=0.001", "motion.stall_persist=0.8"]


def _tick(vx=0.2, dt=0.3):
    return SimpleNamespace(t0=0.0, t1=dt, motion=np.array([vx, 0.0, 0.0]), taus=np.array([1.0]))


def test_stall_correction_is_the_ratio_of_the_two_transition_probabilities():
    stalled = np.array([True, False, True, False])
    was = np.array([False, False, True, True])
    w = stall_correction(stalled, was, 0.2, 0.01)
    assert w[0] == pytest.approx(math.log(0.01 / 0.2))
    assert w[1] == pytest.approx(math.log(0.99 / 0.8))
    assert w[2] == 0.0 and w[3] == 0.0       # a stall going on or ending: proposal = model
    assert np.all(stall_correction(stalled, was, 0.1, 0.1) == 0.0)


def test_a_stall_lasts_with_stall_persist_and_the_state_is_updated_in_place():
    p = MotionParams(noise_scale=0.0, min_translation_sigma=0.0, min_rotation_sigma=0.0,
                     stall_probability=0.1, stall_persist=0.8)
    m = OmniMotion(p, 0.17)
    rng = np.random.default_rng(0)
    n = 20000
    state = m.initial_drift(n, rng)
    assert state.shape == (n, 1) and not state.any()
    state[: n // 2] = 1.0
    poses, _ = m.sample(np.zeros((n, 3)), _tick(), rng, state)
    assert abs(state[: n // 2].mean() - 0.8) < 0.02      # stalled before: still stalled at stall_persist
    assert abs(state[n // 2:].mean() - 0.1) < 0.01       # moving before: a stall starts at stall_probability
    moved = poses[:, 0] / 0.06
    assert np.all(moved[state[:, 0] == 0] == pytest.approx(1.0)) and np.all(moved[state[:, 0] > 0] < 1.0)
    # without stall_persist there is no state, as before
    assert OmniMotion(MotionParams(stall_probability=0.1), 0.17).initial_drift(5, rng) is None


def test_weighted_proposals_move_as_the_model_believes():
    """Stalls proposed 20 times as often as the model's prior: with the weights, the mean step
    is the model's (nearly a full step), not the proposal's."""
    p = MotionParams(noise_scale=0.0, min_translation_sigma=0.0, min_rotation_sigma=0.0,
                     stall_probability=0.2, stall_prior=0.01)
    m = OmniMotion(p, 0.17)
    rng = np.random.default_rng(1)
    poses, _ = m.sample(np.zeros((200000, 3)), _tick(), rng)
    step = poses[:, 0] / 0.06
    w = np.exp(m.log_correction)
    assert abs(step.mean() - (1 - 0.2 * 0.5)) < 0.005             # the proposal lags 10 %
    assert abs(np.sum(w * step) / np.sum(w) - (1 - 0.01 * 0.5)) < 0.005
    plain = OmniMotion(MotionParams(stall_probability=0.2), 0.17)
    plain.sample(np.zeros((3, 3)), _tick(), rng)
    assert plain.log_correction is None          # no stall_prior: the proposal is the model


@pytest.fixture(scope="module")
def pinned(tmp_path_factory):
    """The alternative course, seeds 1 and 4: steering on dead reckoning drives the robot into
    the wall, where it stays pinned for 6.7 s and 5.1 s."""
    d = tmp_path_factory.mktemp("pinned")
    logs = {}
    for s in (1, 4):
        logs[s] = d / f"alternative{s}.mcap"
        facts = run_sim("alternative", logs[s], seed=s, progress=None)["sim_facts"]
        assert facts["pinned_seconds"] > 3.0, facts
    return logs


def test_lasting_stalls_track_a_pinned_robot(pinned, tmp_path):
    for s, log in pinned.items():
        base = run_slam(log, SlamParams(particles=200, seed=1), tmp_path / f"b{s}")["ate_m"]
        each_tick = run_slam(log, SlamParams(particles=200, seed=1).with_overrides(STICKY[:1]),
                             tmp_path / f"i{s}")["ate_m"]
        sticky = run_slam(log, SlamParams(particles=200, seed=1).with_overrides(STICKY), tmp_path / f"s{s}")["ate_m"]
        assert sticky < 0.5 * base and sticky < 0.5 * each_tick, (s, base, each_tick, sticky)
