"""training.sliding_actor: the actor's optimiser steps on the algorithm's own gradient plus the
gradient of w·mean(min(σ̂'², (λ·e_cap)²)) — σ̂' computed here independently from the model's
predicted, de-normalised next observation — while the model's weights stay out of it; the model
learns the one-step map; the columns follow a frame stack; the hooks leave nothing behind;
a run trained with the term loads as a plain model; the option is on for SAC and TD3 and
checked before training."""

import json

import numpy as np
import pytest
import torch

from tests.conftest import ROOT
from training.config import TrainConfig, TrainConfigError
from training.model import build_model
from training.train import _wrap, make_vec_env

pytestmark = pytest.mark.usefixtures("one_torch_thread")

W, LAM = 3.0, 6.0


def _model(algo="sac-sliding", **kw):
    cfg = TrainConfig(algo=algo, n_envs=2, sliding_weight=W, sliding_rate=LAM, seed=0,
                      learning_starts=0, batch_size=32, **kw)  # fmt: skip
    venv = _wrap(cfg, make_vec_env(cfg))
    return cfg, venv, build_model(cfg, venv, None)


def _sigma_sq_by_hand(model, venv, nxt):
    """min(σ², (λ·cap)²) of the model's next observations, from the layout and VecNormalize."""
    lay = venv.observation_layout
    rms = venv.obs_rms
    raw = nxt.detach().numpy() * np.sqrt(rms.var + venv.epsilon) + rms.mean
    x2 = raw[:, lay["x_measured"].start + 1]
    yd = raw[:, lay["ref"].start + 1]
    e = raw[:, lay["error_measured"].start]
    cap = venv.core.scenario.reward.error_cap
    return np.minimum((x2 - yd + LAM * e) ** 2, (LAM * cap) ** 2)


@pytest.mark.parametrize("algo", ["sac-sliding", "td3-sliding"])
def test_the_actor_steps_on_its_own_gradient_plus_the_sliding_term(algo, monkeypatch):
    cfg, venv, model = _model(algo)
    assert type(model).__name__ == f"Sliding{cfg.learner.upper()}"
    model.learn(200)  # fills the buffer (and fits the model a little)
    actor_params = list(model.actor.parameters())
    seen = {}

    def spy(self, *args, **kwargs):  # stands in for the optimiser's own step
        seen["grads"] = [p.grad.detach().clone() for p in actor_params]

    monkeypatch.setattr(type(model.actor.optimizer), "step", spy)
    with model._sliding_hooks():
        data = model.replay_buffer.sample(64, env=venv)  # the hook fits the model, keeps the batch
        fitted = [p.detach().clone() for p in model.step_model.parameters()]
        fit_grads = [p.grad.detach().clone() for p in model.step_model.parameters()]
        model.actor.optimizer.zero_grad()
        sum((p**2).sum() for p in actor_params).backward()  # an "own" loss: gradient 2p
        torch.manual_seed(1)
        model.actor.optimizer.step()
    for before, p in zip(fitted, model.step_model.parameters(), strict=True):
        np.testing.assert_array_equal(before, p.detach())  # the term does not move the model
    for before, p in zip(fit_grads, model.step_model.parameters(), strict=True):
        np.testing.assert_array_equal(before, p.grad)  # nor adds to its gradients
    assert "sample" not in vars(model.replay_buffer)  # the hooks are gone
    assert "step" not in vars(model.actor.optimizer)

    # the term alone on the same batch with the same action noise, and its value by hand
    model.actor.optimizer.zero_grad()
    torch.manual_seed(1)
    loss = model.sliding_loss(data.observations)
    loss.backward()
    term = [p.grad.detach().clone() for p in actor_params]
    torch.manual_seed(1)
    with torch.no_grad():
        obs = data.observations
        nxt = model.step_model(obs, model._policy_actions(obs))
    np.testing.assert_allclose(float(loss.detach()), W * _sigma_sq_by_hand(model, venv, nxt).mean(),
                               rtol=1e-5)  # fmt: skip
    assert any(t.abs().sum() > 0 for t in term)  # the term moves the actor
    for got, p, t in zip(seen["grads"], actor_params, term, strict=True):
        np.testing.assert_allclose(got, 2 * p.detach() + t, rtol=1e-5, atol=1e-7)


