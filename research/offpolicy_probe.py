"""The SAC/TD3 probes of docs/negative-results/learning.md ("The probes"): train with TrainConfig
overrides for a wall-time budget; every 20 k decisions log the critic (mean and min of
min(Q1, Q2) at the actor's action over 2048 replay samples), the actor's mean |a| and saturated
share, the buffer's mean reward, SAC's entropy coefficient and its policy's entropy (−mean log π
on those samples), the observation std and the
evaluation SSE; at the end evaluate on 10 seeds and append a line to OUT.jsonl.

    python research/offpolicy_probe.py '{"name": "sac-b04", "algo": "sac", "budget": 150}' [OUT.jsonl]

Extra keys besides TrainConfig fields: name, budget (s of training), action_bound (override the
action space; the same as action_limit), mask (observation fields to zero, e.g. ["u_prev"], in
training and in the evaluations; mask_time: true is ["time"]), model_kw (model
attributes to set), ctor_kw (extra constructor arguments, e.g. {"n_steps": 5}), policy_kw (merged
into the policy's keyword arguments, e.g. {"n_critics": 2} for TQC);
advantage_scale (a critic Q = V(s) + c·A(s, a) with c the given scale), increment (the action
moves the command: u = u_prev + increment·a·u_max, through a residual on a "hold" law) and
critic_layernorm (LayerNorm after every hidden layer of the critics);
error_integral (τ in s: every observation gains a leaky integral of its measured error,
I ← e^(−T/τ)·I + T·e at every decision, T the decision's duration, zero at a reset — in
training and in the evaluations); action_power p (the applied action is s·sign(a/s)·|a/s|^p
for an action a in Box(−s, s): fine resolution near zero, the full bound at ±s); quadratic_critic
(every critic is Q(s, a) = V(s) − ½·softplus(P(s))·(a − tanh(M(s)))², one network with the three
heads: the normalised-advantage-function form of Gu et al. 2016, whose greedy action M is a
network output instead of the argmax of a generic Q); hard_target (SAC's TD target without the
entropy term, r + γ·min Q'(s', a'), a' ~ π: the critic estimates the plain return of the
stochastic policy, the entropy stays in the actor's and α's losses only); fine_error w (every
observation gains clip(e/w, −1, 1) of its measured error e: a feature that resolves small errors
whatever the normalisation's scale, in training and in the evaluations); awr β (SAC's actor
update replaced by an advantage-weighted log-likelihood of the replay buffer's actions, weights
softmax(A/(β·std A)) over the batch with A = min Q(s, a) − mean of min Q(s, a′) over 4 a′ ~ π;
the entropy term and the critic stay SAC's: the policy's mean learns from which actions did
better, as PPO's does, not from the critic's slope in the action). TD3's action penalty is
the TrainConfig field ``action_penalty`` (training/td3_policy.py), set in a spec like any
other field; sac_penalty λ gives SAC's actor that
penalty in Q's own units, ``Q − λ·mean|Q|·|a|²`` (its critics' training unchanged); peng
[λ, H] makes SAC's critic target Peng's Q(λ) return over H stored decisions (PengBuffer);
penalty_schedule [λ_end, t0, t1] moves TD3's action penalty linearly from its value to λ_end
between decisions t0 and t1; shaping [w, λ]: potential-based reward
shaping in training (Ng et al. 1999: r + γ·Φ(s') − Φ(s), which leaves the optimal policy
unchanged) with Φ = −w·min(σ², e_cap²) on the measured sliding variable σ = ė + λ·e, so that one
decision's action has an immediate effect on the reward (through ė) instead of one of order
T² through e; sigma_cost [w, λ]: the training reward pays T·w·min(s², e_cap²) more per decision,
s = e + ė/λ at the decision's end (a cost on the sliding variable, in the error's units: it
changes the objective, towards tracking with ė → −λ·e); and model_actor
{"svg": s, "mix": m, "sigma": [w, λ], "hidden": 128, "lr": 1e-3}: SAC with a one-step model
(o, a) → (o′, r) learned from the replay batches, whose actor loss is s × the SVG(1) objective
(−r̂ − γ·V(ô′) through the model, Heess et al. 2015) + m × SAC's own + w·mean(min(σ̂′²,
(λ·e_cap)²)) at the predicted next observation (the library's ``sliding_weight``,
training/sliding_actor.py, written out here as one joint loss).

``"algo": "sac"`` and ``"algo": "td3"`` are the plain learners (``sliding_weight`` 0);
``sac-sliding`` and ``td3-sliding`` add the sliding term (``sliding_weight`` 3, ``sliding_rate``
12; model_actor writes that term itself and refuses ``sliding_weight`` > 0). TD3's default
budget is 100 k decisions: the 800 k TD3 probes add ``"timesteps": 800000,
"eval_freq": 50000`` to their spec.
"""

