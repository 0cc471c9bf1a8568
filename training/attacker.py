"""A trained attacker run as a policy (:class:`AttackerPolicy`), and the learning-curve record
of an attacker run; :func:`run_attack` (:mod:`training.evaluation.attack_runs`, re-exported
here) plays an attack against a defender."""

from __future__ import annotations

from typing import Any

import numpy as np

from training.config import TrainConfig
from training.evaluation.attack_runs import run_attack  # noqa: F401  (re-exported)


def with_clock(obs: np.ndarray, time_slice: slice, freqs: tuple[float, ...]) -> np.ndarray:
    """``obs (..., D)`` with ``sin(2π f t), cos(2π f t)`` for each ``f`` of ``freqs`` (Hz)
    appended, ``t`` the observation's ``time`` field: ``(..., D + 2F)`` float32 (the attacker's
    clock features, ``TrainConfig.attacker_clock``)."""
    obs = np.asarray(obs, dtype=np.float32)
    if not freqs:
        return obs
    t = obs[..., time_slice].astype(float)
    phase = 2.0 * np.pi * t * np.asarray(freqs, float)
    return np.concatenate([obs, np.sin(phase).astype(np.float32),
                           np.cos(phase).astype(np.float32)], axis=-1)  # fmt: skip


def base_attack(config: TrainConfig) -> Any:
    """The scripted waveform ``config.attacker_base`` of the run's budget and scenario as a
    function of the *observed* time ``(E,)`` (float32, rounded back to the control-step grid
    the core's clock is on, so that the base sees the time a scripted attack sees), or None."""
    if not config.attacker_base:
        return None
    from mas_envs.adversary import make_budget
    from mas_envs.presets import make_scenario
    from training.scripted_attacks import scripted_attack

    sc = make_scenario(config.scenario)
    wave = scripted_attack(make_budget(config.budget), sc.duration, config.attacker_base)
    dt = sc.control_dt

    def base(t_observed: np.ndarray, n_agents: int) -> np.ndarray:
        return wave(np.round(np.asarray(t_observed, float) / dt) * dt, n_agents)

    return base


