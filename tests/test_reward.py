"""The reward (docs/model.md §10): the per-step formula against a hand computation, and the
no-crash-shortcut property on every preset — a policy that saturates and diverges early
collects a lower return than zero control over the whole episode."""

from __future__ import annotations

import numpy as np
import pytest

import mas_envs
from mas_envs import make_scenario
from training.evaluation.rollout import rollout


def _episode_return(policy, scenario, seeds):
    run = rollout(policy, scenario, seeds, record_estimates=False)
    return run.reward.sum(axis=(1, 2)), run  # (S,) summed over followers and steps


class _Saturate:
    """Full throttle on every follower (the crash shortcut a policy could learn)."""

    name = "saturate"

    def __init__(self, sign=1.0):
        self.sign = sign

    def act_batch(self, obs):
        return np.full(obs.shape[:2], self.sign)

    def reset(self, mask=None):
        pass


@pytest.mark.parametrize("preset", mas_envs.list_scenarios())
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_crashing_early_never_beats_zero_control(preset, sign):
    sc = make_scenario(preset)
    seeds = [0, 1, 2]
    r_crash, crash = _episode_return(_Saturate(sign), sc, seeds)
    r_zero, _ = _episode_return("zero", sc, seeds)
    # the saturating policy does diverge, and early (first quarter of the episode)
    assert crash.diverged.all()
    assert (crash.diverged_step < sc.max_steps // 4).all()
    # ...and that is worse than doing nothing, by a margin (zero control costs ~80/follower)
    assert np.all(r_crash < r_zero - 10.0), (r_crash, r_zero)


def test_divergence_penalty_covers_the_rest_of_the_episode():
    """In the step an env diverges each follower pays P + Δ·n_left·c_max on top of the step
    cost, with c_max = w_e·e_cap² + w_u + 4·w_du; no reward after that."""
    sc = make_scenario("paper-nominal", reward={"rate_weight": 0.5, "error_cap": 3.0})
    core = mas_envs.BatchedCore(sc, 1)
    core.reset(seeds=[0])
    u_prev = np.zeros(4)
    for step in range(1, sc.max_steps + 1):
        u = np.full(4, 50.0)
        res = core.step(u[None])
        e2 = np.minimum(res.tracking_error[0] ** 2, 9.0)
        cost = 1.0 * e2 + 0.01 * 1.0 + 0.5 * (1.0 - u_prev) ** 2
        expected = -sc.control_dt * cost
        if res.diverged[0]:
            n_left = sc.max_steps - step
            c_max = 1.0 * 9.0 + 0.01 + 4 * 0.5
            expected = expected - (10.0 + sc.control_dt * n_left * c_max)
            np.testing.assert_allclose(res.reward[0], expected, rtol=1e-12)
            break
        np.testing.assert_allclose(res.reward[0], expected, rtol=1e-12)
        u_prev = np.ones(4)
    else:
        pytest.fail("full throttle did not diverge")


def test_error_term_is_capped():
    """A follower far off (|e| > e_cap) costs e_cap² per second, not e²."""
    sc = make_scenario("paper-nominal", reward={"error_cap": 0.5, "effort_weight": 0.0})
    core = mas_envs.BatchedCore(sc, 1)
    core.reset(seeds=[0])
    res = core.step(np.zeros((1, 4)))
    e = np.abs(res.tracking_error[0])
    expected = -sc.control_dt * np.minimum(e, 0.5) ** 2
    np.testing.assert_allclose(res.reward[0], expected, rtol=1e-12)
    assert (e > 0.5).any() and (e < 0.5).any()  # both branches exercised (x0 = 0.8, 0.3, ...)


def test_error_cap_must_be_positive():
    with pytest.raises(mas_envs.ScenarioError, match="error_cap"):
        make_scenario("paper-nominal", reward={"error_cap": 0.0})
