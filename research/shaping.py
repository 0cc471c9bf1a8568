"""Research, not part of the package: potential-based shaping of the training reward on the
sliding variable (docs/negative-results/learning.md).

    python research/shaping.py research/td3_shaped.yaml --weight 1 --rate 5 --out runs/shaped

Within one decision of length T the command moves the squared error e² only at order T², and
the error's derivative ė at order T. So a critic sees little of what one action does. The
shaping adds to every decision's reward (Ng, Harada & Russell 1999)

    F = γ·Φ(o') − Φ(o),    Φ(o) = −w·min(σ², e_cap²),    σ = ė + λ·e,

where e and ė are the follower's measured error and its derivative (``x̄₂ − ẏ_r``), taken from
the observation o before and o' after the decision, and e_cap is the scenario's error cap. A
potential-based term leaves the optimal policy of the discounted problem unchanged. In the
learning it is the same as starting the critic at Φ (Wiewiora 2003). At an episode's end
Φ(o') is 0 after a divergence, and on the time limit it is Φ of the last observation, where the
replay buffer bootstraps. It shapes training only. Evaluations use the §7 metrics, never the
reward.
"""

from __future__ import annotations

import argparse

import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper

from training.sliding_actor import sigma_of, sliding_columns


def sliding_variable(obs: np.ndarray, cols: tuple[int, int, int], rate: float) -> np.ndarray:
    """:func:`sigma_of` of the observations ``obs`` ``(slots, D)`` (in the observation's
    float32, then widened)."""
    return sigma_of(np.asarray(obs), cols, rate).astype(np.float64)


class SlidingShaping(VecEnvWrapper):
    """The native shared-mode VecEnv (one slot per follower) with the shaped reward
    ``r + γ·Φ(o') − Φ(o)``; ``weight`` w, ``rate`` λ (1/s), ``gamma`` the learner's discount."""

    def __init__(self, venv, weight: float, rate: float, gamma: float, error_cap: float):
        super().__init__(venv)
        self._cols = sliding_columns(venv.observation_layout)
        self.weight, self.rate, self.gamma = float(weight), float(rate), float(gamma)
        self._cap2 = float(error_cap) ** 2
        self._phi = np.zeros(venv.num_envs)

    def potential(self, obs: np.ndarray) -> np.ndarray:
        """``Φ`` of every row of ``obs`` ``(slots, D)``."""
        sigma = sliding_variable(obs, self._cols, self.rate)
        return -self.weight * np.minimum(sigma**2, self._cap2)

    def reset(self):
        obs = self.venv.reset()
        self._phi = self.potential(obs)
        return obs

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        nxt = self.potential(obs)  # a finished slot's obs is its next episode's first
        end = nxt.copy()
        for i in np.flatnonzero(dones):
            last = infos[i].get("terminal_observation")
            truncated = infos[i].get("TimeLimit.truncated", False)
            end[i] = self.potential(last[None])[0] if truncated and last is not None else 0.0
        shaped = rewards + self.gamma * end - self._phi
        self._phi = nxt
        return obs, shaped.astype(np.float32), dones, infos


def shaped_vec_env(make_vec_env, weight: float, rate: float):
    """``make_vec_env`` (:func:`training.train.make_vec_env`) with its VecEnv wrapped in
    :class:`SlidingShaping` (shared mode; the frame stack, if any, goes on top)."""

    def make(cfg, n_envs=None, seed=None):
        if cfg.mode != "shared":
            raise ValueError("the shaping reads each follower's own observation: mode 'shared'")
        venv = make_vec_env(cfg.updated(frame_stack=1), n_envs, seed)
        venv = SlidingShaping(venv, weight, rate, cfg.gamma, venv.core.scenario.reward.error_cap)
        if cfg.frame_stack > 1:
            from stable_baselines3.common.vec_env import VecFrameStack

            venv = VecFrameStack(venv, cfg.frame_stack)
        return venv

    return make


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="mas-envs train with the shaped training reward")
    ap.add_argument("config", help="a TrainConfig YAML (mode 'shared')")
    ap.add_argument("--weight", type=float, default=1.0, help="w of the potential (> 0)")
    ap.add_argument("--rate", type=float, default=5.0, help="λ of σ = ė + λ·e (1/s)")
    ap.add_argument("--out", required=True, help="run directory")
    args = ap.parse_args(argv)
    import training.train as T
    from training.config import TrainConfig

    T.make_vec_env = shaped_vec_env(T.make_vec_env, args.weight, args.rate)
    T.train(TrainConfig.from_yaml(args.config), out=args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