def attacker_vec_env(venv: Any, config: TrainConfig) -> Any:
    """``venv`` (an :class:`~mas_envs.integrations.adversary_vec_env.AdversaryVecEnv`) as the
    attacker's policy of ``config`` sees it: observations — terminal ones included — with
    :func:`with_clock`'s features, actions added to the base attack (``attacker_base``) at the
    time the decision starts."""
    from gymnasium import spaces
    from stable_baselines3.common.vec_env import VecEnvWrapper

    clock, base = tuple(config.attacker_clock or ()), base_attack(config)
    time_slice = venv.observation_layout["time"]
    width = venv.observation_space.shape[0] + 2 * len(clock)
    n_agents = venv.game.n_agents

    class AttackerInputs(VecEnvWrapper):
        def __init__(self) -> None:
            space = spaces.Box(-np.inf, np.inf, (width,), np.float32)
            super().__init__(venv, observation_space=space)
            self._time = np.zeros(venv.num_envs // n_agents)

        def _seen(self, obs: np.ndarray) -> np.ndarray:
            self._time = obs[::n_agents, time_slice.start].astype(float)
            return with_clock(obs, time_slice, clock)

        def reset(self) -> np.ndarray:
            return self._seen(self.venv.reset())

        def step_async(self, actions: np.ndarray) -> None:
            if base is not None:
                a = np.asarray(actions, float).reshape(-1, n_agents, 3)
                actions = np.clip(a + base(self._time, n_agents), -1, 1).reshape(-1, 3)
            self.venv.step_async(actions)

        def step_wait(self):
            obs, rewards, dones, infos = self.venv.step_wait()
            for info in infos:
                if "terminal_observation" in info:
                    info["terminal_observation"] = with_clock(info["terminal_observation"],
                                                              time_slice, clock)  # fmt: skip
            return self._seen(obs), rewards, dones, infos

    return AttackerInputs()


class AttackerPolicy:
    """A trained attacker (an SB3 model on one attacker's observation and its clock features,
    parameter sharing; its action added to its base attack, ``TrainConfig.attacker_base``):
    ``act_batch(obs (E, N, D)) -> (E, N, 3)`` and the ParallelEnv form ``act({attacker_i:
    obs}) -> {attacker_i: action (3,)}``, deterministic."""

    def __init__(self, model: Any, config: TrainConfig, norm: dict | None, layout: dict,
                 n_agents: int, name: str):  # fmt: skip
        self.model, self.config, self.norm, self.name = model, config, norm, name
        self.layout, self.n_agents = dict(layout), int(n_agents)
        self.obs_dim = max(s.stop for s in self.layout.values())
        self.decision_interval = int(config.decision_interval)
        self.agents = [f"attacker_{i + 1}" for i in range(self.n_agents)]
        self.clock = tuple(config.attacker_clock or ())
        self.base = base_attack(config)

    def bind(self, env: Any) -> AttackerPolicy:
        """Check that ``env`` (an adversary ParallelEnv, VecEnv or core) has this attacker's
        observation layout, follower count and decision interval; returns self."""
        game = getattr(getattr(env, "unwrapped", env), "game", env)
        layout, n = getattr(game, "layout", None), getattr(game, "n_agents", None)
        k = getattr(game, "decision_interval", None)
        if layout != self.layout or n != self.n_agents or k != self.decision_interval:
            raise ValueError(
                f"attacker {self.name!r} was trained on observations {list(self.layout)} of "
                f"{self.n_agents} followers, one decision per {self.decision_interval} control "
                f"steps; this game has {list(layout or {})}, {n} followers, {k} steps"
            )
        return self

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Nothing to reset: the attacker has no memory."""

    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32)
        if obs.ndim != 3 or obs.shape[1:] != (self.n_agents, self.obs_dim):
            raise ValueError(f"{self.name}: observations have shape {obs.shape}; expected "
                             f"(E, {self.n_agents}, {self.obs_dim})")  # fmt: skip
        x = with_clock(obs.reshape(-1, self.obs_dim), self.layout["time"], self.clock)
        if self.norm is not None:
            n = self.norm
            x = np.clip((x - n["mean"]) / np.sqrt(n["var"] + n["epsilon"]), -n["clip_obs"],
                        n["clip_obs"]).astype(np.float32)  # fmt: skip
        a, _ = self.model.predict(x, deterministic=True)
        a = np.asarray(a, dtype=float).reshape(obs.shape[0], self.n_agents, 3)
        if self.base is not None:
            a = a + self.base(obs[:, 0, self.layout["time"].start].astype(float), self.n_agents)
        return np.clip(a, -1, 1)

    def act(self, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        missing = [a for a in self.agents if a not in observations]
        if missing:
            raise KeyError(f"{self.name}: observations missing for {missing}")
        a = self.act_batch(np.stack([observations[a] for a in self.agents])[None])[0]
        return {agent: a[i].astype(np.float32) for i, agent in enumerate(self.agents)}


def evaluate_attacker(cfg: TrainConfig, model: Any, venv: Any) -> dict[str, float]:
    """The learning-curve record of an attacker run: the defenders' mean metrics under the
    current attacker on ``cfg.eval_seeds`` seeds (1000, 1001, …) of ``cfg.scenario`` (worst
    finite values for a divergence, as :func:`training.train.evaluate`)."""
    norm = None
    if cfg.normalize_obs:
        rms = venv.obs_rms
        norm = {"mean": rms.mean, "var": rms.var, "epsilon": venv.epsilon,
                "clip_obs": venv.clip_obs}  # fmt: skip
    game = venv.unwrapped.game if hasattr(venv, "unwrapped") else venv.game
    pol = AttackerPolicy(model, cfg, norm, game.layout, game.n_agents, name="attacker")
    over = {"random_init": True} if cfg.random_init else {}
    m = run_attack(pol, cfg.defender, cfg.budget, cfg.scenario,
                   list(range(1000, 1000 + cfg.eval_seeds)), cfg.decision_interval,
                   cfg.attack_objective, **over)  # fmt: skip
    sc = game.scenario
    T, x_lim = float(sc.duration), float(sc.x_limit)

    def mean(v, worst: float) -> float:
        return float(np.mean(np.where(np.isfinite(v), v, worst)))

    return {
        "settling_time": mean(m["settling_time"], T),
        "steady_state_error": mean(m["steady_state_error"], x_lim),
        "control_effort": mean(m["control_effort"], sc.u_max * np.sqrt(T)),
        "iae": mean(m["iae"], x_lim * T),
        "diverged": float(np.mean(m["diverged"])),
    }