import json
import sys
import time

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback

import mas_envs
from training import model as M
from training import train as T
from training.config import TrainConfig

torch.set_num_threads(1)

spec = json.loads(sys.argv[1])
name = spec.pop("name")
bound = spec.pop("action_bound", None)
mask_time = spec.pop("mask_time", False)
masked = list(spec.pop("mask", [])) + (["time"] if mask_time else [])
model_kw = spec.pop("model_kw", {})
ctor_kw = spec.pop("ctor_kw", {})
policy_kw = spec.pop("policy_kw", {})
budget = spec.pop("budget", 150)
adv = spec.pop("advantage_scale", None)
increment = spec.pop("increment", None)
tau = spec.pop("error_integral", None)
power = spec.pop("action_power", None)
quadratic = spec.pop("quadratic_critic", False)
hard_target = spec.pop("hard_target", False)
fine = spec.pop("fine_error", None)
awr_beta = spec.pop("awr", None)
sac_penalty = spec.pop("sac_penalty", None)
peng = spec.pop("peng", None)
schedule = spec.pop("penalty_schedule", None)
shaping = spec.pop("shaping", None)
sigma_cost = spec.pop("sigma_cost", None)
model_actor = spec.pop("model_actor", None)
if spec.pop("critic_layernorm", False):  # LayerNorm after every hidden layer of the critics
    import stable_baselines3.common.policies as sb3_policies
    from torch import nn

    def mlp_ln(input_dim, output_dim, net_arch, activation_fn=nn.ReLU, **kw):
        layers, last = [], input_dim
        for width in net_arch:
            layers += [nn.Linear(last, width), nn.LayerNorm(width), activation_fn()]
            last = width
        return layers + [nn.Linear(last, output_dim)]

    sb3_policies.create_mlp = mlp_ln
if increment is not None:  # the command moves by increment·a from the previous one
    import controllers
    from controllers.base import Policy

    class HoldController(Policy):
        name = "hold"

        def __init__(self, layout, scenario, n_envs=1, **gains):
            super().__init__(layout, scenario, n_envs)

        def _act(self, obs):
            return obs[..., self.layout["u_prev"]][..., 0].astype(float)

    controllers.CONTROLLERS["hold"] = HoldController
    spec.update(residual="hold", residual_scale=increment)
cfg = TrainConfig(**{"eval_seeds": 5, "eval_freq": 10**9, **spec})
venv = T.make_vec_env(cfg)
if bound:
    venv.action_space = spaces.Box(-bound, bound, (1,), np.float32)
if masked:  # zero these observation fields, in training and in the evaluations
    from stable_baselines3.common.vec_env import VecEnvWrapper

    from training.policy import LearnedPolicy

    cols = np.r_[tuple(venv.observation_layout[f] for f in masked)]

    def zeroed(o):
        o = np.array(o, copy=True)
        o[..., cols] = 0
        return o

    class Masked(VecEnvWrapper):
        def reset(self):
            return zeroed(self.venv.reset())

        def step_wait(self):
            o, r, d, infos = self.venv.step_wait()
            for x in infos:
                if "terminal_observation" in x:
                    x["terminal_observation"] = zeroed(x["terminal_observation"])
            return zeroed(o), r, d, infos

    venv = Masked(venv)
    base_stacked_masked = LearnedPolicy._stacked
    LearnedPolicy._stacked = lambda self, flat: base_stacked_masked(self, zeroed(flat))


