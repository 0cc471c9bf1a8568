"""A sliding-surface term in an off-policy actor's objective, through a learned one-step model:
the learners ``sac-sliding`` and ``td3-sliding`` (TrainConfig ``sliding_weight``;
docs/offpolicy.md, "The sliding term").

SAC's and TD3's actors follow their critic's slope in the action. At the states where they
track, one decision's action is worth 10⁻⁵–10⁻⁴ of return, and the critics do not resolve it
(they give the better action the wrong sign on 54–76 % of states): the policies learn 0.2–4 %
of PPO's feedback gain and leave a steady error of 0.3–0.7. This module gives the actor a
second, well-resolved term. Its loss becomes

    L_actor + w · mean(min(σ̂'², (λ·e_cap)²)),
    σ̂' = (x̄̂₂' − ŷ̇_r') + λ·ê'  of  ô' = o + Δ_θ(o, π(o)),

where σ is the measured sliding variable (:func:`sigma_of`: the follower's
measured error ē and its derivative x̄₂ − ẏ_r, so σ → 0 means ė = −λ·e) and Δ_θ is a small
network that learns the next observation from the replay batches (normalised observations,
transitions that did not end). The cap is where σ's error part alone reaches the reward's
error cap e_cap. A cap at e_cap itself left no gradient for |e| > e_cap/λ: runs with λ ≥ 8 then
left the reference in their first 25 k decisions, and with λ ≥ 10 now and then later.

Why it works: one action moves x̄₂ by order T·u, and the plant is deterministic given its
hidden faults, so the model's slope in the action is well resolved, and the gradient of σ̂'²
tells the actor which way reduces the next decision's sliding variable. This changes the
actor's objective (a sliding-mode regulariser, as TD3's action penalty is an effort
regulariser), so the learner has its own name; the critic and its training are the
algorithm's own. With w = 3 and λ = 12 (the defaults of ``sac-sliding`` and ``td3-sliding``)
five seeds reach SSE 0.076 and 0.092 on ``paper-fault-attack``, against 0.51 and 0.70 for
``sac`` and ``td3``. The term alone, with no critic in the
actor's loss, tracks as well (0.075): what learns is the one-step model and the policy fitted
through it.

Mechanics: :func:`with_sliding_actor` subclasses an SB3 off-policy algorithm. During ``train``
it wraps the replay buffer's ``sample`` (each sampled batch trains the model once and is kept)
and the actor optimiser's ``step`` (before the algorithm's own step, the term's gradient on the
same batch's observations is added to the actor's gradients: the joint loss, whatever the
algorithm's actor loss is and whenever it updates the actor). The model is not part of the
saved policy; a resumed run learns it again from its first batches.
"""

from __future__ import annotations

from contextlib import contextmanager
from typing import Any

import torch
from torch import nn
from torch.nn import functional as F


def sliding_columns(layout: dict) -> tuple[int, int, int]:
    """The observation columns of x̄₂, ẏ_r and ē (the measured error) in ``layout``."""
    xs = layout["x_measured"]
    if xs.stop - xs.start < 2:
        raise ValueError("the sliding term needs the measured ẋ₁ = x₂ (a plant of order m ≥ 2)")
    return xs.start + 1, layout["ref"].start + 1, layout["error_measured"].start


def sigma_of(o, cols: tuple[int, int, int], rate: float):
    """``σ = (x̄₂ − ẏ_r) + λ·ē`` of every row of ``o`` ``(rows, D)``, a numpy array or a torch
    tensor (the one formula of the measured sliding variable; ``cols`` from
    :func:`sliding_columns`)."""
    x2, ref1, err = cols
    return o[:, x2] - o[:, ref1] + rate * o[:, err]


#: hidden units of the one-step model (two layers) and its learning rate
MODEL_HIDDEN = 128
MODEL_LR = 1e-3


