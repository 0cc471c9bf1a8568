"""BenchMARL's MAPPO (or IPPO, MASAC) on a mas-envs task over the native TorchRL env.

    pip install --no-deps benchmarl            # after the clients extra (README, "Clients")
    python examples/benchmarl_mappo.py --out runs/benchmarl-mappo
    mas-envs compare --random-init --policy runs/benchmarl-mappo

The task is :class:`mas_envs.integrations.benchmarl.MasEnvsTask` (a preset, default
``randomized``) with its defaults: a decision every 10 control steps and observations and
state normalised by fixed, seeded statistics. BenchMARL's algorithm, model and experiment
classes run unchanged; the settings that make MAPPO track (docs/experiments.md, "BenchMARL
MAPPO") are set here, as SB3's PPO of ``mas-envs train`` is configured:

* the initial policy: the actor's output layer scaled by 0.01 at initialisation (``loc ≈ 0``)
  and the scale mapping ``biased_softplus_0.14`` (initial std 0.14 before the tanh), where
  BenchMARL's MLP output and std 1 make the initial actions throw the plant out of its box;
* MLPs of 64 × 64 (BenchMARL: 256 × 256), lr 3e-4 (5e-5), GAE λ 0.95 (0.9), γ 0.99,
  entropy 0, clip 0.2;
* 400 iterations × 6000 decisions (30 envs × one 200-decision episode each), 4 passes of
  minibatches of 1000 per batch (BenchMARL: 45 passes of 400);
* MASAC (off-policy): the same initial policy (its std is then learned), models, lr and
  γ; 150 iterations × 6000 decisions, 300 gradient steps of 256 decisions each per
  iteration (45 k in all), a replay buffer of 1 M decisions (the whole run), BenchMARL's
  MASAC config otherwise (temperature from 1, tuned to the target entropy);
* ``--scenario`` is a preset or a scenario file ``{base: PRESET, overrides: ...}``
  (``examples/scenarios/graph-general.yaml``: the ``randomized-graph`` task with the local
  graph observation, ``integrations.benchmarl.task_of``);
* no evaluation, loggers or checkpoints; per iteration ``{frames, wall_s, reward, diverged}``
  is printed and kept in ``meta.json``.

The trained policy's deterministic actor is exported as weights, ``DIR/actor.pt`` (tensors
only), and an architecture spec in ``DIR/meta.json`` (format ``mas-envs/mlp-actor-v1``), the
task's observation normalisation folded into the first layer (the actor takes raw
observations); ``mas-envs compare --policy DIR`` rebuilds it (``training.torchrl_policy``)
without BenchMARL or TorchRL, runs no code from the directory, and measures it on the same
scenarios, seeds and metrics as the analytic controllers.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import torch
from benchmarl.experiment.callback import Callback
from torch import nn

ALGORITHMS = ("mappo", "ippo", "masac")
#: the defaults of the options left unset (None) on the command line, per algorithm kind:
#: on-policy, passes over each batch and their minibatch; off-policy (MASAC), gradient steps
#: per iteration, their batch and the replay buffer (decisions)
DEFAULTS = {
    "on-policy": {"iterations": 400, "minibatch_iters": 4, "minibatch": 1000, "buffer": None},
    "off-policy": {"iterations": 150, "minibatch_iters": 300, "minibatch": 256,
                   "buffer": 1_000_000},
}  # fmt: skip


def resolve(args) -> argparse.Namespace:
    """``args`` with the options left unset filled by :data:`DEFAULTS` of the algorithm."""
    kind = "off-policy" if args.algorithm == "masac" else "on-policy"
    out = argparse.Namespace(**vars(args))
    for k, v in DEFAULTS[kind].items():
        if getattr(out, k) is None:
            setattr(out, k, v)
    return out


class IterationLog(Callback):
    """Appends per collected batch ``{iteration, frames, wall_s, reward, diverged}`` to
    ``log`` and prints it (reward: mean per follower and decision; diverged: episodes of the
    batch ended by divergence)."""

    def __init__(self, log: list):
        super().__init__()
        self.log, self.t0, self.frames = log, time.perf_counter(), 0

    def on_batch_collected(self, batch):
        from mas_envs.integrations.benchmarl import GROUP

        self.frames += batch.numel()
        line = {"iteration": len(self.log), "frames": self.frames,
                "wall_s": round(time.perf_counter() - self.t0, 1),
                "reward": round(float(batch.get(("next", GROUP, "reward")).mean()), 4),
                "diverged": int(batch.get(("next", "terminated")).sum())}  # fmt: skip
        self.log.append(line)
        print(json.dumps(line), flush=True)


def make_experiment(args, save_folder, log: list | None = None):
    from benchmarl.algorithms import IppoConfig, MappoConfig, MasacConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig

    from mas_envs.integrations.benchmarl import task_of

    algo = {"mappo": MappoConfig, "ippo": IppoConfig, "masac": MasacConfig}[args.algorithm]
    args = resolve(args)
    task = task_of(
        args.scenario,
        config={"decision_interval": args.decision_interval, "normalize_obs": args.normalize_obs},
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
    if args.buffer is not None:  # off-policy
        cfg.off_policy_memory_size = args.buffer
    cfg.lr = args.lr
    cfg.gamma = args.gamma
    cfg.evaluation, cfg.render, cfg.loggers, cfg.create_json = False, False, [], False
    cfg.checkpoint_at_end, cfg.checkpoint_interval = False, 0
    cfg.save_folder = str(save_folder)
    algo_cfg = algo.get_from_yaml()
    algo_cfg.scale_mapping = f"biased_softplus_{args.init_std}"
    if args.algorithm in ("mappo", "ippo"):
        algo_cfg.lmbda, algo_cfg.entropy_coef = args.lmbda, args.entropy_coef
    model = MlpConfig.get_from_yaml()
    model.num_cells = list(args.num_cells)
    experiment = Experiment(task=task, algorithm_config=algo_cfg, model_config=model,
                            seed=args.seed, config=cfg,
                            callbacks=[IterationLog([] if log is None else log)])  # fmt: skip
    scale_output_layer(experiment, args.actor_out_init)
    return experiment


def scale_output_layer(experiment, gain: float) -> None:
    """Multiplies the actor's output layer by ``gain`` in place (the collector's policy and the
    loss share these parameters): with a small gain the initial policy is ``loc ≈ 0`` with
    the scale mapping's initial std, as SB3 initialises its action head (gain 0.01)."""
    from torchrl.modules import MultiAgentMLP

    from mas_envs.integrations.benchmarl import GROUP

    net = _loc_module(experiment.policy, GROUP)
    (mlp,) = [m for m in net.modules() if isinstance(m, MultiAgentMLP)]
    last = [name for name, m in mlp._empty_net.named_children() if isinstance(m, nn.Linear)][-1]
    with torch.no_grad():
        for p in ("weight", "bias"):
            mlp.params[last, p].mul_(gain)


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