def append_column(venv, column):
    """Every row's observation gains ``column(obs_rows, previous, fresh)`` (its previous value,
    ``fresh``: the rows whose episode starts), in training (a VecEnv wrapper) and in the
    evaluations (LearnedPolicy, which keeps the previous value per row the same way)."""
    from stable_baselines3.common.vec_env import VecEnvWrapper

    from training.policy import LearnedPolicy

    def appended(o, col):
        return np.concatenate([o, np.asarray(col, np.float32)[..., None]], -1)

    class AppendColumn(VecEnvWrapper):
        def __init__(self, v):
            lo = np.append(v.observation_space.low, -np.inf).astype(np.float32)
            hi = np.append(v.observation_space.high, np.inf).astype(np.float32)
            super().__init__(v, observation_space=spaces.Box(lo, hi, dtype=np.float32))
            self.prev = np.zeros(v.num_envs)

        def reset(self):
            o = self.venv.reset()
            self.prev = column(o, self.prev, np.ones(len(o), bool))
            return appended(o, self.prev)

        def step_wait(self):
            o, r, d, infos = self.venv.step_wait()
            for i in np.flatnonzero(d):  # the finished episode's last observation
                term = infos[i].get("terminal_observation")
                if term is not None:
                    last = column(term[None], self.prev[i : i + 1], np.zeros(1, bool))
                    infos[i]["terminal_observation"] = appended(term, last[0])
            self.prev = column(o, self.prev, d)
            return appended(o, self.prev), r, d, infos

    key = f"_column_{id(column)}"  # this column's state on a LearnedPolicy
    base_alloc, base_reset, base_stacked = (
        LearnedPolicy._alloc, LearnedPolicy._reset_state, LearnedPolicy._stacked
    )  # fmt: skip

    def _alloc(self, n_envs):
        base_alloc(self, n_envs)
        rows = n_envs * self.n_agents
        setattr(self, key, (np.zeros(rows), np.ones(rows, bool)))

    def _reset_state(self, mask):
        base_reset(self, mask)
        getattr(self, key)[1][self._rows(mask)] = True

    def _stacked(self, flat):
        prev, fresh = getattr(self, key)
        col = column(flat, prev, fresh)
        setattr(self, key, (col, np.zeros_like(fresh)))
        return base_stacked(self, appended(flat, col))

    LearnedPolicy._alloc, LearnedPolicy._reset_state, LearnedPolicy._stacked = (
        _alloc, _reset_state, _stacked
    )  # fmt: skip
    return AppendColumn(venv)


E_COL = venv.observation_layout["error_measured"].start
TRAIN_SC = mas_envs.make_scenario(cfg.scenario)
T_DEC = cfg.decision_interval * TRAIN_SC.control_dt  # one decision's duration
if tau is not None:  # I ← e^(−T/τ)·I + T·e of error_measured per decision, 0 at a reset
    lam = float(np.exp(-T_DEC / tau))

    def leaky_integral(o, prev, fresh):
        return np.where(fresh, 0.0, lam * prev) + T_DEC * o[:, E_COL].astype(np.float64)

    venv = append_column(venv, leaky_integral)
if fine is not None:  # clip(e/w, -1, 1) of error_measured

    def fine_error(o, prev, fresh):
        return np.clip(o[:, E_COL].astype(np.float64) / fine, -1.0, 1.0)

    venv = append_column(venv, fine_error)
if power is not None:  # a = s·sign(a/s)·|a/s|^p, in training and in the evaluations
    from stable_baselines3.common.vec_env import VecEnvWrapper

    from training.policy import LearnedPolicy

    s_lim = cfg.action_limit

    def curve(a):
        a = np.asarray(a, dtype=float)
        return s_lim * np.sign(a) * np.abs(a / s_lim) ** power

    class ActionPower(VecEnvWrapper):
        def reset(self):
            return self.venv.reset()

        def step_async(self, actions):
            self.venv.step_async(curve(actions).astype(np.float32))

        def step_wait(self):
            return self.venv.step_wait()

    venv = ActionPower(venv)
    base_act = LearnedPolicy.act_batch
    LearnedPolicy.act_batch = lambda self, obs: curve(base_act(self, obs))
if shaping is not None:  # the potential-based shaping of research/shaping.py
    from shaping import SlidingShaping

    venv = SlidingShaping(venv, *shaping, cfg.gamma, TRAIN_SC.reward.error_cap)