def test_the_step_model_learns_the_next_observation():
    cfg, venv, model = _model("td3-sliding")
    model.learn(400)
    losses = []
    for _ in range(300):
        data = model.replay_buffer.sample(128, env=venv)
        model._fit_model(data)
        losses.append(model.step_model_loss)
    keep = data.dones.flatten() < 0.5
    with torch.no_grad():
        pred = model.step_model(data.observations[keep], data.actions[keep])
        stay = data.observations[keep]  # "nothing moves" as the baseline predictor
    err = float(((pred - data.next_observations[keep]) ** 2).mean())
    base = float(((stay - data.next_observations[keep]) ** 2).mean())
    assert np.mean(losses[-20:]) < 0.3 * np.mean(losses[:20])
    assert err < 0.2 * base  # far better than predicting no change


def test_columns_point_at_the_newest_frame_of_a_stack():
    cfg, venv, model = _model("sac-sliding", frame_stack=3)
    width = venv.observation_space.shape[0] // 3
    lay = venv.observation_layout
    want = (lay["x_measured"].start + 1, lay["ref"].start + 1, lay["error_measured"].start)
    assert model.sliding_columns == tuple(c + 2 * width for c in want)


def test_a_trained_run_loads_as_a_plain_model(tmp_path):
    from training.run_dir import load_model, spaces_env

    cfg, venv, model = _model("sac-sliding")
    model.learn(100)
    model.save(tmp_path / "model.zip")
    env = spaces_env(cfg, venv.observation_space.shape[0], 1)
    loaded = load_model(tmp_path / "model.zip", cfg, env)
    assert type(loaded).__name__ == "SAC"  # the term trains; the policy is SAC's own
    import zipfile

    data = json.loads(zipfile.ZipFile(tmp_path / "model.zip").read("data"))
    assert not {"step_model", "step_model_optimizer"} & set(data)  # nothing of it pickled
    o = venv.reset()
    np.testing.assert_array_equal(
        loaded.predict(o, deterministic=True)[0], model.predict(o, deterministic=True)[0]
    )
    resumed = load_model(tmp_path / "model.zip", cfg, venv)  # with the training env: resumable
    assert type(resumed).__name__ == "SlidingSAC"


def test_the_defaults_and_the_checks_before_training():
    for algo in ("sac-sliding", "td3-sliding"):  # the two learners it was measured with
        cfg = TrainConfig(algo=algo)
        assert (cfg.sliding_weight, cfg.sliding_rate) == (3.0, 12.0)
        plain = cfg.updated(algo=cfg.learner)  # SB3's own learner: no term, the other defaults
        assert plain.sliding_weight == 0.0 and plain.action_limit == cfg.action_limit
        assert plain.decision_interval == cfg.decision_interval
    for algo in ("ppo", "recurrent-ppo", "sac", "td3", "tqc", "crossq"):
        assert TrainConfig(algo=algo).sliding_weight == 0.0
    assert TrainConfig(algo="sac-sliding", sliding_weight=2.0).sliding_weight == 2.0
    with pytest.raises(
        TrainConfigError, match=r"sliding_weight = -1.0 is out of range; allowed: \[0.0, inf\]"
    ):
        TrainConfig(algo="sac-sliding", sliding_weight=-1.0)
    with pytest.raises(TrainConfigError, match=r"sliding_rate = 0.0 is out of range"):
        TrainConfig(algo="sac-sliding", sliding_weight=1.0, sliding_rate=0.0)
    for algo in ("ppo", "sac", "tqc"):  # the plain learners keep their names' objective
        with pytest.raises(TrainConfigError, match=f"needs algo 'sac-sliding' or 'td3-sliding' "
                                                   f"\\(algo is '{algo}'\\)"):  # fmt: skip
            TrainConfig(algo=algo, sliding_weight=1.0)
    with pytest.raises(TrainConfigError, match="needs sliding_weight > 0.*plain SB3: algo 'sac'"):
        TrainConfig(algo="sac-sliding", sliding_weight=0.0)
    with pytest.raises(TrainConfigError, match="mode 'shared'.*mode 'central'"):
        TrainConfig(algo="sac-sliding", mode="central")


def test_a_recorded_sac_run_with_the_term_reads_as_sac_sliding():
    from training.config import legacy_run_config

    rec = {"algo": "sac", "sliding_weight": 3.0, "shaping_weight": 0.0, "shaping_rate": 5.0}
    assert legacy_run_config(rec, "c.yaml") == {"algo": "sac-sliding", "sliding_weight": 3.0}
    assert legacy_run_config({"algo": "td3", "sliding_weight": 0.0}, "c.yaml")["algo"] == "td3"
    pol = TrainConfig.from_run(ROOT / "examples" / "runs" / "sac-s0" / "config.yaml")
    assert pol.algo == "sac-sliding" and pol.learner == "sac"
