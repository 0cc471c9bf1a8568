"""Controllers as policies: interface, observation-only inputs, and the closed-loop behaviour
they must show (docs/model.md §6; the required margins stated in each test); a held
controller adapts with its own step."""

from __future__ import annotations

import numpy as np
import pytest

import controllers
import mas_envs
from mas_envs import make_scenario
from training.evaluation.rollout import rollout

SEEDS = list(range(10))


def team(run):
    m = run.metrics()
    return m["team_settling_time"], m["team_steady_state_error"], m


def test_registry_and_errors():
    assert controllers.list_controllers() == [
        "adaptive-fuzzy", "adaptive-fuzzy-nussbaum", "smc-paper", "conventional", "pd",
        "adaptive-fuzzy-predictive", "zero",
    ]  # fmt: skip
    env = mas_envs.parallel_env("paper-nominal")
    with pytest.raises(ValueError, match="did you mean 'adaptive-fuzzy'"):
        controllers.make("adaptive-fuzy", env)
    with pytest.raises(ValueError, match="did you mean 'gamma_H'"):
        controllers.make("adaptive-fuzzy", env, gama_H=1.0)
    with pytest.raises(ValueError, match="p = 1.5"):
        controllers.make("adaptive-fuzzy", env, p=1.5)
    with pytest.raises(ValueError, match="literal m = 2, global-mode"):
        controllers.make("smc-paper", mas_envs.parallel_env("dos"))
    with pytest.raises(ValueError, match="takes no gains"):
        controllers.make("zero", env, k=1)


@pytest.mark.parametrize(
    "name", ["adaptive-fuzzy", "adaptive-fuzzy-nussbaum", "smc-paper", "conventional", "pd"]
)
def test_actions_depend_on_observations_alone(name):
    """Replaying the recorded observations into a fresh controller (no env at all) gives the
    same actions as the live run; poisoning the env's true state afterwards changes nothing."""
    env = mas_envs.parallel_env("paper-fault-attack")
    obs, _ = env.reset(seed=3)
    live = controllers.make(name, env)
    seen, acted = [], []
    for _ in range(300):
        a = live.act(obs)
        seen.append({k: v.copy() for k, v in obs.items()})
        acted.append(np.array([a[k][0] for k in env.agents]))
        obs, *_ = env.step(a)
    env.core.x[:] = np.nan  # the true state is not an input: a replay must not notice
    env.core.gain[:] = 123.0
    replay = controllers.make(name, env)
    for o, a_ref in zip(seen, acted):
        a = replay.act(o)
        np.testing.assert_array_equal(np.array([a[k][0] for k in a]), a_ref)


def test_call_forms_agree():
    """act (dict), act_batch (E, N, D) and SB3 predict (centralised and per-slot) agree."""
    core = mas_envs.BatchedCore(mas_envs.make_scenario("paper-fault-attack"), 3)
    obs = core.reset(seeds=[0, 1, 2])
    forms = {k: controllers.make("adaptive-fuzzy", core) for k in ("batch", "central", "slots")}
    for _ in range(50):
        a_b = forms["batch"].act_batch(obs)
        a_c, _ = forms["central"].predict(obs.reshape(3, -1))
        a_s, _ = forms["slots"].predict(obs.reshape(12, -1))
        np.testing.assert_allclose(a_c, a_b.astype(np.float32))
        np.testing.assert_allclose(a_s.reshape(3, 4), a_b.astype(np.float32))
        obs = core.step(a_b * 50.0).obs
    est = forms["batch"].estimates
    assert (
        est["rho_hat"].shape == (3, 4)
        and est["z"].shape == (3, 4, 2)
        and est["f_hat"].shape == (3, 4, 2)
    )
    assert np.all((est["rho_hat"] >= 0.2) & (est["rho_hat"] <= 5.0))
    # episode_start resets that env's adaptive state only
    before = forms["central"].H[1][1].copy()
    forms["central"].predict(obs.reshape(3, -1), episode_start=np.array([True, False, False]))
    fresh = controllers.make("adaptive-fuzzy", core, n_envs=1)
    fresh.predict(obs[:1].reshape(1, -1))
    np.testing.assert_array_equal(forms["central"].H[1][0], fresh.H[1][0])  # env 0 restarted
    assert not np.array_equal(forms["central"].H[1][1], before)  # env 1 kept adapting
    with pytest.raises(ValueError, match="fits neither"):
        forms["central"].predict(np.zeros(7))