if sigma_cost is not None:  # a cost on the sliding variable, in training only
    from shaping import sliding_variable
    from stable_baselines3.common.vec_env import VecEnvWrapper

    from training.sliding_actor import sliding_columns

    cols = sliding_columns(venv.observation_layout)
    w_s, lam_c = sigma_cost
    cap2 = TRAIN_SC.reward.error_cap**2  # bounded far from the reference, like the error term

    def cost(o):
        """The decision's cost T·w·min(s², e_cap²), s = σ/λ = ē + (x̄₂ − ẏ_r)/λ (the error's units)."""
        s_ = sliding_variable(o, cols, lam_c) / lam_c
        return T_DEC * w_s * np.minimum(s_**2, cap2)

    class SlidingCost(VecEnvWrapper):
        """r − cost(o'), o' the decision's last observation (an episode's own at its end)."""

        def reset(self):
            return self.venv.reset()

        def step_wait(self):
            o, r, d, infos = self.venv.step_wait()
            last = o.copy()
            for i in np.flatnonzero(d):
                if infos[i].get("terminal_observation") is not None:
                    last[i] = infos[i]["terminal_observation"]
            return o, (r - cost(last)).astype(np.float32), d, infos

    venv = SlidingCost(venv)
venv = T._wrap(cfg, venv)


def min_q(critic, obs, actions):
    """The minimum over a critic's Q-networks, ``(batch, 1)``: SAC's and TD3's pessimistic Q."""
    return torch.cat(critic(obs, actions), 1).min(1, keepdim=True).values


def sac_batches(model, gradient_steps, batch_size):
    """SAC's training loop up to its actor's update, as SB3 does it: per gradient step one
    replay batch, the entropy coefficient's and the critic's updates; yields ``(batch,
    actions, log_prob (batch, 1), α)`` (the actor's reparameterised actions at the batch's
    observations) for a probe's own actor loss."""
    model.policy.set_training_mode(True)
    opts = [model.actor.optimizer, model.critic.optimizer]
    model._update_learning_rate(opts + [o for o in [model.ent_coef_optimizer] if o])
    for _ in range(gradient_steps):
        data = model.replay_buffer.sample(batch_size, env=model._vec_normalize_env)
        yield (data, *_sac_entropy_and_critic_step(model, data))


def _sac_entropy_and_critic_step(model, data):
    from torch.nn import functional as F

    obs = data.observations
    actions_pi, log_prob = model.actor.action_log_prob(obs)
    log_prob = log_prob.reshape(-1, 1)
    if model.ent_coef_optimizer is not None:
        ent_coef = torch.exp(model.log_ent_coef.detach())
        ent_loss = -(model.log_ent_coef * (log_prob + model.target_entropy).detach())
        model.ent_coef_optimizer.zero_grad()
        ent_loss.mean().backward()
        model.ent_coef_optimizer.step()
    else:
        ent_coef = model.ent_coef_tensor
    with torch.no_grad():  # SAC's critic update, unchanged
        na, nlp = model.actor.action_log_prob(data.next_observations)
        nq = min_q(model.critic_target, data.next_observations, na)
        nq = nq - ent_coef * nlp.reshape(-1, 1)
        target = data.rewards + (1 - data.dones) * model.gamma * nq
    q_now = model.critic(obs, data.actions)
    critic_loss = 0.5 * sum(F.mse_loss(q, target) for q in q_now)
    model.critic.optimizer.zero_grad()
    critic_loss.backward()
    model.critic.optimizer.step()
    return actions_pi, log_prob, ent_coef


def policy_with_critic(critic_cls, **critic_kw):
    """SAC's or TD3's policy class whose critics are ``critic_cls(**kwargs, **critic_kw)``."""
    from stable_baselines3.sac.policies import SACPolicy
    from stable_baselines3.td3.policies import TD3Policy

    base = TD3Policy if cfg.algo == "td3" else SACPolicy

    def __init__(self, *args, action_penalty=0.0, **kwargs):
        if action_penalty:  # build_model passes TD3's penalty, which these critics lack
            raise ValueError(f"{critic_cls.__name__} probes need action_penalty 0 in the spec")
        base.__init__(self, *args, **kwargs)

    def make_critic(self, features_extractor=None):
        kw = self._update_features_extractor(self.critic_kwargs, features_extractor)
        return critic_cls(**kw, **critic_kw).to(self.device)

    name = f"{critic_cls.__name__}{base.__name__}"
    return type(name, (base,), {"__init__": __init__, "make_critic": make_critic})


