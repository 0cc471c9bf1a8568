"""The adversary game (mas_envs.adversary): the budget enforced whatever the actions, the
zero-sum reward, the paper's deception replayed as actions, the PettingZoo conformance of both
views, the batched VecEnv, and bad input refused in one line with nothing changed."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

import mas_envs
from mas_envs.adversary import BUDGETS, AdversaryCore, AttackBudget, BudgetError, make_budget
from mas_envs.core.sensor_signals import sensor_signals
from tests.conftest import EXAMPLE_RUN


@pytest.mark.parametrize("budget", list(BUDGETS))
def test_both_views_pass_the_parallel_api_test(budget):
    parallel_api_test(mas_envs.adversary_env(budget=budget), num_cycles=30)
    parallel_api_test(mas_envs.game_env(budget=budget), num_cycles=30)


def test_the_budget_holds_whatever_the_actions():
    """Actions of ±50 apply exactly ±Γ̄ and ±Ω̄; a jam asked for all episode is applied on
    floor(duty·T) control steps per follower and no more."""
    game = AdversaryCore("paper-fault-attack", "zero", "full", n_envs=2)
    game.reset(seeds=[0, 1])
    T, cap = game.scenario.max_steps, int(0.2 * game.scenario.max_steps)
    a = np.zeros((2, 4, 3))
    a[..., 0], a[..., 1], a[..., 2] = 50.0, -50.0, 1.0
    jammed = np.zeros((2, 4))
    gammas, omegas = [], []

    def record(res):
        jammed[:] += game.applied["jam"]
        gammas.append(res.gamma[..., 0].copy())
        omegas.append(res.signals[..., 3].copy())  # the injection column

    done = False
    while not done:
        out = game.step(a, on_step=record)
        done = bool((out["terminated"] | out["truncated"]).all())
    assert len(gammas) == T
    np.testing.assert_allclose(np.array(gammas), 0.1, rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.array(omegas), -2.0, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(jammed, cap)  # the cap, spent from the start
    assert (game.jam_left == 0).all()
    assert (game.observe()[..., game.layout["jam_left"]] == 0).all()


def test_a_rate_bound_limits_how_fast_the_channels_move():
    """rate = 1/s: Γ moves by at most Γ̄·rate·0.1 s per decision, whatever is asked."""
    b = AttackBudget(sensor=0.1, injection=2.0, rate=1.0)
    game = AdversaryCore("paper-fault-attack", "zero", b, n_envs=1)
    game.reset(seeds=[0])
    seen = []
    for j in range(12):
        sign = 1.0 if j < 6 else -1.0
        game.step(np.full((1, 4, 3), sign))
        seen.append(game.applied["sensor"][0, 0])
    steps = np.diff([0.0, *seen])
    assert np.abs(steps).max() <= 0.1 * 0.1 + 1e-15
    assert seen[5] == pytest.approx(0.06) and seen[11] == pytest.approx(0.0, abs=1e-15)


def test_the_reward_is_zero_sum():
    """In the game env, every attacker's reward is minus the followers' mean reward."""
    env = mas_envs.game_env(budget="full")
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    n = 0
    while env.agents and n < 40:
        acts = {a: rng.uniform(-0.2, 0.2, env.action_space(a).shape) for a in env.agents}
        _, rew, *_ = env.step(acts)
        team = np.mean([rew[f] for f in env.followers])
        assert team != 0
        for a in env.attackers:
            assert rew[a] == pytest.approx(-team, rel=1e-12, abs=1e-12)
        n += 1
    assert n >= 10


def test_the_paper_deception_replayed_as_actions_gives_the_paper_run():
    """paper-fault-attack's own Γ_i(t) = 0.1·sin(t)·cos(2t) on 10–18 s, fed as attacker
    actions every control step, reproduces the scripted run of adaptive-fuzzy to <= 1e-6."""
    from training.evaluation.rollout import rollout

    ref = rollout("adaptive-fuzzy", "paper-fault-attack", [0], record_estimates=False)
    scripted = mas_envs.BatchedCore(mas_envs.make_scenario("paper-fault-attack"), 1)
    game = AdversaryCore("paper-fault-attack", "adaptive-fuzzy", "paper", 1, decision_interval=1)
    game.reset(seeds=[0])
    ys = [game.core.x[0, :, 0].copy()]
    dt = game.scenario.control_dt
    for k in range(game.scenario.max_steps):
        # Γ_i of the measurement that ends the step, as the scenario's own deception row gives it
        gamma, _ = sensor_signals(scripted.sensor, np.array([(k + 1) * dt]), 2)
        a = np.zeros((1, 4, 3))
        a[..., 0] = gamma[..., 0] / 0.1
        game.step(a, on_step=lambda res: ys.append(res.state[0, :, 0].copy()))
    np.testing.assert_allclose(np.array(ys).T, ref.state[0, :, 0], rtol=0, atol=1e-6)


def test_the_observation_is_what_the_network_carries():
    game = AdversaryCore("paper-fault-attack", "adaptive-fuzzy", "paper", 1)
    obs = game.reset(seeds=[0])
    lay = game.layout
    assert obs.shape == (1, 4, 2 * 2 + 5) and game.obs_dim == 9
    x_meas, _, _ = game.core.measured(game.core.time)
    np.testing.assert_allclose(obs[0, :, lay["x_measured"]], x_meas[0], rtol=1e-6)
    assert obs[0, 0, lay["leader"]][0] == pytest.approx(0.5)  # y_r(0) = 0.5 cos 0
    assert (obs[..., lay["jam_left"]] == 1).all()  # no jam budget: nothing spent


def test_the_vec_env_steps_slots_and_resets_an_ended_env():
    from mas_envs.integrations.adversary_vec_env import AdversaryVecEnv

    venv = AdversaryVecEnv("paper-fault-attack", "zero", "full", n_envs=3)
    venv.seed(0)
    obs = venv.reset()
    assert obs.shape == (12, 9) and venv.action_space.shape == (3,)
    n = 0
    while True:
        obs, rew, dones, infos = venv.step(np.ones((12, 3)))
        n += 1
        assert (rew.reshape(3, 4) == rew.reshape(3, 4)[:, :1]).all()  # one team, one reward
        if dones.any():
            break
    assert n == venv.scenario.max_steps // 10 and dones.all()
    assert infos[0]["TimeLimit.truncated"] and "terminal_observation" in infos[0]
    assert (obs[:, venv.observation_layout["time"].start] == 0).all()  # reset on the spot


def test_bad_input_is_one_line_and_changes_nothing():
    with pytest.raises(BudgetError, match=r"unknown budget 'ful'; did you mean 'full'"):
        mas_envs.adversary_env(budget="ful")
    with pytest.raises(BudgetError, match=r"budget sensor = -0.1 is negative"):
        AttackBudget(sensor=-0.1)
    with pytest.raises(BudgetError, match=r"budget duty = 1.5"):
        make_budget({"duty": 1.5})
    graph_run = EXAMPLE_RUN.parent / "graph-general"  # graph mode's local observation
    with pytest.raises(ValueError, match=r"cannot run on scenario .*was trained on observations"):
        mas_envs.adversary_env(defender=str(graph_run))
    with pytest.raises(ValueError, match=r"defender 'nope' is neither a controller"):
        mas_envs.adversary_env(defender="nope")
    env = mas_envs.adversary_env(budget="full")
    env.reset(seed=0)
    before = env.game.core.snapshot()
    left = env.game.jam_left.copy()
    for bad in ({"attacker_1": np.zeros(3)},  # agents missing
                {a: np.full(3, np.nan) for a in env.agents},
                {a: np.zeros(2) for a in env.agents}):  # fmt: skip
        with pytest.raises((KeyError, ValueError)) as exc:
            env.step(bad)
        assert "\n" not in str(exc.value)
    from tests.helpers import assert_same_snapshot

    assert_same_snapshot(before, env.game.core.snapshot())
    np.testing.assert_array_equal(left, env.game.jam_left)


def test_the_games_pay_what_they_say():
    """``tracking``: the defenders' reward without its effort and rate terms; ``steady``: that,
    summed from t = 10 s on only. Both zero-sum; checked step by step against the core."""
    from mas_envs.adversary.core import STEADY_FROM

    totals = {}
    for objective in ("reward", "tracking", "steady"):
        game = AdversaryCore("paper-fault-attack", "pd", "paper", 1, objective=objective)
        game.reset(seeds=[0])
        steps, paid = [], 0.0
        rec = lambda res, steps=steps: steps.append(
            (float(res.time[0]), float(res.reward[0].mean()))
        )  # noqa: E731
        while True:
            n = len(steps)
            out = game.step(np.full((1, 4, 3), -1.0), on_step=rec)
            expect = sum(
                r for t, r in steps[n:] if objective != "steady" or t >= STEADY_FROM - 1e-9
            )
            assert out["team_reward"][0] == pytest.approx(expect, rel=1e-12, abs=1e-15)
            assert (out["reward"] == -out["team_reward"][0]).all()
            paid += out["team_reward"][0]
            if out["truncated"][0]:
                break
        totals[objective] = paid
        if objective == "tracking":
            assert game.scenario.reward.rate_weight == game.scenario.reward.effort_weight == 0
    assert totals["reward"] < totals["tracking"] < totals["steady"] < 0


def test_the_peak_game_pays_the_steady_state_error():
    """``peak``: each decision pays the rise of the team's running peak |e_i| from t = 10 s on,
    so an episode's return is the team's steady-state error as the metrics compute it (an
    independent computation from the recorded errors), under attack too."""
    from training.evaluation.attack_runs import run_attack

    for attack in (None, lambda t, n: np.tile([0.7, -0.4, -1.0], (len(t), n, 1))):
        m = run_attack(attack, "pd", "injection", "paper-fault-attack", [0, 3], 10, "peak",
                       random_init=True)  # fmt: skip
        np.testing.assert_allclose(-m["team_return"], m["steady_state_error"], rtol=1e-12)
    game = AdversaryCore("paper-fault-attack", "pd", "paper", 2, objective="peak")
    game.reset(seeds=[0, 1])
    rises = []
    for _ in range(120):  # 12 s: nothing is paid before 10 s, every payment is a rise
        rises.append(game.step(np.zeros((2, 4, 3)))["reward"][:, 0])
    rises = np.array(rises)
    assert (rises[:99] == 0).all() and (rises >= 0).all() and rises[99:].sum() > 0
