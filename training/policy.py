"""Learned policies as policies: :func:`load_policy` returns an object with the analytic
controllers' interface (``act``, ``act_batch``, ``predict``, ``reset``), so a trained run
sits in the same rollouts, tables and figures as ``adaptive-fuzzy``.

A run directory (:mod:`training.run_dir`, its format and checks in one place) holds ``config.yaml`` (the exact
:class:`~training.config.TrainConfig`), ``model.zip`` (SB3), ``normalize.npz`` (normalisation
statistics) and ``meta.json`` (observation layout, control step, decision interval, package
versions). Loading one never unpickles anything from it: the model is rebuilt from
``config.yaml`` and only its weights are read (``torch.load(weights_only=True)``).

A learned policy decides every ``decision_interval`` control steps, as in training:
:func:`training.evaluation.rollout.rollout` asks it only then and holds its action in between; with
``frame_stack`` > 1 it keeps the last observations it was given, exactly as SB3's
``VecFrameStack`` did in training (zeros before the episode's first one). A recurrent policy
(``recurrent-ppo``) carries its LSTM state from one decision to the next, per env and
follower, and starts each episode (``reset``, or a masked reset of some envs) from a zero
state, as ``RecurrentPPO`` did in training (its ``episode_start`` flags).
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from controllers.base import Policy
from mas_envs.presets import make_scenario
from training.config import RECURRENT, TrainConfig
from training.run_dir import load_run


class LearnedPolicy(Policy):
    """An SB3 model (+ normalisation, + residual controller) behind the Policy interface."""

    def __init__(
        self,
        model: Any,
        config: TrainConfig,
        norm: dict[str, np.ndarray] | None,
        layout: dict,
        scenario: Any,
        name: str,
    ):
        self.model = model
        self.config = config
        self.norm = norm
        self.trained_layout = layout
        self.trained_control_dt = float(scenario.control_dt)
        self.decision_interval = int(config.decision_interval)
        self.name = name
        self._residual = None
        super().__init__(layout, scenario, 1)

    # ------------------------------------------------------------------ binding
    def bind(self, env: Any) -> LearnedPolicy:
        """Attach to an env / core of another scenario (same observation layout required)."""
        target = getattr(env, "unwrapped", env)
        layout = getattr(target, "observation_layout", None) or getattr(target, "layout", None)
        scenario = target.scenario
        if not np.isclose(scenario.control_dt, self.trained_control_dt, rtol=1e-9, atol=0):
            raise ValueError(
                f"policy {self.name!r} was trained with control_dt = {self.trained_control_dt} s "
                f"(one decision every {self.decision_interval} steps); scenario "
                f"{scenario.name!r} has control_dt = {scenario.control_dt} s"
            )
        # one shared policy acts per follower on its own observation: any N whose layout is
        # the trained one (global mode, graph mode's local layout); central mode: the same N
        other_n = scenario.n_agents != self.scenario.n_agents and self.config.mode != "shared"
        if layout != self.trained_layout or other_n:
            raise ValueError(
                f"policy {self.name!r} was trained on observations {list(self.trained_layout)} "
                f"({self.scenario.n_agents} followers, obs size {self.obs_dim}); scenario "
                f"{scenario.name!r} has {list(layout)} ({scenario.n_agents} followers)"
            )
        n_envs = getattr(target, "n_envs", 1)
        Policy.__init__(self, layout, scenario, n_envs)
        if self.config.residual:
            from training.residual import ResidualPolicy

            self._residual = ResidualPolicy.from_config(self.config, target, n_envs=n_envs)
        return self

    def _alloc(self, n_envs: int) -> None:
        width = self.obs_dim * (1 if self.config.mode == "shared" else self.n_agents)
        rows = n_envs * (self.n_agents if self.config.mode == "shared" else 1)
        self._stack = np.zeros((rows, self.config.frame_stack * width), np.float32)
        self._lstm: Any = None  # RecurrentPPO's (hidden, cell) states; None = zeros

    def _resize(self, n_envs: int) -> None:
        super()._resize(n_envs)
        base = getattr(getattr(self, "_residual", None), "base", None)
        if base is not None and base.n_envs != n_envs:
            base._resize(n_envs)

    def _rows(self, per_env: np.ndarray) -> np.ndarray:
        """A per-env mask as a mask over the model's rows (one per follower in shared mode)."""
        return np.repeat(per_env, self.n_agents) if self.config.mode == "shared" else per_env

    def _reset_state(self, mask: np.ndarray) -> None:
        self._stack[self._rows(mask)] = 0.0
        if self._residual is not None:
            self._residual.reset(mask)

    def _stacked(self, flat: np.ndarray) -> np.ndarray:
        """The newest observation appended to the last ``frame_stack - 1`` (VecFrameStack)."""
        if self.config.frame_stack == 1:
            return flat
        width = flat.shape[1]
        self._stack[:, :-width] = self._stack[:, width:]
        self._stack[:, -width:] = flat
        return self._stack.copy()

    # ------------------------------------------------------------------ acting
    def _normalise(self, obs: np.ndarray) -> np.ndarray:
        if self.norm is None:
            return obs.astype(np.float32)
        n = self.norm
        z = (obs - n["mean"]) / np.sqrt(n["var"] + n["epsilon"])
        return np.clip(z, -n["clip_obs"], n["clip_obs"]).astype(np.float32)

    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32)
        if obs.ndim != 3 or obs.shape[1:] != (self.n_agents, self.obs_dim):
            raise ValueError(
                f"{self.name}: observations have shape {obs.shape}; expected (E, {self.n_agents}, {self.obs_dim})"
            )
        if obs.shape[0] != self.n_envs:
            self._resize(obs.shape[0])
        E = obs.shape[0]
        flat = (
            obs.reshape(E * self.n_agents, self.obs_dim)
            if self.config.mode == "shared"
            else obs.reshape(E, -1)
        )
        x = self._normalise(self._stacked(flat))
        if self.config.algo in RECURRENT:  # an env's first decision since its reset: zero state
            a, self._lstm = self.model.predict(
                x, state=self._lstm, episode_start=self._rows(self._fresh), deterministic=True
            )
        else:
            a, _ = self.model.predict(x, deterministic=True)
        a = np.clip(np.asarray(a, dtype=float).reshape(E, self.n_agents), -1.0, 1.0)
        if self._residual is not None:
            a = self._residual.compose(obs, a)
        self._fresh[:] = False
        return a

    @property
    def estimates(self) -> dict[str, np.ndarray]:
        return self._residual.base.estimates if self._residual is not None else {}