# Q(s, a) = V(s) + adv·A(s, a): advantage updating (docs/negative-results/learning.md, "The probes")
if adv is not None:
    from stable_baselines3.common.policies import ContinuousCritic
    from stable_baselines3.common.torch_layers import create_mlp
    from torch import nn

    class AdvantageCritic(ContinuousCritic):  # the parent's q_networks are the A networks
        def __init__(self, *args, advantage_scale=1.0, **kwargs):
            super().__init__(*args, **kwargs)
            self.scale = advantage_scale
            self.v_networks = []
            for idx in range(self.n_critics):
                v_net = nn.Sequential(*create_mlp(kwargs["features_dim"], 1, kwargs["net_arch"]))
                self.add_module(f"vf{idx}", v_net)
                self.v_networks.append(v_net)

        def forward(self, obs, actions):
            with torch.set_grad_enabled(not self.share_features_extractor):
                f = self.extract_features(obs, self.features_extractor)
            qa = torch.cat([f, actions], dim=1)
            return tuple(
                v(f) + self.scale * q(qa) for v, q in zip(self.v_networks, self.q_networks)
            )

        def q1_forward(self, obs, actions):
            with torch.no_grad():
                f = self.extract_features(obs, self.features_extractor)
            return self.v_networks[0](f) + self.scale * self.q_networks[0](
                torch.cat([f, actions], 1)
            )

    ctor_kw["policy"] = policy_with_critic(AdvantageCritic, advantage_scale=adv)
if quadratic:  # Q = V − ½·softplus(P)·(a − tanh(M))² (NAF form), for SAC and TD3
    from stable_baselines3.common.policies import ContinuousCritic
    from stable_baselines3.common.torch_layers import create_mlp
    from torch import nn
    from torch.nn import functional as F

    class QuadraticCritic(ContinuousCritic):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.n_act = int(np.prod(kwargs["action_space"].shape))
            self.q_networks = []
            for idx in range(self.n_critics):  # replaces the parent's qf{idx} modules
                net = nn.Sequential(
                    *create_mlp(kwargs["features_dim"], 1 + 2 * self.n_act, kwargs["net_arch"])
                )
                self.add_module(f"qf{idx}", net)
                self.q_networks.append(net)

            def q(net, f, a):
                out = net(f)
                v, p, m = out[:, :1], out[:, 1 : 1 + self.n_act], out[:, 1 + self.n_act :]
                return v - 0.5 * (F.softplus(p) * (a - torch.tanh(m)) ** 2).sum(1, keepdim=True)

            self._q = q

        def forward(self, obs, actions):
            with torch.set_grad_enabled(not self.share_features_extractor):
                f = self.extract_features(obs, self.features_extractor)
            return tuple(self._q(net, f, actions) for net in self.q_networks)

        def q1_forward(self, obs, actions):
            with torch.no_grad():
                f = self.extract_features(obs, self.features_extractor)
            return self._q(self.q_networks[0], f, actions)

    ctor_kw["policy"] = policy_with_critic(QuadraticCritic)
if sac_penalty is not None:  # SAC's actor maximises Q − λ·mean|Q|·|a|² (TD3's penalty)
    from stable_baselines3.common.policies import ContinuousCritic

    class PenalisedActorCritic(ContinuousCritic):
        """The critics' outputs, only where the actions carry the actor's gradient (SAC's
        actor loss), lose ``λ·mean|Q|·|a|²``: TD3's penalised objective in Q's own units, so
        that SAC's entropy term keeps its weight. The critics' training is unchanged."""

        def __init__(self, *args, penalty=0.0, **kwargs):
            super().__init__(*args, **kwargs)
            self.penalty = penalty

        def forward(self, obs, actions):
            qs = super().forward(obs, actions)
            if not actions.requires_grad:
                return qs
            size = actions.pow(2).sum(1, keepdim=True)
            return tuple(q - self.penalty * q.abs().mean().detach() * size for q in qs)

    ctor_kw["policy"] = policy_with_critic(PenalisedActorCritic, penalty=sac_penalty)
