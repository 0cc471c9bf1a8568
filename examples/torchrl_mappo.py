"""MAPPO with TorchRL on the mas-envs ParallelEnv: one shared actor (decentralised: each
follower acts on its own observation), a centralised critic, a synchronous collector, GAE and
the clipped PPO loss — the recipe of TorchRL's multi-agent PPO tutorial, unchanged, on
``mas_envs.parallel_env`` through TorchRL's own ``PettingZooWrapper``.

    pip install -e ".[clients]"
    python examples/torchrl_mappo.py --iterations 20 --out runs/torchrl-mappo
    mas-envs compare --random-init --policy examples.torchrl_mappo:policy   # (see below)

The trained actor is saved as ``DIR/actor.pt``; :func:`load_actor` turns it into a policy for
``mas-envs compare`` (``controllers.callable.CallablePolicy``), so it is measured on exactly the same
metrics, scenarios and seeds as the analytic controllers. ``examples.torchrl_mappo:policy``
loads ``$MAS_ENVS_TORCHRL_ACTOR`` (default ``runs/torchrl-mappo/actor.pt``).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn

GROUP = "follower"


def make_env(scenario: str, decision_interval: int, seed: int):
    from torchrl.envs import RewardSum, TransformedEnv
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper

    import mas_envs

    base = mas_envs.parallel_env(scenario, decision_interval=decision_interval)
    env = PettingZooWrapper(base, use_mask=False, seed=seed)
    return TransformedEnv(env, RewardSum(in_keys=[env.reward_key],
                                         out_keys=[(GROUP, "episode_reward")]))  # fmt: skip


def build_actor(obs_dim: int, n_agents: int, cells: int = 64) -> nn.Module:
    """Shared MLP: one follower's observation -> (loc, scale) of its action."""
    from tensordict.nn import NormalParamExtractor
    from torchrl.modules import MultiAgentMLP

    return nn.Sequential(
        MultiAgentMLP(n_agent_inputs=obs_dim, n_agent_outputs=2, n_agents=n_agents,
                      centralised=False, share_params=True, depth=2, num_cells=cells,
                      activation_class=nn.Tanh),
        NormalParamExtractor(),
    )  # fmt: skip


