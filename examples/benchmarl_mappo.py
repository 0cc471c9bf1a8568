"""BenchMARL's MAPPO (or IPPO, MASAC), unchanged, on a mas-envs task over the native TorchRL env.

    pip install --no-deps benchmarl            # after the clients extra (README, "Clients")
    python examples/benchmarl_mappo.py --iterations 20 --out runs/benchmarl-mappo
    mas-envs compare --random-init --policy runs/benchmarl-mappo

The task is :class:`mas_envs.integrations.benchmarl.MasEnvsTask` (a preset, default ``randomized``), the
algorithm, model and experiment configs are BenchMARL's own YAML defaults with only the budget
changed here: iterations, learning rate 3e-4 (BenchMARL: 5e-5), 4 passes of minibatches of
1000 over each batch of 6000 decisions (BenchMARL: 45 passes of 400, about a minute of
gradient steps per iteration on 2 CPU cores), no evaluation, loggers or checkpoints. The trained
policy's deterministic actor is exported as weights, ``DIR/actor.pt`` (tensors only), and an
architecture spec in ``DIR/meta.json`` (format ``mas-envs/mlp-actor-v1``); ``mas-envs compare
--policy DIR`` rebuilds it (``training.torchrl_policy``) without BenchMARL or TorchRL, runs no
code from the directory, and measures it on the same scenarios, seeds and metrics as the
analytic controllers.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch
from torch import nn

ALGORITHMS = ("mappo", "ippo", "masac")


def make_experiment(args):
    from benchmarl.algorithms import IppoConfig, MappoConfig, MasacConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig

    from mas_envs.integrations.benchmarl import MasEnvsTask

    algo = {"mappo": MappoConfig, "ippo": IppoConfig, "masac": MasacConfig}[args.algorithm]
    task = MasEnvsTask[args.scenario.upper().replace("-", "_")].get_task(
        config={"decision_interval": args.decision_interval}
    )
    cfg = ExperimentConfig.get_from_yaml()
    frames = args.frames_per_batch
    cfg.sampling_device = cfg.train_device = cfg.buffer_device = "cpu"
    cfg.max_n_iters, cfg.max_n_frames = args.iterations, None
    cfg.on_policy_collected_frames_per_batch = frames
    cfg.on_policy_n_envs_per_worker = args.n_envs
    cfg.on_policy_n_minibatch_iters = args.minibatch_iters
    cfg.on_policy_minibatch_size = args.minibatch
    cfg.off_policy_collected_frames_per_batch = frames
    cfg.off_policy_n_envs_per_worker = args.n_envs
    cfg.off_policy_n_optimizer_steps = args.minibatch_iters
    cfg.off_policy_train_batch_size = args.minibatch
    cfg.off_policy_memory_size = max(10 * frames, 10_000)
    cfg.lr = args.lr
    cfg.evaluation, cfg.render, cfg.loggers, cfg.create_json = False, False, [], False
    cfg.checkpoint_at_end, cfg.checkpoint_interval = False, 0
    out = Path(args.out)
    (out / "benchmarl").mkdir(parents=True, exist_ok=True)
    cfg.save_folder = str(out / "benchmarl")
    return Experiment(task=task, algorithm_config=algo.get_from_yaml(),
                      model_config=MlpConfig.get_from_yaml(), seed=args.seed, config=cfg)  # fmt: skip


def _loc_module(policy: nn.Module, group: str) -> nn.Module:
    """The module of ``policy`` that writes ``(group, "loc")`` (its network)."""
    from tensordict.nn import ProbabilisticTensorDictModule, TensorDictModuleBase

    for mod in policy.modules():
        if (
            isinstance(mod, TensorDictModuleBase)
            and not isinstance(mod, ProbabilisticTensorDictModule)
            and (group, "loc") in getattr(mod, "out_keys", [])
            and (group, "action") not in getattr(mod, "out_keys", [])
        ):
            return mod
    raise ValueError("the policy has no module writing (group, 'loc'): not a Tanh-Normal actor")


ACTIVATION_NAMES = {nn.Tanh: "tanh", nn.ReLU: "relu", nn.ELU: "elu", nn.GELU: "gelu",
                    nn.SiLU: "silu", nn.Identity: "identity"}  # fmt: skip


def actor_weights(net: nn.Module, low, high) -> tuple[dict, dict]:
    """The architecture spec and weights (``training.torchrl_policy``) of BenchMARL's actor
    network ``net`` (the module writing ``loc``: a decentralised ``MultiAgentMLP``, then the
    normal-parameter split whose first half is ``loc``)."""
    from torchrl.modules import MultiAgentMLP

    mlps = [m for m in net.modules() if isinstance(m, MultiAgentMLP)]
    if len(mlps) != 1 or mlps[0].centralized:
        raise ValueError("the actor is not one decentralised MultiAgentMLP")
    mlp = mlps[0]
    layers, acts, weights = [], set(), {}
    for name, mod in mlp._empty_net.named_children():
        if isinstance(mod, nn.Linear):
            k = len(layers) - 1 if layers else 0
            layers += [mod.in_features] if not layers else []
            layers.append(mod.out_features)
            for p in ("weight", "bias"):
                weights[f"{k}.{p}"] = mlp.params[name, p].detach().clone().contiguous()
        elif type(mod) in ACTIVATION_NAMES:
            acts.add(ACTIVATION_NAMES[type(mod)])
        else:
            raise ValueError(f"the actor's layer {name} ({type(mod).__name__}) has no spec")
    if len(acts) > 1:
        raise ValueError(f"the actor mixes activations {sorted(acts)}")
    low, high = float(low.min()), float(high.max())
    arch = {"layers": layers, "activation": acts.pop() if acts else "identity",
            "per_agent": not mlp.share_params, "loc": [0, layers[-1] // 2],
            "low": low, "high": high}  # fmt: skip
    return arch, weights


def export_policy(experiment, args, log: list) -> Path:
    """``DIR/actor.pt`` (weights) and ``DIR/meta.json`` (architecture and training) for
    ``mas-envs compare --policy``; checked to act as the policy in ``DETERMINISTIC`` mode."""
    import copy

    from tensordict import TensorDict
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    import mas_envs
    from mas_envs.integrations.benchmarl import GROUP
    from training.torchrl_policy import FORMAT, WEIGHTS, MLPActor, check_architecture

    env = experiment.test_env
    n, d = env.n_agents, env.core.obs_dim
    policy = copy.deepcopy(experiment.policy).requires_grad_(False).eval()
    spec = env.full_action_spec_unbatched[GROUP, "action"]
    arch, weights = actor_weights(_loc_module(policy, GROUP), spec.space.low, spec.space.high)
    actor = MLPActor(check_architecture(arch, "export"), weights, n, "export")
    probe = torch.randn(7, n, d) * 3
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        ref = policy(TensorDict({GROUP: {"observation": probe}}, batch_size=[7]))
    want = ref.get((GROUP, "action")).reshape(7, n).numpy()
    got = actor(probe.numpy())
    if not abs(got - want).max() <= 1e-5:
        raise RuntimeError(f"exported actor differs from the policy by {abs(got - want).max()}")
    out = Path(args.out)
    torch.save(weights, out / WEIGHTS)
    sc = mas_envs.make_scenario(args.scenario)
    meta = {
        "format": FORMAT, "architecture": arch,
        "name": f"benchmarl-{args.algorithm}:{out.name}",
        "algorithm": args.algorithm, "scenario": args.scenario, "seed": args.seed,
        "decision_interval": args.decision_interval, "control_dt": sc.control_dt,
        "n_agents": n, "obs_dim": d,
        "observation_layout": {k: [v.start, v.stop] for k, v in sc.observation_layout.items()},
        "iterations": args.iterations, "frames": log[-1]["frames"], "log": log,
    }  # fmt: skip
    (out / "meta.json").write_text(json.dumps(meta, indent=2))
    return out


def train(args) -> dict:
    torch.manual_seed(args.seed)
    experiment = make_experiment(args)
    log: list[dict] = []
    t0 = time.perf_counter()
    experiment.run()
    wall = time.perf_counter() - t0
    frames = experiment.total_frames
    log.append({"frames": int(frames), "iterations": int(experiment.n_iters_performed),
                "wall_s": wall, "mean_return": _mean_return(experiment)})  # fmt: skip
    out = export_policy(experiment, args, log)
    print(json.dumps(log[-1]), flush=True)
    print(f"policy: {out / 'actor.pt'}  (mas-envs compare --policy {out})")
    return {"log": log, "out": str(out)}


def _mean_return(experiment) -> float | None:
    """The mean undiscounted return of 4 deterministic episodes of the trained policy (per
    follower and decision, summed over the episode)."""
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from mas_envs.integrations.benchmarl import GROUP

    env = experiment.test_env
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        td = env.rollout(experiment.max_steps, experiment.policy, break_when_any_done=True)
    return float(td.get(("next", GROUP, "reward")).sum(-3).mean())


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--algorithm", choices=ALGORITHMS, default="mappo")
    p.add_argument("--scenario", default="randomized")
    p.add_argument("--decision-interval", type=int, default=10)
    p.add_argument("--iterations", type=int, default=20)
    p.add_argument("--n-envs", type=int, default=30, help="batched envs of the collector")
    p.add_argument("--frames-per-batch", type=int, default=6000, help="decisions per iteration")
    p.add_argument("--minibatch", type=int, default=1000)
    p.add_argument(
        "--minibatch-iters",
        type=int,
        default=4,
        help="passes over the batch per iteration (on-policy; off-policy: gradient steps)",
    )
    p.add_argument("--lr", type=float, default=3e-4)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="runs/benchmarl-mappo")
    train(p.parse_args(argv))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
