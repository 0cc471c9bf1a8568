"""``mas-envs train --adversary``: rounds of attacker and defender training (RARL), each phase
an ordinary run; the followers' side of the game as an SB3 VecEnv against a fixed attacker."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mas_envs.integrations.adversary_vec_env import DefenderVecEnv
from tests.helpers import run


class Constant:
    """An attacker that always asks for the same action."""

    decision_interval = 10

    def __init__(self, a):
        self.a = np.asarray(a, float)

    def act_batch(self, obs):
        return np.broadcast_to(self.a, obs.shape[:2] + (3,)).copy()


def test_the_defender_env_attacks_only_its_share_of_envs():
    """Half of 4 envs attacked by a constant Γ = +Γ̄: their followers measure (1 + 0.1)·x, the
    other envs' the true state; the attacker holds its action over its own decisions."""
    venv = DefenderVecEnv("paper-fault-attack", Constant([1.0, 0, -1]), "paper", n_envs=4,
                          decision_interval=1, attacker_interval=10, attacked_share=0.5)  # fmt: skip
    venv.seed(0)
    venv.reset()
    for _ in range(3):
        obs, rew, dones, infos = venv.step(np.zeros((16, 1)))
    x = venv.core.x
    xm = obs.reshape(4, 4, -1)[..., venv.observation_layout["x_measured"]]
    np.testing.assert_allclose(xm[:2], 1.1 * x[:2], rtol=1e-6)
    np.testing.assert_allclose(xm[2:], x[2:], rtol=1e-6)
    assert rew.shape == (16,) and not dones.any()
    with pytest.raises(ValueError, match="attacker_interval = 5 is not a multiple"):
        DefenderVecEnv(decision_interval=10, attacker_interval=5)


def test_a_tiny_adversarial_training_runs_its_rounds(tmp_path):
    out = tmp_path / "adv"
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text("adversary_rounds: 2\nadversary_timesteps: 4096\neval_freq: 1000000\n")
    proc = run("train", "--adversary", "full", "--residual", "adaptive-fuzzy",
               "--decision-interval", "1", "--timesteps", "8192", "--n-envs", "4", "--config",
               str(cfg), "--out", str(out), "--no-progress")  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    rounds = [json.loads(line) for line in (out / "adversary.jsonl").read_text().splitlines()]
    assert [r["round"] for r in rounds] == [0, 1]
    for r in rounds:  # a 4096-step attacker need not hurt: the record is what is checked
        assert 0 < r["no_attack"]["sse_median"] < 1 and r["attacked"]["sse_median"] > 0
    assert json.loads((out / "adversary.json").read_text()) == {"rounds_done": 2, "phase": 0}
    meta = json.loads((out / "attacker" / "meta.json").read_text())
    assert meta["num_timesteps"] >= 8192  # two rounds of 4096
    from training import load_policy

    pol = load_policy(out)
    assert pol.config.adversary == "full" and pol.config.residual == "adaptive-fuzzy"
    again = run("train", "--adversary", "full", "--out", str(out), "--no-progress")
    assert again.returncode == 2 and "already holds a trained run" in again.stderr
    done = run("train", "--resume", str(out), "--no-progress")  # nothing left: a no-op
    assert done.returncode == 0, done.stderr
    assert len((out / "adversary.jsonl").read_text().splitlines()) == 2
