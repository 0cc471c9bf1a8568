"""Learned policies as policies: :func:`load_policy` returns an object with the analytic
controllers' interface (``act``, ``act_batch``, ``predict``, ``reset``), so a trained run
sits in the same rollouts, tables and figures as ``adaptive-fuzzy``.

A run directory (:mod:`training.run_dir`) holds ``config.yaml`` (the exact
:class:`~training.config.TrainConfig`), ``model.zip`` (SB3), ``normalize.npz`` (normalisation
statistics) and ``meta.json`` (observation layout, control step, decision interval, package
versions). Loading one never unpickles anything from it: the model is rebuilt from
``config.yaml`` and only its weights are read (``torch.load(weights_only=True)``).

A learned policy decides every ``decision_interval`` control steps, as in training:
:func:`evaluation.rollout.rollout` asks it only then and holds its action in between; with
``frame_stack`` > 1 it keeps the last observations it was given, exactly as SB3's
``VecFrameStack`` did in training (zeros before the episode's first one).
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from controllers.base import Policy, PolicyOutputError
from training.config import TrainConfig
from training.run_dir import (
    check_archive,
    load_model,
    observation_normalizer,
    read_meta,
    spaces_env,
)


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
        if layout != self.trained_layout or scenario.n_agents != self.scenario.n_agents:
            raise ValueError(
                f"policy {self.name!r} was trained on observations {list(self.trained_layout)} "
                f"({self.scenario.n_agents} followers, obs size {self.obs_dim}); scenario "
                f"{scenario.name!r} has {list(layout)} ({scenario.n_agents} followers)"
            )
        n_envs = getattr(target, "n_envs", 1)
        Policy.__init__(self, layout, scenario, n_envs)
        if self.config.residual:
            from training.residual import ResidualPolicy

            self._residual = ResidualPolicy.make(
                self.config.residual, target, self.config.residual_scale, n_envs=n_envs,
                decision_interval=self.decision_interval,
            )  # fmt: skip
        return self

    def _alloc(self, n_envs: int) -> None:
        width = self.obs_dim * (1 if self.config.mode == "shared" else self.n_agents)
        rows = n_envs * (self.n_agents if self.config.mode == "shared" else 1)
        self._stack = np.zeros((rows, self.config.frame_stack * width), np.float32)

    def _resize(self, n_envs: int) -> None:
        super()._resize(n_envs)
        base = getattr(getattr(self, "_residual", None), "base", None)
        if base is not None and base.n_envs != n_envs:
            base._resize(n_envs)

    def _reset_state(self, mask: np.ndarray) -> None:
        rows = np.repeat(mask, self.n_agents) if self.config.mode == "shared" else mask
        self._stack[rows] = 0.0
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
        a, _ = self.model.predict(self._normalise(self._stacked(flat)), deterministic=True)
        a = np.clip(np.asarray(a, dtype=float).reshape(E, self.n_agents), -1.0, 1.0)
        if self._residual is not None:
            a = self._residual.compose(obs, a)
        self._fresh[:] = False
        return a

    @property
    def estimates(self) -> dict[str, np.ndarray]:
        return self._residual.base.estimates if self._residual is not None else {}


def load_policy(path: str | Path, scenario: Any = None, device: str = "cpu") -> LearnedPolicy:
    """Load a training run directory (or its ``model.zip``) as a policy.

    Raises ``FileNotFoundError`` for a missing run, ``ValueError`` for a corrupt or mismatched
    file (naming the file and what is wrong). ``scenario`` (default: the training scenario)
    binds the policy to another scenario with the same observation layout.
    """
    import mas_envs

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"policy {path} does not exist")
    run = path if path.is_dir() else path.parent
    model_file = run / "model.zip" if path.is_dir() else path
    if path.is_dir() and not model_file.exists():
        raise FileNotFoundError(
            f"{run} holds no model.zip: not a mas-envs training run (or one that never saved; "
            "an interrupted or killed run can be continued with `mas-envs train --resume`)"
        )
    check_archive(model_file)
    for f in (run / "config.yaml", run / "meta.json"):
        if not f.exists():
            raise FileNotFoundError(
                f"{model_file} is an SB3 model, but {f.name} is missing beside it: mas-envs needs "
                f"the whole run directory that `mas-envs train` wrote ({run})"
            )
    try:
        config = TrainConfig.from_run(run / "config.yaml")
    except (ValueError, TypeError) as exc:
        raise ValueError(f"{run / 'config.yaml'}: {exc}") from exc
    meta = read_meta(run)
    if meta.get("decision_interval") != config.decision_interval:
        raise ValueError(
            f"{run}: meta.json says decision_interval {meta.get('decision_interval')!r} but "
            f"config.yaml says {config.decision_interval}; the files come from different runs"
        )
    layout = {k: slice(*v) for k, v in meta["observation_layout"].items()}
    # the spaces the model was trained on, rebuilt from the run's own config (never unpickled)
    spaces = spaces_env(config, meta["obs_dim"], meta["n_agents"])
    model = load_model(model_file, config, spaces, device=device)
    expected = config.obs_size(meta["obs_dim"], meta["n_agents"])
    if model.observation_space.shape != (expected,):
        raise ValueError(
            f"{model_file}: model observation shape {model.observation_space.shape} does not match "
            f"the run's config ({expected},); the files come from different runs"
        )
    norm = observation_normalizer(run / "normalize.npz")
    train_scenario = mas_envs.make_scenario(config.scenario)
    pol = LearnedPolicy(
        model, config, norm, layout, train_scenario, name=f"{config.algo}:{run.name}"
    )
    if not np.isclose(train_scenario.control_dt, meta.get("control_dt", np.nan), rtol=1e-9):
        raise ValueError(
            f"{run / 'meta.json'}: control_dt {meta.get('control_dt')!r} differs from its training "
            f"scenario's ({train_scenario.control_dt}); the files come from different runs"
        )
    target = mas_envs.make_scenario(scenario) if scenario is not None else train_scenario
    # bind to the scenario's metadata only: no simulator is built to read a layout
    return pol.bind(SimpleNamespace(observation_layout=target.observation_layout, scenario=target,
                                    n_envs=1))  # fmt: skip


class CallablePolicy(Policy):
    """Any Python callable as a policy, on the same metrics as the analytic controllers.

    ``fn(obs) -> actions`` with ``obs`` ``(E, N, D)`` float32 (every env, every follower;
    layout ``env.observation_layout``) and actions ``(E, N)`` normalised to [-1, 1]. A callable
    with ``per_agent = True`` is called per follower instead: ``fn(obs_i (E, D)) -> (E,)``.
    Optional attributes: ``reset(mask)`` (called with the envs whose episode starts),
    ``decision_interval`` (control steps per decision, default 1). On the command line:
    ``mas-envs compare --policy package.module:function``. A wrong shape, NaN/inf or an
    action outside [-1, 1] raises ``ValueError`` naming the follower, env and step.
    """

    def __init__(self, fn: Any, name: str, scenario: Any = None):
        self.fn = fn
        self.name = name
        self.decision_interval = int(getattr(fn, "decision_interval", 1))
        self._calls = 0
        if scenario is not None:
            super().__init__(scenario.observation_layout, scenario, 1)

    def bind(self, env: Any) -> CallablePolicy:
        target = getattr(env, "unwrapped", env)
        layout = getattr(target, "observation_layout", None) or getattr(target, "layout", None)
        Policy.__init__(self, layout, target.scenario, getattr(target, "n_envs", 1))
        return self

    def _reset_state(self, mask: np.ndarray) -> None:
        self._calls = 0 if mask.all() else self._calls
        if hasattr(self.fn, "reset"):
            self.fn.reset(mask)

    def _act(self, obs: np.ndarray) -> np.ndarray:
        E, N = obs.shape[:2]
        obs32 = np.asarray(obs, np.float32)
        if getattr(self.fn, "per_agent", False):
            cols = [np.asarray(self.fn(obs32[:, i]), float).reshape(-1) for i in range(N)]
            if any(c.shape != (E,) for c in cols):
                bad = next(i for i, c in enumerate(cols) if c.shape != (E,))
                raise PolicyOutputError(
                    f"policy {self.name} returned shape {cols[bad].shape} for follower_{bad + 1} "
                    f"at step {self._calls}; expected ({E},)"
                )
            a = np.stack(cols, axis=1)
        else:
            a = np.asarray(self.fn(obs32), float)
            if a.shape != (E, N):
                raise PolicyOutputError(
                    f"policy {self.name} returned shape {a.shape} at step {self._calls}; "
                    f"expected (E, N) = ({E}, {N})"
                )
        bad = ~np.isfinite(a) | (np.abs(a) > 1.0)
        if bad.any():
            e, i = map(int, np.argwhere(bad)[0])
            what = "NaN/inf" if not np.isfinite(a[e, i]) else f"{a[e, i]:g} (outside [-1, 1])"
            raise PolicyOutputError(
                f"policy {self.name} returned {what} for follower_{i + 1} of env {e} at decision "
                f"{self._calls}; actions must be finite and in [-1, 1]"
            )
        self._calls += 1
        return a


def load_callable(spec: str, scenario: Any = None) -> CallablePolicy:
    """``"package.module:function"`` (or ``:attribute`` of an object) as a :class:`CallablePolicy`."""
    import importlib

    module_name, _, attr = spec.partition(":")
    if not module_name or not attr:
        raise ValueError(f"policy {spec!r} is not of the form package.module:function")
    import os
    import sys

    if os.getcwd() not in sys.path:  # as `python -m` and uvicorn: a module beside you imports
        sys.path.insert(0, os.getcwd())
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ValueError(f"policy {spec}: cannot import module {module_name!r} ({exc})") from exc
    obj = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ValueError(f"policy {spec}: module {module_name!r} has no {attr!r}")
        obj = getattr(obj, part)
    if not callable(obj):
        raise ValueError(f"policy {spec}: {attr!r} is not callable")
    return CallablePolicy(obj, name=spec, scenario=scenario)