def observation_norm(env, key) -> tuple[torch.Tensor, torch.Tensor] | None:
    """``(loc, scale)`` of the env's ``ObservationNorm`` of ``key`` (``(x − loc)/scale``), or
    None if the observations reach the policy raw."""
    from torchrl.envs.transforms import ObservationNorm

    found = [t for t in getattr(env, "transform", []) if isinstance(t, ObservationNorm)
             and key in t.in_keys]  # fmt: skip
    if not found:
        return None
    (norm,) = found
    if not norm.standard_normal:
        raise ValueError("an ObservationNorm that is not standard_normal has no export")
    return norm.loc.detach().clone(), norm.scale.detach().clone()


def fold_normalization(weights: dict, loc: torch.Tensor, scale: torch.Tensor) -> dict:
    """The weights of the first layer applied to ``(x − loc)/scale`` as weights on ``x``:
    ``W' = W/scale``, ``b' = b − W'·loc`` (a per-agent leading axis is kept)."""
    w, b = weights["0.weight"], weights["0.bias"]
    w2 = w / scale
    return {**weights, "0.weight": w2.contiguous(), "0.bias": (b - w2 @ loc).contiguous()}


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
    norm = observation_norm(env, (GROUP, "observation"))
    if norm is not None:
        weights = fold_normalization(weights, *norm)
    actor = MLPActor(check_architecture(arch, "export"), weights, n, "export")
    probe = torch.randn(7, n, d) * 3
    seen = probe if norm is None else (probe - norm[0]) / norm[1]
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        ref = policy(TensorDict({GROUP: {"observation": seen}}, batch_size=[7]))
    want = ref.get((GROUP, "action")).reshape(7, n).numpy()
    got = actor(probe.numpy())
    if not abs(got - want).max() <= 1e-4:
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
        "iterations": args.iterations, "frames": log[-1]["frames"],
        "wall_s": log[-1]["wall_s"], "settings": settings(args),
        "observation_norm": None if norm is None else "folded into layer 0", "log": log,
    }  # fmt: skip
    (out / "meta.json").write_text(json.dumps(meta, indent=2))
    return out


