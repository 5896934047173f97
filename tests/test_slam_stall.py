"""Stalls that last (``motion.stall_persist``) proposed more often than they happen
(``motion.stall_prior``), only where a particle touches the prior map (``motion.stall_contact``):
the pinned robot is tracked, the proposals' weights stay unbiased, and a robot that touches
nothing is estimated as without stalls, bit for bit."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from fastmap_cli.devices.sim.run import run_sim
from fastmap_cli.slam.models.contact import ContactMap, contact_map
from fastmap_cli.slam.models.motion import OmniMotion, stall_correction
from fastmap_cli.slam.params import MotionParams, SlamParams
from fastmap_cli.slam.run import run_slam

STICKY = ["motion.stall_probability=0.05", "motion.stall_prior=0.001", "motion.stall_persist=0.8"]
ANYWHERE = ["motion.stall_contact=0"]            # the stalls of before: wherever the particle is
NO_STALLS = ["motion.stall_probability=0"]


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
                     stall_probability=0.1, stall_persist=0.8, stall_prior=0.0, stall_contact=0.0)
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
    assert OmniMotion(MotionParams(stall_probability=0.1, stall_persist=0.0), 0.17).initial_drift(5, rng) is None


def test_weighted_proposals_move_as_the_model_believes():
    """Stalls proposed 20 times as often as the model's prior: with the weights, the mean step
    is the model's (nearly a full step), not the proposal's."""
    p = MotionParams(noise_scale=0.0, min_translation_sigma=0.0, min_rotation_sigma=0.0,
                     stall_probability=0.2, stall_prior=0.01, stall_persist=0.0, stall_contact=0.0)
    m = OmniMotion(p, 0.17)
    rng = np.random.default_rng(1)
    poses, _ = m.sample(np.zeros((200000, 3)), _tick(), rng)
    step = poses[:, 0] / 0.06
    w = np.exp(m.log_correction)
    assert abs(step.mean() - (1 - 0.2 * 0.5)) < 0.005             # the proposal lags 10 %
    assert abs(np.sum(w * step) / np.sum(w) - (1 - 0.01 * 0.5)) < 0.005
    plain = OmniMotion(MotionParams(stall_probability=0.2, stall_prior=0.0, stall_contact=0.0), 0.17)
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
    def ate(s, sets, tag):
        return run_slam(pinned[s], SlamParams(particles=200, seed=1).with_overrides(sets), tmp_path / f"{tag}{s}")["ate_m"]

    for s in pinned:
        base = ate(s, NO_STALLS, "b")
        each_tick = ate(s, ["motion.stall_prior=0", "motion.stall_persist=0"] + ANYWHERE, "i")
        sticky = ate(s, ANYWHERE, "s")
        touching = ate(s, [], "d")                 # the defaults: lasting stalls where the wall is
        assert sticky < 0.5 * base and sticky < 0.5 * each_tick, (s, base, each_tick, sticky)
        assert touching < 0.5 * base, (s, base, touching)


def test_the_contact_map_is_the_outline_dilated_by_the_reach():
    outline = np.zeros((20, 30), bool)
    outline[10, 15] = True
    cm = contact_map(outline, 1.0, 2.0, 0.05, 0.12)
    assert cm.mask[10, 15] and cm.mask[10, 17] and cm.mask[12, 15] and not cm.mask[10, 18]
    assert cm.mask.sum() == sum(1 for dy in range(-3, 4) for dx in range(-3, 4) if (dx * dx + dy * dy) * 0.0025 <= 0.0144)
    xy = np.array([[1.0 + 15.5 * 0.05, 2.0 + 10.5 * 0.05], [1.0 + 19.5 * 0.05, 2.0 + 10.5 * 0.05], [-5.0, 0.0]])
    assert cm.touching(xy).tolist() == [True, False, False]


def _gated(mask_value: bool, p: MotionParams) -> OmniMotion:
    mask = np.full((40, 40), mask_value)
    return OmniMotion(p, 0.17, ContactMap(mask, -1.0, -1.0, 0.05))


def test_a_particle_that_touches_nothing_moves_as_without_stalls_and_draws_nothing():
    quiet = dict(noise_scale=1.0, min_translation_sigma=0.002, min_rotation_sigma=0.002)
    gated = _gated(False, MotionParams(stall_probability=0.5, stall_prior=0.01, stall_persist=0.8,
                                       stall_contact=0.05, **quiet))
    plain = OmniMotion(MotionParams(stall_probability=0.0, **quiet), 0.17)
    r1, r2 = np.random.default_rng(3), np.random.default_rng(3)
    state = gated.initial_drift(500, r1)
    for _ in range(3):
        a, sa = gated.sample(np.zeros((500, 3)), _tick(), r1, state)
        b, sb = plain.sample(np.zeros((500, 3)), _tick(), r2)
        assert np.array_equal(a, b) and np.array_equal(sa, sb)
        assert not state.any() and gated.log_correction is None


def test_a_particle_that_touches_stalls_and_its_stall_ends_when_it_no_longer_does():
    p = MotionParams(noise_scale=0.0, min_translation_sigma=0.0, min_rotation_sigma=0.0,
                     stall_probability=0.3, stall_prior=0.01, stall_persist=0.8, stall_contact=0.05)
    touch = _gated(True, p)
    rng = np.random.default_rng(4)
    n = 20000
    state = touch.initial_drift(n, rng)
    poses, _ = touch.sample(np.zeros((n, 3)), _tick(), rng, state)
    assert abs(state.mean() - 0.3) < 0.015 and np.all(poses[state[:, 0] > 0, 0] < 0.06)
    assert touch.log_correction[state[:, 0] > 0] == pytest.approx(math.log(0.01 / 0.3))
    free = _gated(False, p)
    free.sample(np.zeros((n, 3)), _tick(), rng, state)
    assert not state.any()                  # away from the wall every stall has ended


def test_without_a_prior_map_nothing_stalls(pinned, tmp_path):
    """No prior: nothing is known to touch, so the defaults give the stall-free results."""
    log = pinned[1]
    a = run_slam(log, SlamParams(particles=50, seed=2, prior="none"), tmp_path / "a")
    b = run_slam(log, SlamParams(particles=50, seed=2, prior="none").with_overrides(NO_STALLS), tmp_path / "b")
    assert a["ate_m"] == b["ate_m"] and a["final_pose_error_m"] == b["final_pose_error_m"]
