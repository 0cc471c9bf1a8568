"""Probe (docs/negative-results/learning.md, "An unknown or switching control direction"):
sb3-contrib RecurrentPPO (LSTM) trained on `randomized-direction` for a wall-time budget, one
policy shared by the followers on the native VecEnv, decisions every 0.1 s; evaluated
deterministically with the LSTM state carried on `reversed-direction`, `direction-switch` and
`paper-fault-attack` with random initial states, seeds 0-9. SSE = max_i max_{t in [10, 20]}
|e_i| sampled at every decision (0.1 s), not on compare's 10 ms grid. The probe trains and
evaluates by itself; `mas-envs train --algo recurrent-ppo` trains such a policy as a run, which
`mas-envs compare --policy` evaluates with the LSTM state carried
(examples/direction_recurrent_ppo.yaml).

    python research/recurrent_ppo_probe.py [BUDGET_S] [OUT.json]
"""

import json
import sys
import time

import numpy as np
import torch
from sb3_contrib import RecurrentPPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

from mas_envs.integrations.vec_env import MultiAgentVecEnv

torch.set_num_threads(1)

budget = float(sys.argv[1]) if len(sys.argv) > 1 else 300
venv = VecNormalize(
    VecMonitor(MultiAgentVecEnv("randomized-direction", n_envs=8, decision_interval=10)),
    norm_obs=True,
    norm_reward=False,
    gamma=0.99,
)
venv.seed(0)
model = RecurrentPPO(
    "MlpLstmPolicy",
    venv,
    n_steps=128,
    batch_size=1024,
    n_epochs=5,
    learning_rate=3e-4,
    gamma=0.99,
    gae_lambda=0.95,
    ent_coef=0.0,
    seed=0,
    device="cpu",
    policy_kwargs={"lstm_hidden_size": 64, "net_arch": [64], "log_std_init": -2.0},
)
t0 = time.perf_counter()


class Stop(BaseCallback):
    def _on_step(self):
        return time.perf_counter() - t0 < budget


model.learn(10_000_000, callback=Stop())
wall = time.perf_counter() - t0


def evaluate(scenario):
    env = MultiAgentVecEnv(scenario, n_envs=10, decision_interval=10, random_init=True)
    env.seed(0)
    obs = env.reset()
    state, starts = None, np.ones(env.num_envs, bool)
    worst = np.zeros(10)
    diverged = np.zeros(10, bool)
    for k in range(env.scenario.max_steps // 10):
        a, state = model.predict(
            venv.normalize_obs(obs), state=state, episode_start=starts, deterministic=True
        )
        obs, _, dones, infos = env.step(a)
        starts = dones
        t = env.core.time[0] if not dones.any() else (k + 1) * 0.1
        e = (
            np.abs(env.core.x[:, :, 0] - env.core.reference()[:, 0][:, None])
            if not dones.any()
            else None
        )
        for i in np.flatnonzero(dones[:: env.n_agents]):
            diverged[i] |= bool(infos[i * env.n_agents].get("diverged", False))
        if e is not None and t >= 10.0 - 1e-9:
            worst = np.maximum(worst, e.max(axis=1))
        if dones.all():
            break
    worst[diverged] = np.inf
    return {
        "sse_per_seed": worst.round(3).tolist(),
        "sse_median": float(np.median(worst)),
        "diverged": int(diverged.sum()),
    }


res = {
    "timesteps": int(model.num_timesteps),
    "wall_s": round(wall, 1),
    "sps": round(model.num_timesteps / wall),
    "reversed-direction": evaluate("reversed-direction"),
    "direction-switch": evaluate("direction-switch"),
    "paper-fault-attack": evaluate("paper-fault-attack"),
}
print(json.dumps(res), flush=True)
open(sys.argv[2] if len(sys.argv) > 2 else "rppo.json", "w").write(json.dumps(res, indent=1))