if awr_beta is not None:  # SAC with an advantage-weighted actor update
    from stable_baselines3 import SAC
    from stable_baselines3.common.utils import polyak_update
    from torch.nn import functional as F

    class AdvantageWeightedSAC(SAC):
        def train(self, gradient_steps, batch_size=64):
            for data, _, log_prob, ent_coef in sac_batches(self, gradient_steps, batch_size):
                obs = data.observations
                with torch.no_grad():  # A = Q(s, a_buffer) - E_pi Q(s, a')
                    rep = obs.repeat(4, 1)
                    a4, _ = self.actor.action_log_prob(rep)
                    v = min_q(self.critic, rep, a4).reshape(4, -1).mean(0)
                    adv = min_q(self.critic, obs, data.actions).flatten() - v
                    w = torch.softmax(adv / (awr_beta * adv.std() + 1e-8), 0) * len(adv)
                    w = w.clamp(max=20.0).reshape(-1, 1)
                mean, log_std, _ = self.actor.get_action_dist_params(obs)
                dist = self.actor.action_dist.proba_distribution(mean, log_std)
                logp_buf = dist.log_prob(data.actions.clamp(-1 + 1e-6, 1 - 1e-6)).reshape(-1, 1)
                actor_loss = -(w * logp_buf).mean() + (ent_coef * log_prob).mean()
                self.actor.optimizer.zero_grad()
                actor_loss.backward()
                self.actor.optimizer.step()
                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
            self._n_updates += gradient_steps

    M.ALGOS["sac"] = AdvantageWeightedSAC
if model_actor is not None and cfg.sliding_weight > 0:
    raise SystemExit('model_actor writes the sliding term itself: add "sliding_weight": 0')
if model_actor is not None:  # SAC whose actor's gradient goes through a learned one-step model
    from stable_baselines3 import SAC
    from stable_baselines3.common.utils import polyak_update
    from torch import nn
    from torch.nn import functional as F

    mopt = {"hidden": 128, "lr": 1e-3, "mix": 0.0, "svg": 1.0, "sigma": None, **model_actor}
    from training.sliding_actor import denormalized, sliding_columns, sliding_sq

    m_cols = sliding_columns(venv.venv.observation_layout)  # under VecNormalize

    class ModelSAC(SAC):
        """SVG(1) (Heess et al. 2015) on SAC's critic: a network learns the one-step model
        (o, a) -> (o' - o, r) on the replay batches (normalised observations), and the actor
        maximises r̂(o, a) + γ·[min Q(ô', a') − α·log π(a'|ô')], ô' = o + Δ̂(o, a), a' ~ π(ô'),
        with its gradient through the model: the action's worth is read from the critic's
        slope in the *state* (large: the error's cost) times the model's slope in the action
        (well resolved: a deterministic plant), not from the critic's slope in the action.
        ``mix`` adds that much of SAC's own actor loss. The critic's update is SAC's."""

        def _setup_model(self):
            super()._setup_model()
            n_obs = self.observation_space.shape[0]
            n_act = self.action_space.shape[0]
            h = int(mopt["hidden"])
            self.dyn = nn.Sequential(nn.Linear(n_obs + n_act, h), nn.ReLU(), nn.Linear(h, h),
                                     nn.ReLU(), nn.Linear(h, n_obs + 1))  # fmt: skip
            self.dyn_opt = torch.optim.Adam(self.dyn.parameters(), lr=float(mopt["lr"]))

        def predict_next(self, obs, a):
            out = self.dyn(torch.cat([obs, a], 1))
            return obs + out[:, :-1], out[:, -1:]

        def train(self, gradient_steps, batch_size=64):
            for data, actions_pi, log_prob, ent_coef in sac_batches(
                self, gradient_steps, batch_size
            ):
                obs = data.observations
                # the model, on transitions that did not end (a terminal obs is a reset's)
                keep = data.dones.flatten() < 0.5
                pn, pr = self.predict_next(obs[keep], data.actions[keep])
                dyn_loss = F.mse_loss(pn, data.next_observations[keep]) + F.mse_loss(
                    pr, data.rewards[keep]
                )
                self.dyn_opt.zero_grad()
                dyn_loss.backward()
                self.dyn_opt.step()
                for prm in self.dyn.parameters():
                    prm.requires_grad_(False)
                nxt, r_hat = self.predict_next(obs, actions_pi)
                actor_loss = 0.0
                if mopt["svg"]:
                    a2, lp2 = self.actor.action_log_prob(nxt)
                    v2 = min_q(self.critic, nxt, a2) - ent_coef * lp2.reshape(-1, 1)
                    actor_loss = (
                        float(mopt["svg"]) * (ent_coef * log_prob - r_hat - self.gamma * v2).mean()
                    )
                if mopt["sigma"] is not None:  # w·σ̂'² of the predicted next observation
                    w_sig, lam_sig = mopt["sigma"]
                    raw = denormalized(nxt, self._vec_normalize_env)
                    cap2 = (lam_sig * TRAIN_SC.reward.error_cap) ** 2  # as training.sliding_actor
                    actor_loss = actor_loss + w_sig * sliding_sq(raw, m_cols, lam_sig, cap2).mean()
                if mopt["mix"]:
                    actor_loss = (
                        actor_loss
                        + float(mopt["mix"])
                        * (ent_coef * log_prob - min_q(self.critic, obs, actions_pi)).mean()
                    )
                self.actor.optimizer.zero_grad()
                actor_loss.backward()
                self.actor.optimizer.step()
                for prm in self.dyn.parameters():
                    prm.requires_grad_(True)
                self.critic.optimizer.zero_grad()  # the actor's loss reached the critic
                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
            self._n_updates += gradient_steps
            self.last_dyn_loss = float(dyn_loss.detach())

    M.ALGOS["sac"] = ModelSAC