def settings(args) -> dict:
    """The settings of the run (meta.json): the command line, unset options resolved
    (:func:`resolve`), those that do not apply to the algorithm left out."""
    skip = {"out"} | ({"lmbda", "entropy_coef"} if args.algorithm == "masac" else set())
    return {k: v for k, v in vars(resolve(args)).items() if k not in skip and v is not None}


def train(args) -> dict:
    args = resolve(args)
    torch.manual_seed(args.seed)
    t0 = time.perf_counter()
    iterations: list[dict] = []
    with tempfile.TemporaryDirectory() as tmp:  # BenchMARL's own files (no checkpoints here)
        experiment = make_experiment(args, tmp, iterations)
        experiment.run()
    wall = time.perf_counter() - t0
    Path(args.out).mkdir(parents=True, exist_ok=True)
    frames = experiment.total_frames
    log = [*iterations, {"frames": int(frames), "iterations": int(experiment.n_iters_performed),
                         "wall_s": wall, "mean_return": _mean_return(experiment)}]  # fmt: skip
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


def parser() -> argparse.ArgumentParser:
    """The command line; its defaults are the settings of docs/experiments.md."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--algorithm", choices=ALGORITHMS, default="mappo")
    p.add_argument("--scenario", default="randomized")
    p.add_argument("--decision-interval", type=int, default=10)
    p.add_argument("--iterations", type=int, default=None,
                   help=f"default {DEFAULTS['on-policy']['iterations']} (MASAC: "
                        f"{DEFAULTS['off-policy']['iterations']})")  # fmt: skip
    p.add_argument("--n-envs", type=int, default=30, help="batched envs of the collector")
    p.add_argument("--frames-per-batch", type=int, default=6000, help="decisions per iteration")
    p.add_argument("--minibatch", type=int, default=None,
                   help="minibatch (off-policy: the batch of a gradient step); default 1000 "
                        f"(MASAC: {DEFAULTS['off-policy']['minibatch']})")  # fmt: skip
    p.add_argument("--minibatch-iters", type=int, default=None,
                   help="passes over the batch per iteration, default 4 (off-policy: gradient "
                        f"steps, MASAC: {DEFAULTS['off-policy']['minibatch_iters']})")  # fmt: skip
    p.add_argument("--buffer", type=int, default=None,
                   help="replay buffer in decisions (off-policy; MASAC: "
                        f"{DEFAULTS['off-policy']['buffer']:,})")  # fmt: skip
    p.add_argument("--lr", type=float, default=3e-4)
    p.add_argument("--gamma", type=float, default=0.99)
    p.add_argument("--lmbda", type=float, default=0.95, help="GAE lambda (MAPPO, IPPO)")
    p.add_argument("--entropy-coef", type=float, default=0.0, help="MAPPO, IPPO")
    p.add_argument("--init-std", type=float, default=0.14,
                   help="the actor's initial std before the tanh")  # fmt: skip
    p.add_argument("--num-cells", type=lambda s: [int(w) for w in s.split(",")], default=[64, 64],
                   help="hidden widths of actor and critic")  # fmt: skip
    p.add_argument("--normalize-obs", action=argparse.BooleanOptionalAction, default=True)
    p.add_argument("--actor-out-init", type=float, default=0.01,
                   help="the actor's output layer is scaled by this at initialisation")  # fmt: skip
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="runs/benchmarl-mappo")
    return p


def main(argv=None) -> int:
    train(parser().parse_args(argv))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
