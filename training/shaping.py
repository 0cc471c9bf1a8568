"""Potential-based shaping of the training reward on the sliding variable (docs/experiments.md,
"SAC and TD3: diagnosis", thirteenth session; an option of ``mas-envs train``, off by default).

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

import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper


def sliding_columns(layout: dict) -> tuple[int, int, int]:
    """The observation columns of x̄₂, ẏ_r and ē (the measured error) in ``layout``."""
    xs = layout["x_measured"]
    if xs.stop - xs.start < 2:
        raise ValueError("shaping needs the measured ẋ₁ = x₂ (a plant of order m ≥ 2)")
    return xs.start + 1, layout["ref"].start + 1, layout["error_measured"].start


def sigma_of(o, cols: tuple[int, int, int], rate: float):
    """``σ = (x̄₂ − ẏ_r) + λ·ē`` of every row of ``o`` ``(rows, D)``, a numpy array or a torch
    tensor (the one formula of the measured sliding variable; ``cols`` from
    :func:`sliding_columns`)."""
    x2, ref1, err = cols
    return o[:, x2] - o[:, ref1] + rate * o[:, err]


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
