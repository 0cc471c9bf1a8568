"""Learned policies as policies: :func:`load_policy` returns an object with the analytic
controllers' interface (``act``, ``act_batch``, ``predict``, ``reset``), so a trained run
sits in the same rollouts, tables and figures as ``adaptive-fuzzy``.

A run directory holds ``config.yaml`` (the exact :class:`~training.config.TrainConfig`),
``model.zip`` (SB3), ``normalize.npz`` (observation normalisation statistics) and
``meta.json`` (observation layout, package versions).
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from controllers.base import Policy
from training.config import ALGOS, TrainConfig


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
        self.name = name
        self._residual = None
        super().__init__(layout, scenario, 1)

    # ------------------------------------------------------------------ binding
    def bind(self, env: Any) -> LearnedPolicy:
        """Attach to an env / core of another scenario (same observation layout required)."""
        target = getattr(env, "unwrapped", env)
        layout = getattr(target, "observation_layout", None) or getattr(target, "layout", None)
        scenario = target.scenario
        if layout != self.trained_layout or scenario.n_agents != self.scenario.n_agents:
            raise ValueError(
                f"policy {self.name!r} was trained on observations {list(self.trained_layout)} "
                f"({self.scenario.n_agents} followers, obs size {self.obs_dim}); scenario "
                f"{scenario.name!r} has {list(layout)} ({scenario.n_agents} followers)"
            )
        n_envs = getattr(target, "n_envs", 1)
        Policy.__init__(self, layout, scenario, n_envs)
        if self.config.residual:
            import controllers

            self._residual = controllers.make(self.config.residual, target, n_envs=n_envs)
        return self

    def _resize(self, n_envs: int) -> None:
        super()._resize(n_envs)
        if getattr(self, "_residual", None) is not None and self._residual.n_envs != n_envs:
            self._residual._resize(n_envs)

    def _reset_state(self, mask: np.ndarray) -> None:
        if self._residual is not None:
            self._residual.reset(mask)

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
        a, _ = self.model.predict(self._normalise(flat), deterministic=True)
        a = np.clip(np.asarray(a, dtype=float).reshape(E, self.n_agents), -1.0, 1.0)
        if self._residual is not None:
            a = np.clip(self._residual.act_batch(obs) + self.config.residual_scale * a, -1.0, 1.0)
        self._fresh[:] = False
        return a

    @property
    def estimates(self) -> dict[str, np.ndarray]:
        return self._residual.estimates if self._residual is not None else {}


def load_policy(path: str | Path, scenario: Any = None, device: str = "cpu") -> LearnedPolicy:
    """Load a training run directory (or its ``model.zip``) as a policy.

    Raises ``FileNotFoundError`` for a missing run, ``ValueError`` for a corrupt or mismatched
    file (naming the file and what is wrong). ``scenario`` (default: the training scenario)
    binds the policy to another scenario with the same observation layout.
    """
    import mas_envs

    path = Path(path)
    run = path.parent if path.suffix == ".zip" else path
    model_file = path if path.suffix == ".zip" else run / "model.zip"
    for f in (model_file, run / "config.yaml", run / "meta.json"):
        if not f.exists():
            raise FileNotFoundError(
                f"{f} does not exist: {run} is not a complete mas-envs training run"
            )
    config = TrainConfig.from_yaml(run / "config.yaml")
    try:
        meta = json.loads((run / "meta.json").read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{run / 'meta.json'} is corrupt: {exc}") from exc
    if meta.get("format") != "mas-envs-run/1":
        raise ValueError(f"{run / 'meta.json'}: unknown run format {meta.get('format')!r}")
    layout = {k: slice(*v) for k, v in meta["observation_layout"].items()}
    if not zipfile.is_zipfile(model_file):
        raise ValueError(
            f"{model_file} is not a valid SB3 model (not a zip archive; corrupt or truncated?)"
        )
    algo = ALGOS[config.algo]
    try:
        model = algo.load(model_file, device=device)
    except Exception as exc:  # SB3 raises many types for a damaged archive
        raise ValueError(
            f"{model_file} could not be loaded as a {config.algo.upper()} model: {exc}"
        ) from exc
    expected = config.obs_size(meta["obs_dim"], meta["n_agents"])
    if model.observation_space.shape != (expected,):
        raise ValueError(
            f"{model_file}: model observation shape {model.observation_space.shape} does not match "
            f"the run's config ({expected},); the files come from different runs"
        )
    norm = None
    norm_file = run / "normalize.npz"
    if norm_file.exists():
        try:
            with np.load(norm_file) as z:
                norm = {k: z[k] for k in ("mean", "var", "epsilon", "clip_obs")}
        except Exception as exc:
            raise ValueError(f"{norm_file} is corrupt: {exc}") from exc
    train_scenario = mas_envs.make_scenario(config.scenario)
    pol = LearnedPolicy(
        model, config, norm, layout, train_scenario, name=f"{config.algo}:{run.name}"
    )
    core = mas_envs.BatchedCore(
        mas_envs.make_scenario(scenario) if scenario is not None else train_scenario, 1
    )
    return pol.bind(core)