if peng is not None:  # SAC's critic target: Peng's Q(λ) return over H stored decisions
    from stable_baselines3 import SAC
    from stable_baselines3.common.buffers import ReplayBuffer
    from stable_baselines3.common.type_aliases import ReplayBufferSamples

    lam, horizon = float(peng[0]), int(peng[1])

    class PengBuffer(ReplayBuffer):
        """While ``active`` (SAC's own updates), a sample's reward is the λ-return
        ``G_k = r_k + γ(1 − term_k)·[(1 − λc_k)·V(s'_k) + λc_k·G_{k+1}]`` over the H stored
        decisions of the same slot from the sampled one on (c_k = 0 where an episode ends, a
        truncation bootstraps with V), V(s') = min Q_target(s', a') − α·log π(a'|s'), a' ~ π,
        and its ``dones`` are 1, so SAC's target r + (1 − d)·γ·V′ is that return (Kozuno et al.
        2021, Peng's Q(λ) without corrections)."""

        active, model = False, None

        def sample(self, batch_size, env=None):
            if not self.active or (not self.full and self.pos <= horizon):
                return super().sample(batch_size, env=env)
            if self.full:
                starts = (
                    self.pos + np.random.randint(0, self.buffer_size - horizon, batch_size)
                ) % self.buffer_size
            else:
                starts = np.random.randint(0, self.pos - horizon, batch_size)
            slot = np.random.randint(0, self.n_envs, batch_size)
            idx = (starts[:, None] + np.arange(horizon)) % self.buffer_size
            sl = slot[:, None]
            r = self._normalize_reward(self.rewards[idx, sl], env).astype(np.float32)
            end = self.dones[idx, sl].astype(np.float32)
            term = end * (1 - self.timeouts[idx, sl])
            nobs = self._normalize_obs(self.next_observations[idx, sl, :], env)
            m = self.model
            with torch.no_grad():
                flat = self.to_torch(nobs.reshape(batch_size * horizon, -1))
                a2, lp = m.actor.action_log_prob(flat)
                q = min_q(m.critic_target, flat, a2).reshape(-1)
                alpha = torch.exp(m.log_ent_coef) if m.ent_coef_optimizer else m.ent_coef_tensor
                v = (q - alpha * lp.reshape(-1)).reshape(batch_size, horizon).cpu().numpy()
            g = r[:, -1] + m.gamma * (1 - term[:, -1]) * v[:, -1]
            for k in range(horizon - 2, -1, -1):
                c = lam * (1 - end[:, k])
                g = r[:, k] + m.gamma * (1 - term[:, k]) * ((1 - c) * v[:, k] + c * g)
            data = (
                self._normalize_obs(self.observations[starts, slot, :], env),
                self.actions[starts, slot, :],
                nobs[:, 0, :],
                np.ones((batch_size, 1), np.float32),
                g.reshape(-1, 1).astype(np.float32),
            )
            return ReplayBufferSamples(*tuple(map(self.to_torch, data)))

    class PengSAC(SAC):
        def train(self, gradient_steps, batch_size=64):
            self.replay_buffer.model, self.replay_buffer.active = self, True
            try:
                super().train(gradient_steps, batch_size)
            finally:
                self.replay_buffer.active = False

    ctor_kw["replay_buffer_class"] = PengBuffer
    M.ALGOS["sac"] = PengSAC