def train(args) -> dict:
    from tensordict.nn import TensorDictModule

    try:
        from torchrl.collectors import Collector as SyncDataCollector  # torchrl >= 0.15
    except ImportError:
        from torchrl.collectors import SyncDataCollector
    from torchrl.data import LazyTensorStorage, ReplayBuffer
    from torchrl.data.replay_buffers.samplers import SamplerWithoutReplacement
    from torchrl.modules import MultiAgentMLP, ProbabilisticActor, TanhNormal
    from torchrl.objectives import ClipPPOLoss, ValueEstimators

    torch.manual_seed(args.seed)
    env = make_env(args.scenario, args.decision_interval, args.seed)
    obs_dim = env.observation_spec[GROUP, "observation"].shape[-1]
    n_agents = env.observation_spec[GROUP, "observation"].shape[-2]
    actor_net = build_actor(obs_dim, n_agents)
    actor = ProbabilisticActor(
        TensorDictModule(actor_net, in_keys=[(GROUP, "observation")],
                         out_keys=[(GROUP, "loc"), (GROUP, "scale")]),
        spec=env.full_action_spec[env.action_key], in_keys=[(GROUP, "loc"), (GROUP, "scale")],
        out_keys=[env.action_key], distribution_class=TanhNormal,
        distribution_kwargs={"low": -1.0, "high": 1.0}, return_log_prob=True,
    )  # fmt: skip
    critic = TensorDictModule(
        MultiAgentMLP(n_agent_inputs=obs_dim, n_agent_outputs=1, n_agents=n_agents,
                      centralised=True, share_params=True, depth=2, num_cells=64,
                      activation_class=nn.Tanh),
        in_keys=[(GROUP, "observation")], out_keys=[(GROUP, "state_value")],
    )  # fmt: skip
    collector = SyncDataCollector(env, actor, frames_per_batch=args.frames_per_batch,
                                  total_frames=args.frames_per_batch * args.iterations)  # fmt: skip
    buffer = ReplayBuffer(storage=LazyTensorStorage(args.frames_per_batch),
                          sampler=SamplerWithoutReplacement(), batch_size=args.minibatch)  # fmt: skip
    loss = ClipPPOLoss(actor_network=actor, critic_network=critic, clip_epsilon=0.2,
                       entropy_coeff=1e-4, normalize_advantage=False)  # fmt: skip
    loss.set_keys(reward=env.reward_key, action=env.action_key, value=(GROUP, "state_value"),
                  done=(GROUP, "done"), terminated=(GROUP, "terminated"))  # fmt: skip
    loss.make_value_estimator(ValueEstimators.GAE, gamma=0.99, lmbda=0.95)
    optim = torch.optim.Adam(loss.parameters(), lr=3e-4)
    log, t0, frames = [], time.perf_counter(), 0
    for it, batch in enumerate(collector):
        # per-agent done flags for GAE (the wrapper reports done at the root and per group)
        for key in ("done", "terminated"):
            root = batch.get(("next", key))
            batch.set(("next", GROUP, key), root.unsqueeze(-1).expand(
                batch.get_item_shape(("next", env.reward_key))))  # fmt: skip
        with torch.no_grad():
            loss.value_estimator(batch, params=loss.critic_network_params,
                                 target_params=loss.target_critic_network_params)  # fmt: skip
        buffer.extend(batch.reshape(-1))
        for _ in range(args.epochs):
            for _ in range(args.frames_per_batch // args.minibatch):
                sub = buffer.sample()
                out = loss(sub)
                total = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
                optim.zero_grad()
                total.backward()
                nn.utils.clip_grad_norm_(loss.parameters(), 1.0)
                optim.step()
        collector.update_policy_weights_()
        frames += batch.numel()
        done = batch.get(("next", GROUP, "done"))
        ep = batch.get(("next", GROUP, "episode_reward"))[done]
        log.append({"iteration": it, "frames": frames, "wall_s": time.perf_counter() - t0,
                    "episode_reward": float(ep.mean()) if ep.numel() else None})  # fmt: skip
        print(json.dumps(log[-1]), flush=True)
    collector.shutdown()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    torch.save({"state_dict": actor_net.state_dict(), "obs_dim": obs_dim, "n_agents": n_agents,
                "decision_interval": args.decision_interval}, out / "actor.pt")  # fmt: skip
    (out / "log.json").write_text(json.dumps(log, indent=2))
    return {"log": log, "collect_and_train_fps": frames / (time.perf_counter() - t0)}


def load_actor(path: str | Path):
    """The saved actor as a ``mas-envs compare`` policy: ``(E, N, D)`` observations ->
    deterministic actions ``tanh(loc)`` in [-1, 1] ``(E, N)``, deciding every
    ``decision_interval`` control steps as in training."""
    from controllers.callable import CallablePolicy

    saved = torch.load(path, weights_only=True)
    net = build_actor(saved["obs_dim"], saved["n_agents"])
    net.load_state_dict(saved["state_dict"])
    net.eval()

    def act(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            loc, _ = net(torch.as_tensor(obs, dtype=torch.float32))
        return torch.tanh(loc).squeeze(-1).numpy().astype(float)

    act.decision_interval = saved["decision_interval"]
    return CallablePolicy(act, name=f"torchrl-mappo:{Path(path).parent.name}")


def policy(obs: np.ndarray) -> np.ndarray:
    """``--policy examples.torchrl_mappo:policy``: the actor at $MAS_ENVS_TORCHRL_ACTOR."""
    if not hasattr(policy, "_pol"):
        policy._pol = load_actor(os.environ.get("MAS_ENVS_TORCHRL_ACTOR",
                                                "runs/torchrl-mappo/actor.pt"))  # fmt: skip
    return policy._pol.fn(obs)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="randomized")
    p.add_argument("--decision-interval", type=int, default=10)
    p.add_argument("--iterations", type=int, default=20)
    p.add_argument("--frames-per-batch", type=int, default=2000)
    p.add_argument("--minibatch", type=int, default=500)
    p.add_argument("--epochs", type=int, default=4)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="runs/torchrl-mappo")
    train(p.parse_args(argv))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
