"""TD3's penalised actor objective (training/td3_policy.py): ``q1_forward`` is
``Q₁/mean|Q₁| − λ·|a|²``, the critics' own ``forward`` is unchanged, the penalty reaches the
actor's gradient, and the configuration applies it to TD3 only (by default λ = 0.3)."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from gymnasium import spaces  # noqa: E402
from stable_baselines3.common.policies import ContinuousCritic  # noqa: E402
from stable_baselines3.td3.policies import TD3Policy  # noqa: E402

from training.config import TrainConfig  # noqa: E402
from training.td3_policy import ActorObjectiveCritic, PenalisedTD3Policy  # noqa: E402

OBS = spaces.Box(-np.inf, np.inf, (8,), np.float32)
ACT = spaces.Box(-1.0, 1.0, (1,), np.float32)


def _policy(penalty: float, seed: int = 0) -> PenalisedTD3Policy:
    torch.manual_seed(seed)
    return PenalisedTD3Policy(OBS, ACT, lambda _: 1e-3, net_arch=[16, 16], action_penalty=penalty)


def test_the_actor_objective_is_the_scaled_q_minus_the_action_penalty():
    pol = _policy(0.3)
    critic = pol.critic
    assert isinstance(critic, ActorObjectiveCritic) and critic.action_penalty == 0.3
    assert isinstance(pol.critic_target, ActorObjectiveCritic)
    gen = torch.Generator().manual_seed(1)
    obs = torch.randn(64, 8, generator=gen)
    a = torch.rand(64, 1, generator=gen) * 2 - 1
    with torch.no_grad():
        q_raw = ContinuousCritic.q1_forward(critic, obs, a)
        expected = q_raw / q_raw.abs().mean() - 0.3 * a**2
        got = critic.q1_forward(obs, a)
        assert torch.allclose(got, expected, rtol=1e-6, atol=1e-7)
        # the critics' training target is untouched: forward gives the plain Q1, Q2
        assert torch.equal(critic(obs, a)[0], q_raw)


def test_the_penalty_pulls_the_actor_off_the_bound():
    """An actor that starts at a ≈ 0.9 everywhere: 40 Adam steps on TD3's actor loss
    ``-q1_forward(s, π(s)).mean()`` with λ = 10 bring its actions below 0.3; without the
    penalty (λ = 0, the loss of plain TD3 up to the scale) they stay above 0.6."""
    gen = torch.Generator().manual_seed(2)
    obs = torch.randn(256, 8, generator=gen)
    finals = {}
    for penalty in (10.0, 0.0):
        pol = _policy(penalty)
        last = pol.actor.mu[-2]  # the Linear before the Tanh
        with torch.no_grad():
            last.weight.mul_(0.01)
            last.bias.fill_(float(np.arctanh(0.9)))
        opt = torch.optim.Adam(pol.actor.parameters(), lr=1e-2)
        for _ in range(40):
            loss = -pol.critic.q1_forward(obs, pol.actor(obs)).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
        with torch.no_grad():
            finals[penalty] = float(pol.actor(obs).abs().mean())
    assert finals[10.0] < 0.3, finals
    assert finals[0.0] > 0.6, finals


def test_td3_defaults_to_the_penalty_and_no_random_warm_up_and_only_td3_takes_it():
    cfg = TrainConfig(algo="td3")
    assert cfg.action_penalty == 1.0 and cfg.learning_starts == 0
    for algo in ("ppo", "sac", "tqc", "crossq", "recurrent-ppo"):
        assert TrainConfig(algo=algo).action_penalty == 0.0, algo
    assert TrainConfig(algo="td3").updated(algo="sac").action_penalty == 0.0
    with pytest.raises(ValueError, match="action_penalty .* td3 only"):
        TrainConfig(algo="sac", action_penalty=0.3)
    with pytest.raises(ValueError, match="action_penalty"):
        TrainConfig(algo="td3", action_penalty=-0.1)


def test_a_td3_run_config_without_the_penalty_loads_with_0(tmp_path):
    """A run's config.yaml without ``action_penalty`` records an actor trained on the plain Q:
    it loads (and would resume) with 0, not TD3's default; a --config file takes the default."""
    from tests.helpers import write_config

    cfg = TrainConfig(algo="td3").to_dict()
    assert TrainConfig.from_run(write_config(tmp_path / "a.yaml", **cfg)).action_penalty == 1.0
    cfg.pop("action_penalty")
    path = write_config(tmp_path / "b.yaml", **cfg)
    assert TrainConfig.from_run(path).action_penalty == 0.0
    assert TrainConfig.from_yaml(path).action_penalty == 1.0


def test_td3_without_the_penalty_builds_sb3s_own_policy():
    from mas_envs.integrations.vec_env import MultiAgentVecEnv
    from training.model import build_model

    venv = MultiAgentVecEnv("paper-nominal", n_envs=1, decision_interval=10)
    base = dict(algo="td3", n_envs=1, buffer_size=1000, net_arch=(16, 16))
    plain = build_model(TrainConfig(**base, action_penalty=0.0), venv, None)
    assert type(plain.policy) is TD3Policy and type(plain.critic) is ContinuousCritic
    penalised = build_model(TrainConfig(**base), venv, None)
    assert type(penalised.policy) is PenalisedTD3Policy
    assert penalised.critic.action_penalty == 1.0
