"""A native TorchRL ``EnvBase`` over the batched core (``mas_envs.torchrl_env``).

``E`` envs of ``N`` followers in one :class:`~mas_envs.batched.BatchedCore`, batch size
``(E,)``, one agent group ``"followers"`` (TorchRL's multi-agent layout, as its VMAS env):

* ``("followers", "observation")`` ``(E, N, D)`` float32 — each follower's own observation
  (layout ``env.observation_layout``, the same as the PettingZoo / Gymnasium views);
* ``("followers", "action")`` ``(E, N, 1)`` in ``[-s, s]`` (``s = action_limit``, default 1;
  ``u_i = a_i·u_max``, finite out-of-range values clipped, NaN/inf raise);
* ``("followers", "reward")`` ``(E, N, 1)`` — the per-follower rewards (summed over the
  ``decision_interval`` control steps of one step);
* ``"done"`` / ``"terminated"`` / ``"truncated"`` ``(E, 1)`` per env (terminated on
  divergence, truncated at ``duration``);
* ``"state"`` ``(E, N·m + m + 2)`` float32 — the true global state for centralised critics:
  ``[x_11..x_Nm, t, y_r, ẏ_r, …, y_r^(m)]`` (``ParallelEnv.state()``'s layout).

Seeding: ``env.set_seed(s)`` makes the next full reset seed env ``e`` with ``s + e`` (the core's
convention, so env 0 matches a single env reset with ``s``). Auto-reset: TorchRL resets the
envs that ended through ``reset`` with a ``"_reset"`` mask (``rollout``, collectors,
``step_and_maybe_reset``); only those envs restart, each continuing its own generator.

TorchRL and tensordict come from the ``clients`` extra; ``import mas_envs`` does not import
this module (``mas_envs.torchrl_env`` imports it on first call).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from mas_envs.batched import BatchedCore
from mas_envs.config.validation import check_action_limit, check_decision_interval
from mas_envs.envs.actions import validate_action_array
from mas_envs.presets import make_scenario
from mas_envs.scenario import Scenario

GROUP = "followers"


class LeaderFollowerTorchRLEnv(EnvBase):
    """``n_envs`` leader-follower envs as one batched TorchRL env (module docstring)."""

    batch_locked = True

    def __init__(
        self,
        scenario: str | Scenario = "paper-fault-attack",
        n_envs: int = 1,
        decision_interval: int = 1,
        action_limit: float = 1.0,
        device: Any = "cpu",
        seed: int | None = None,
        **overrides: Any,
    ):
        self.decision_interval = check_decision_interval(decision_interval)
        self.action_limit = check_action_limit(action_limit)
        self.scenario = sc = make_scenario(scenario, **overrides)
        self.core = BatchedCore(sc, n_envs)
        self.n_envs = E = self.core.n_envs
        super().__init__(device=device, batch_size=torch.Size([E]), allow_done_after_reset=False)
        N, D, m = sc.n_agents, self.core.obs_dim, sc.order
        self.n_agents = N
        self.observation_layout = dict(self.core.layout)
        self.agent_names = list(sc.agents)
        self.group_map = {GROUP: list(sc.agents)}
        self.state_dim = N * m + m + 2
        dev = self.device
        self.observation_spec = Composite(
            {
                GROUP: Composite(
                    observation=Unbounded((E, N, D), dtype=torch.float32, device=dev),
                    shape=(E, N),
                    device=dev,
                ),
                "state": Unbounded((E, self.state_dim), dtype=torch.float32, device=dev),
            },
            shape=(E,),
            device=dev,
        )
        lim = self.action_limit
        self.action_spec = Composite(
            {
                GROUP: Composite(
                    action=Bounded(-lim, lim, (E, N, 1), dtype=torch.float32, device=dev),
                    shape=(E, N),
                    device=dev,
                )
            },
            shape=(E,),
            device=dev,
        )
        self.reward_spec = Composite(
            {
                GROUP: Composite(
                    reward=Unbounded((E, N, 1), dtype=torch.float32, device=dev),
                    shape=(E, N),
                    device=dev,
                )
            },
            shape=(E,),
            device=dev,
        )
        flag = Categorical(2, (E, 1), dtype=torch.bool, device=dev)
        self.done_spec = Composite(
            done=flag.clone(),
            terminated=flag.clone(),
            truncated=flag.clone(),
            shape=(E,),
            device=dev,
        )
        self._seed: int | None = seed

    # ------------------------------------------------------------------ helpers
    def _tensor(self, a: np.ndarray, dtype=torch.float32) -> torch.Tensor:
        t = torch.from_numpy(np.ascontiguousarray(a)).to(dtype)
        return t if self.device is None or self.device.type == "cpu" else t.to(self.device)

    def _state(self) -> np.ndarray:
        core = self.core
        return np.concatenate(
            [core.x.reshape(self.n_envs, -1), core.time[:, None], core.reference()], axis=1
        )

    def _out(self, obs, reward=None, terminated=None, truncated=None) -> TensorDict:
        E = self.n_envs
        group = {"observation": self._tensor(obs)}
        if reward is not None:
            group["reward"] = self._tensor(reward[..., None])
        if terminated is None:
            terminated = truncated = np.zeros(E, bool)
        term = self._tensor(terminated[:, None], torch.bool)
        trunc = self._tensor(truncated[:, None], torch.bool)
        return TensorDict(
            {
                GROUP: TensorDict(group, batch_size=(E, self.n_agents)),
                "state": self._tensor(self._state()),
                "done": term | trunc,
                "terminated": term,
                "truncated": trunc,
            },
            batch_size=(E,),
            device=self.device,
        )

    # ------------------------------------------------------------------ EnvBase
    def _set_seed(self, seed: int | None) -> None:
        self._seed = None if seed is None else int(seed)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDict:
        mask = None
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(self.n_envs).cpu().numpy()
            if mask.all():
                mask = None
        if mask is None:
            seeds, self._seed = self._seed, None
            obs = self.core.reset(seeds=seeds)
        else:
            obs = self.core.reset(mask=mask)
        return self._out(obs)

    def _step(self, tensordict: TensorDictBase) -> TensorDict:
        a = tensordict.get((GROUP, "action")).detach().cpu().numpy()
        a = validate_action_array(a, (self.n_envs, self.n_agents, 1), "actions", self.action_limit)
        u = a[..., 0] * self.scenario.u_max
        res = self.core.step_held(u, self.decision_interval)
        return self._out(res.obs, res.reward, res.terminated, res.truncated)


def torchrl_env(
    scenario: str | Scenario = "paper-fault-attack",
    n_envs: int = 1,
    decision_interval: int = 1,
    device: Any = "cpu",
    **kwargs: Any,
) -> LeaderFollowerTorchRLEnv:
    """The TorchRL env over the batched core (see :class:`LeaderFollowerTorchRLEnv`)."""
    return LeaderFollowerTorchRLEnv(
        scenario, n_envs=n_envs, decision_interval=decision_interval, device=device, **kwargs
    )
