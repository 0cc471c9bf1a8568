"""Leader-reference prediction while the leader's link is down (docs/model.md §6.5).

A follower receives ``(y_r, ẏ_r, …, y_r^(m))`` from the leader; while the link is jammed or
dropped (DoS) it holds the last value it received (docs/model.md §5). A law that tracks the
held value tracks a leader that stopped. :class:`ReferencePredictor` replaces a held
reference by a prediction from a model of the leader fitted to what it received while the
link delivered: the exosystem ``y_r^(2) = α + β·y_r`` (a harmonic oscillator around
``c = −α/β`` with ``ω² = −β`` for ``β < 0``; a ramp for ``β = 0``), its coefficients the least
squares fit of every fresh ``(y_r, y_r^(2))`` pair since the reset. Held from time ``t₀`` on,
the prediction at ``t₀ + τ`` is the oscillator's (eq. 6.5a)

    y_r(t₀ + τ) = c + (y_r(t₀) − c)·cos(ωτ) + ẏ_r(t₀)/ω·sin(ωτ),

its derivatives those of the same expression; with ``ω = 0`` it is ``y_r(t₀) + ẏ_r(t₀)·τ``.
For the paper's ``y_r = 0.5·cos(0.5 t)`` the fit is exact (``α = 0``, ``β = −0.25``) and so is
the prediction. A reference is *held* when every component equals the one received at the
previous call while time moved on: a fresh reference of a moving leader changes at every step;
a leader at rest is predicted at rest (``ẏ_r = 0``, ``y_r^(2) = 0``).

:class:`PredictiveAdaptiveFuzzyController` (``adaptive-fuzzy-predictive``) is the paper's law
on the predicted reference (and the measured error recomputed from it). Global mode only: in
graph mode the law sees its neighbours' states, and the observation passes unchanged.
"""

from __future__ import annotations

import numpy as np

from controllers.adaptive_fuzzy import AdaptiveFuzzyController


class ReferencePredictor:
    """The per-(env, follower) leader model of the module docstring for ``m``-th order
    followers (``m ≥ 2``: the fit needs ``y_r^(2)``)."""

    def __init__(self, n_envs: int, n_agents: int, m: int):
        if m < 2:
            raise ValueError(f"reference prediction needs a plant of order m >= 2 (the fit reads "
                             f"y_r''); this plant has m = {m}")  # fmt: skip
        self.m = m
        shape = (n_envs, n_agents)
        self.sums = np.zeros((5, *shape))  # Σ1, Σy, Σy², Σÿ, Σyÿ over fresh samples
        self.last = np.full((*shape, m + 1), np.nan)  # the reference received at the last call
        self.held_from = np.zeros((*shape, m + 1))  # the last fresh reference
        self.t_fresh = np.zeros(shape)
        self.t_last = np.full(shape, -np.inf)

    def reset(self, mask: np.ndarray) -> None:
        self.sums[:, mask] = 0.0
        self.last[mask] = np.nan
        self.held_from[mask] = 0.0
        self.t_fresh[mask] = 0.0
        self.t_last[mask] = -np.inf

    def coefficients(self) -> tuple[np.ndarray, np.ndarray]:
        """``(ω², c)`` ``(E, N)``: the fitted oscillator (ω² = 0 where the fit gives none)."""
        n, sy, syy, sa, sya = self.sums
        with np.errstate(invalid="ignore", divide="ignore"):
            var = syy - sy * sy / np.maximum(n, 1)
            beta = (sya - sy * sa / np.maximum(n, 1)) / var
            alpha = (sa - beta * sy) / np.maximum(n, 1)
            ok = (n >= 3) & (var > 1e-12) & (beta < 0) & np.isfinite(beta)
            w2 = np.where(ok, -beta, 0.0)
            c = np.where(ok, alpha / np.where(ok, w2, 1.0), 0.0)
        return w2, c

    def __call__(self, t: np.ndarray, ref: np.ndarray) -> np.ndarray:
        """``ref`` ``(E, N, m+1)`` received at times ``t`` ``(E, N)`` -> the reference the law
        should track: ``ref`` where fresh, the prediction where held."""
        held = np.all(ref == self.last, axis=-1) & (t > self.t_last)
        fresh = ~held
        y, acc = ref[..., 0], ref[..., 2]
        for k, v in enumerate((np.ones_like(y), y, y * y, acc, y * acc)):
            self.sums[k] += np.where(fresh, v, 0.0)
        self.held_from = np.where(fresh[..., None], ref, self.held_from)
        self.t_fresh = np.where(fresh, t, self.t_fresh)
        self.last, self.t_last = ref.copy(), t.copy()
        if not held.any():
            return ref
        return np.where(held[..., None], self._propagate(t - self.t_fresh), ref)

    def _propagate(self, tau: np.ndarray) -> np.ndarray:
        w2, c = self.coefficients()
        w = np.sqrt(w2)
        y0, v0 = self.held_from[..., 0] - c, self.held_from[..., 1]
        wt = w * tau
        cos, sin = np.cos(wt), np.sin(wt)
        with np.errstate(invalid="ignore", divide="ignore"):
            sinc = np.where(w > 0, sin / np.where(w > 0, w, 1.0), tau)  # sin(ωτ)/ω -> τ
        out = np.empty_like(self.held_from)
        out[..., 0] = c + y0 * cos + v0 * sinc
        out[..., 1] = -y0 * w2 * sinc + v0 * cos
        for k in range(2, self.m + 1):  # y^(k) = −ω²·y^(k−2) (the oscillator around c)
            out[..., k] = -w2 * (out[..., k - 2] - (c if k == 2 else 0.0))
        return out


class PredictiveAdaptiveFuzzyController(AdaptiveFuzzyController):
    """``adaptive-fuzzy`` on the reference :class:`ReferencePredictor` predicts while the
    leader's link is down (module docstring)."""

    name = "adaptive-fuzzy-predictive"

    def _alloc(self, n_envs: int) -> None:
        super()._alloc(n_envs)
        self._predictor = ReferencePredictor(n_envs, self.n_agents, self.m)

    def _reset_state(self, mask: np.ndarray) -> None:
        super()._reset_state(mask)
        self._predictor.reset(mask)

    def _act(self, obs: np.ndarray) -> np.ndarray:
        if "time" not in self.layout or "neighbour_states" in self.layout:
            return super()._act(obs)
        ref_s, err_s = self.layout["ref"], self.layout["error_measured"]
        ref = obs[..., ref_s].astype(np.float64)
        t = obs[..., self.layout["time"].start].astype(np.float64)
        pred = self._predictor(t, ref)
        if pred is ref:
            return super()._act(obs)
        x1 = self.layout["x_measured"].start
        obs = np.array(obs, dtype=np.float32)
        obs[..., ref_s] = pred
        obs[..., err_s] = obs[..., x1 : x1 + 1] - pred[..., :1]
        return super()._act(obs)