def load_policy(path: str | Path, scenario: Any = None, device: str = "cpu") -> Any:
    """Load a training run directory (or its ``model.zip``) as a policy: a
    :class:`LearnedPolicy`, or for a run of ``mas-envs attack`` an
    :class:`~training.attacker.AttackerPolicy` (``bind`` it to an adversary env).

    Raises ``FileNotFoundError`` for a missing run, ``ValueError`` for a corrupt or mismatched
    file (naming the file and what is wrong; :func:`training.run_dir.load_run` reads and checks
    the files). ``scenario`` (default: the training scenario) binds the policy to another
    scenario with the same observation layout.
    """
    path = Path(path)
    if path.is_dir() and not (path / "model.zip").exists():  # a TorchRL / BenchMARL actor?
        from training.torchrl_policy import is_actor_run, load_actor_policy

        if is_actor_run(path):
            return load_actor_policy(path)
    run = load_run(path, device=device)
    if run.config.attacker:  # an attacker of the adversary game (mas-envs attack)
        from training.attacker import AttackerPolicy

        return AttackerPolicy(run.model, run.config, run.norm, run.layout, run.meta["n_agents"],
                              name=f"attacker:{run.path.name}")  # fmt: skip
    pol = LearnedPolicy(run.model, run.config, run.norm, run.layout, run.scenario,
                        name=f"{run.config.algo}:{run.path.name}")  # fmt: skip
    target = make_scenario(scenario) if scenario is not None else run.scenario
    # bind to the scenario's metadata only: no simulator is built to read a layout
    return pol.bind(SimpleNamespace(observation_layout=target.observation_layout, scenario=target,
                                    n_envs=1))  # fmt: skip