def test_reset_clears_state():
    env = mas_envs.parallel_env("paper-fault-attack")
    obs, _ = env.reset(seed=0)
    ctl = controllers.make("adaptive-fuzzy", env)
    first = ctl.act(obs)
    for _ in range(20):
        ctl.act(obs)
    ctl.reset()
    again = ctl.act(obs)
    assert all(np.array_equal(first[k], again[k]) for k in first)


@pytest.mark.parametrize("scenario", ["paper-nominal", "paper-fault-attack"])
@pytest.mark.parametrize("random_init", [False, True])
def test_adaptive_fuzzy_settles(scenario, random_init):
    """Required margin: settles into δ = 0.1 within 6 s, SSE <= 0.15, every seed. Measured:
    ST 2.25 s / SSE 0.074 (nominal), ST 2.30 s / SSE 0.089 (fault-attack)."""
    sc = mas_envs.make_scenario(scenario, random_init=random_init)
    st, sse, m = team(rollout("adaptive-fuzzy", sc, SEEDS, record_estimates=False))
    assert not m["diverged"].any()
    assert np.all(st <= 6.0), st
    assert np.all(sse <= 0.15), sse


def test_nussbaum_handles_reversed_direction_others_fail():
    """Required margin on reversed-direction (d = -1): adaptive-fuzzy-nussbaum settles within
    6 s with SSE <= 0.15 for every seed (measured ST 1.3 s, SSE 0.082); adaptive-fuzzy and
    conventional do not settle or diverge."""
    sc = mas_envs.make_scenario("reversed-direction", random_init=True)
    st, sse, _ = team(rollout("adaptive-fuzzy-nussbaum", sc, SEEDS, record_estimates=False))
    assert np.all(st <= 6.0), st
    assert np.all(sse <= 0.15), sse
    for name in ("adaptive-fuzzy", "conventional"):
        st, _, m = team(rollout(name, sc, SEEDS, record_estimates=False))
        assert np.all(np.isinf(st) | m["diverged"]), (name, st)


def test_zero_never_settles_and_smc_defect_is_measured():
    st, sse, _ = team(rollout("zero", "paper-fault-attack", [0], record_estimates=False))
    assert np.isinf(st).all() and sse[0] > 1.0
    # smc-paper's literal law leaves e ≈ |f_1|/λ (docs/model.md §6.2): measured SSE ≈ 0.30
    st, sse, _ = team(rollout("smc-paper", "paper-fault-attack", [0], record_estimates=False))
    assert np.isinf(st).all()
    assert 0.15 < sse[0] < 0.5, sse


def test_graph_mode_dos_stays_bounded():
    """Graph mode under DoS: the neighbours' f_j1 are left to the robust terms (docs/model.md
    §6.3), so a residual error remains; it must stay bounded (measured SSE ≈ 0.1-0.3)."""
    st, sse, m = team(rollout("adaptive-fuzzy", "dos", [0, 1, 2], record_estimates=False))
    assert not m["diverged"].any()
    assert np.all(sse < 1.0), sse


def test_held_controller_adapts_with_its_own_step():
    """At k the adaptive laws integrate over k·Δ: holding the fuzzy controller 5 steps keeps it
    tracking (SSE within 2x of k = 1) instead of adapting 5x too slowly."""
    sc = make_scenario("paper-fault-attack")
    base = rollout("adaptive-fuzzy", sc, [0]).metrics()["team_steady_state_error"][0]
    held = rollout("adaptive-fuzzy", sc, [0], decision_interval=5)
    assert controllers.make("adaptive-fuzzy", mas_envs.BatchedCore(sc), decision_interval=5).dt == (
        pytest.approx(5 * sc.control_dt)
    )
    assert held.metrics()["team_steady_state_error"][0] < 2 * base