class StepModel(nn.Module):
    """``(o, a) -> o'``: the next normalised observation, as ``o + Δ_θ(o, a)``."""

    def __init__(self, n_obs: int, n_act: int, hidden: int = MODEL_HIDDEN):
        super().__init__()
        self.net = nn.Sequential(
            nn.Linear(n_obs + n_act, hidden), nn.ReLU(),
            nn.Linear(hidden, hidden), nn.ReLU(),
            nn.Linear(hidden, n_obs),
        )  # fmt: skip

    def forward(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        return obs + self.net(torch.cat([obs, actions], dim=1))


def sliding_sq(raw: torch.Tensor, cols: tuple[int, int, int], rate: float, cap2: float):
    """``min(σ², cap2)`` of every row of the (unnormalised) observations ``raw``, σ from
    :func:`sigma_of` with ``cols`` (x̄₂, ẏ_r, ē)."""
    return (sigma_of(raw, cols, rate) ** 2).clamp(max=cap2)


def denormalized(obs: torch.Tensor, env: Any) -> torch.Tensor:
    """Normalised observations back in the env's units, with the statistics of ``env`` (a
    VecNormalize, or None: ``obs`` as they are)."""
    if env is None or not env.norm_obs:
        return obs
    rms = env.obs_rms
    std = torch.as_tensor((rms.var + env.epsilon) ** 0.5, dtype=obs.dtype)
    mean = torch.as_tensor(rms.mean, dtype=obs.dtype)
    return obs * std.to(obs.device) + mean.to(obs.device)


def with_sliding_actor(algo: type) -> type:
    """``algo`` (SAC, TD3, TQC, CrossQ) whose actor's loss gains the sliding term; the
    subclass takes ``sliding_weight`` w > 0, ``sliding_rate`` λ (1/s), ``sliding_columns``
    (x̄₂, ẏ_r, ē in one observation row) and ``sliding_cap`` e_cap besides ``algo``'s own
    arguments."""

    class SlidingActor(algo):
        def __init__(self, *args: Any, sliding_weight: float, sliding_rate: float,
                     sliding_columns: tuple[int, int, int], sliding_cap: float,
                     **kwargs: Any):  # fmt: skip
            self.sliding_weight = float(sliding_weight)
            self.sliding_rate = float(sliding_rate)
            self.sliding_columns = tuple(int(c) for c in sliding_columns)
            self.sliding_cap2 = (self.sliding_rate * float(sliding_cap)) ** 2  # σ's scale: λ·e
            super().__init__(*args, **kwargs)

        def _setup_model(self) -> None:
            super()._setup_model()
            n_obs = self.observation_space.shape[0]
            self.step_model = StepModel(n_obs, self.action_space.shape[0]).to(self.device)
            self.step_model_optimizer = torch.optim.Adam(self.step_model.parameters(), lr=MODEL_LR)
            self.step_model_loss = float("nan")

        def _excluded_save_params(self) -> list[str]:
            # not pickled into the archive's data: a resumed run learns the model again
            return [*super()._excluded_save_params(), "step_model", "step_model_optimizer"]

        def _policy_actions(self, obs: torch.Tensor) -> torch.Tensor:
            """The actor's (reparameterised) action: a sample for SAC-like actors, μ(o) for
            TD3's deterministic one."""
            sample = getattr(self.actor, "action_log_prob", None)
            return sample(obs)[0] if sample is not None else self.actor(obs)

        def sliding_loss(self, obs: torch.Tensor) -> torch.Tensor:
            """``w · mean(min(σ̂'², (λ·e_cap)²))`` at the predicted next observations (gradient to
            the actor only: the model's weights are held)."""
            for p in self.step_model.parameters():
                p.requires_grad_(False)
            try:
                nxt = self.step_model(obs, self._policy_actions(obs))
                raw = denormalized(nxt, self._vec_normalize_env)
                sq = sliding_sq(raw, self.sliding_columns, self.sliding_rate, self.sliding_cap2)
                return self.sliding_weight * sq.mean()
            finally:
                for p in self.step_model.parameters():
                    p.requires_grad_(True)

        def _fit_model(self, data: Any) -> None:
            keep = data.dones.flatten() < 0.5  # an ended transition's next obs is not o'
            if not bool(keep.any()):
                return
            pred = self.step_model(data.observations[keep], data.actions[keep])
            loss = F.mse_loss(pred, data.next_observations[keep])
            self.step_model_optimizer.zero_grad()
            loss.backward()
            self.step_model_optimizer.step()
            self.step_model_loss = float(loss.detach())

        @contextmanager
        def _sliding_hooks(self):
            buffer, opt = self.replay_buffer, self.actor.optimizer
            sample, step = buffer.sample, opt.step
            own = {k: vars(o)[k] for o, k in ((buffer, "sample"), (opt, "step")) if k in vars(o)}
            batch: dict[str, torch.Tensor] = {}

            def sample_and_fit(*args: Any, **kwargs: Any):
                data = sample(*args, **kwargs)
                self._fit_model(data)
                batch["obs"] = data.observations
                return data

            def step_with_term(*args: Any, **kwargs: Any):
                if "obs" in batch:  # add the term's gradient to the algorithm's own
                    self.sliding_loss(batch["obs"]).backward()
                return step(*args, **kwargs)

            buffer.sample, opt.step = sample_and_fit, step_with_term
            try:
                yield
            finally:  # the methods as they were (the class's own, unless set on the instance)
                for obj, key in ((buffer, "sample"), (opt, "step")):
                    if key in own:
                        setattr(obj, key, own[key])
                    else:
                        delattr(obj, key)

        def train(self, gradient_steps: int, batch_size: int = 64) -> None:
            with self._sliding_hooks():
                super().train(gradient_steps, batch_size)
            self.logger.record("train/step_model_loss", self.step_model_loss)

    SlidingActor.__name__ = SlidingActor.__qualname__ = f"Sliding{algo.__name__}"
    return SlidingActor