if ctor_kw or policy_kw:
    cls = M.ALGOS[cfg.algo]

    def with_extras(*args, **kwargs):
        kwargs["policy_kwargs"] = {**kwargs.get("policy_kwargs", {}), **policy_kw}
        return cls(*args, **{**kwargs, **ctor_kw})

    M.ALGOS[cfg.algo] = with_extras
model = T.build_model(cfg, venv, None)
for k, v in model_kw.items():
    setattr(model, k, v)
print(type(model).__name__, "critic", type(getattr(model, "critic", None)).__name__, flush=True)
log_prob_of = getattr(getattr(model, "actor", None), "action_log_prob", None)
if hard_target:  # SAC computes the target's log π(a'|s') under no_grad only: zero it there

    def action_log_prob(obs):
        a, lp = log_prob_of(obs)
        return a, lp if torch.is_grad_enabled() else torch.zeros_like(lp)

    model.actor.action_log_prob = action_log_prob
log = []


class Probe(BaseCallback):
    def _on_training_start(self):
        self.t0 = time.perf_counter()
        self.next = 20_000

    def _on_step(self):
        if schedule is not None:  # TD3's λ moves linearly to λ_end between decisions t0 and t1
            end, t0, t1 = schedule
            frac = min(max((self.num_timesteps - t0) / (t1 - t0), 0.0), 1.0)
            self.model.critic.action_penalty = cfg.action_penalty + frac * (
                end - cfg.action_penalty
            )
        if self.num_timesteps >= self.next:
            self.next += 20_000
            m = self.model
            rec = {"t": self.num_timesteps, "wall": round(time.perf_counter() - self.t0, 1)}
            if schedule is not None:
                rec["lam"] = round(self.model.critic.action_penalty, 3)
            if m.replay_buffer.size() > 50 and m.__class__.__name__ != "CrossQ":
                b = m.replay_buffer.sample(2048, env=m._vec_normalize_env)
                with torch.no_grad():
                    a = (
                        m.actor(b.observations)
                        if m.__class__.__name__ == "TD3"
                        else m.actor(b.observations, deterministic=True)
                    )
                    qs = m.critic(b.observations, a)
                    q = (
                        qs.mean(dim=(1, 2))
                        if torch.is_tensor(qs)
                        else torch.cat(qs, 1).min(1).values
                    )
                rec.update(
                    Q=round(float(q.mean()), 2),
                    Qmin=round(float(q.min()), 1),
                    absa=round(float(a.abs().mean()), 3),
                    sat=round(float((a.abs() > 0.95).float().mean()), 3),
                    r=round(float(b.rewards.mean()), 4),
                )
                if log_prob_of is not None:  # the policy's entropy estimate
                    with torch.no_grad():
                        rec["entropy"] = round(float(-log_prob_of(b.observations)[1].mean()), 3)
                if hasattr(m, "last_dyn_loss"):
                    rec["dyn_loss"] = round(m.last_dyn_loss, 5)
                if getattr(m, "log_ent_coef", None) is not None:
                    rec["alpha"] = round(float(m.log_ent_coef.detach().exp()), 5)
                elif getattr(m, "ent_coef_tensor", None) is not None:  # a fixed coefficient
                    rec["alpha"] = round(float(m.ent_coef_tensor), 5)
            rec["obs_std"] = [round(float(v), 2) for v in np.sqrt(venv.obs_rms.var)]
            ev = T.evaluate(cfg, m, venv)
            rec.update(
                sse=round(ev["steady_state_error"], 3),
                ce=round(ev["control_effort"], 1),
                div=ev["diverged"],
            )
            print(json.dumps(rec), flush=True)
            log.append(rec)
        return time.perf_counter() - self.t0 < budget


t0 = time.perf_counter()
model.learn(cfg.timesteps, callback=Probe())
wall = time.perf_counter() - t0
ev = T.evaluate(cfg.updated(eval_seeds=10), model, venv)
out = {
    "name": name,
    "steps": int(model.num_timesteps),
    "wall": round(wall, 1),
    "sps": round(model.num_timesteps / wall),
    **{k: round(v, 3) for k, v in ev.items()},
}
print("FINAL", json.dumps(out), flush=True)
with open(sys.argv[2] if len(sys.argv) > 2 else "probes.jsonl", "a") as f:
    f.write(json.dumps({**out, "spec": sys.argv[1], "curve": log}) + "\n")
