"""Cyber attacks (docs/model.md §4): sensor deception, control-channel deception, DoS.

* Sensor / communication deception (eq. 2.2): ``x̄_ik = (1 + Γ_i(t))·x_ik + a_ik(t)`` with
  multiplicative terms ``Γ = amp·sin(w1 t + phase)·cos(w2 t)`` (paper: 0.1 sin(t) cos(2t) on
  10–18 s) and additive false-data injection ``a = offset + amp·sin(w1 t + phase)``.
* Control-channel deception (eq. 2.3): ``ũ_i = d_i(t)·u_i + Ω_i(x_i, t)`` with ``d`` a
  product of piecewise-constant gains (``d < 0`` reverses the control direction) and
  ``Ω = amp·sin(freq·t + state_coef·x_i1 + phase)``, bounded by ``|amp|``.
* DoS on links: during attack intervals a follower receives nothing on the attacked links and
  holds the last value it received (:mod:`mas_envs.core.network`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numba as nb
import numpy as np

from mas_envs.config.validation import ScenarioError, check_finite, check_range, register
from mas_envs.core.windowed import WindowedComponent, in_window, in_window_jit

SENSOR_GENERIC = ("additive", "amp", "w1", "phase", "w2", "offset", "state_mask", "onset", "end")
CHANNEL_GAIN_GENERIC = ("outside", "inside", "onset", "end")
INJECTION_GENERIC = ("amp", "freq", "state_coef", "phase", "onset", "end")
SENSOR_NEUTRAL = np.array([0.0, 0, 0, 0, 0, 0, 0, 0, np.inf])
CHANNEL_GAIN_NEUTRAL = np.array([1.0, 1.0, 0.0, np.inf])
INJECTION_NEUTRAL = np.array([0.0, 0, 0, 0, 0, np.inf])


def _mask(states: tuple[int, ...]) -> float:
    return float(sum(1 << (k - 1) for k in states)) if states else -1.0  # -1: every state


class SensorAttack(WindowedComponent):
    """Base of the deception attacks on measured / transmitted states."""

    generic: ClassVar[tuple[str, ...]] = SENSOR_GENERIC


class ChannelAttack(WindowedComponent):
    """Base of the deception attacks on the control channel."""


def _check_states(kind: str, states: tuple[int, ...]) -> None:
    for k in states:
        if isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= 30:
            raise ScenarioError(f"{kind} states contains {k!r}; allowed: state indices 1..m")


@register(SensorAttack, "multiplicative")
@dataclass(frozen=True)
class MultiplicativeDeception(SensorAttack):
    """Γ_i(t) = amplitude·sin(w1·t + phase)·cos(w2·t) (eq. 2.2; paper: 0.1, 1, 0, 2)."""

    amplitude: float = 0.1
    w1: float = 1.0
    phase: float = 0.0
    w2: float = 2.0
    states: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("amplitude", "w1", "phase", "w2"):
            check_finite(f"multiplicative {name}", getattr(self, name))
        _check_states(self.kind, self.states)

    def rows(self, v, agent):
        n = len(v["onset"])
        z = np.zeros(n)
        mask = np.full(n, _mask(self.states))
        cols = [z, v["amplitude"], v["w1"], v["phase"], v["w2"], z, mask, v["onset"], v["end"]]
        return np.stack(cols, axis=1)


@register(SensorAttack, "additive")
@dataclass(frozen=True)
class AdditiveInjection(SensorAttack):
    """False-data injection a_i(t) = offset + amplitude·sin(freq·t + phase)."""

    offset: float = 0.1
    amplitude: float = 0.0
    freq: float = 1.0
    phase: float = 0.0
    states: tuple[int, ...] = (1,)

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("offset", "amplitude", "freq", "phase"):
            check_finite(f"additive {name}", getattr(self, name))
        _check_states(self.kind, self.states)

    def rows(self, v, agent):
        n = len(v["onset"])
        z, one = np.zeros(n), np.ones(n)
        mask = np.full(n, _mask(self.states))
        cols = [
            one,
            v["amplitude"],
            v["freq"],
            v["phase"],
            z,
            v["offset"],
            mask,
            v["onset"],
            v["end"],
        ]
        return np.stack(cols, axis=1)


@register(ChannelAttack, "gain")
@dataclass(frozen=True)
class ChannelGain(ChannelAttack):
    """d_i = gain inside the window, 1 outside (gain = -1: reversed control direction)."""

    generic: ClassVar[tuple[str, ...]] = CHANNEL_GAIN_GENERIC
    gain: float = -1.0

    def __post_init__(self) -> None:
        super().__post_init__()
        check_finite("channel gain", self.gain)
        if self.gain == 0:
            raise ScenarioError("channel gain = 0 is not allowed: use a 'stuck' gain fault")

    def rows(self, v, agent):
        return np.stack([np.ones_like(v["gain"]), v["gain"], v["onset"], v["end"]], axis=1)


@register(ChannelAttack, "sign-switch")
@dataclass(frozen=True)
class SignSwitch(ChannelAttack):
    """d_i switches from ``before`` to ``after`` at ``onset`` (outside the paper's theory)."""

    generic: ClassVar[tuple[str, ...]] = CHANNEL_GAIN_GENERIC
    onset: float = 10.0
    before: float = 1.0
    after: float = -1.0

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("before", "after"):
            check_finite(f"sign-switch {name}", getattr(self, name))
            if getattr(self, name) == 0:
                raise ScenarioError(f"sign-switch {name} = 0 is not allowed; it must be nonzero")

    def rows(self, v, agent):
        return np.stack([v["before"], v["after"], v["onset"], v["end"]], axis=1)


@register(ChannelAttack, "random-direction")
@dataclass(frozen=True)
class RandomDirection(ChannelAttack):
    """Unknown and switching control direction, drawn per episode and follower (for training
    direction-aware policies): d_i starts at -1 with probability ``reversed_probability``
    (else +1) and, with probability ``switch_probability``, flips sign once at a time drawn
    uniformly in ``[onset, latest]``."""

    generic: ClassVar[tuple[str, ...]] = CHANNEL_GAIN_GENERIC
    reversed_probability: float = 0.5
    switch_probability: float = 0.5
    onset: float = 5.0
    latest: float = 15.0

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("reversed_probability", "switch_probability"):
            check_range(f"random-direction {name}", getattr(self, name), 0.0, 1.0)
        check_range("random-direction latest", self.latest, self.onset)
        # the inherited window fields that would otherwise be ignored: refuse them
        if self.end != math.inf:
            raise ScenarioError(
                f"random-direction end = {self.end} is not allowed: the drawn direction holds to the "
                "end of the episode (the switch time is drawn in [onset, latest])"
            )
        if self.randomize:
            raise ScenarioError(
                f"random-direction randomize {sorted(self.randomize)} is not allowed: it draws its "
                "own parameters every episode (reversed_probability, switch_probability, "
                "[onset, latest])"
            )

    def is_random(self) -> bool:
        return True

    def draw(self, n_env: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        start = np.where(rng.random(n_env) < self.reversed_probability, -1.0, 1.0)
        flip = rng.random(n_env) < self.switch_probability
        when = rng.uniform(self.onset, self.latest, size=n_env)
        return {"before": start, "after": np.where(flip, -start, start), "when": when}

    def rows(self, v, agent):
        return np.stack([v["before"], v["after"], v["when"], np.full_like(v["when"], np.inf)], 1)


@register(ChannelAttack, "injection")
@dataclass(frozen=True)
class BoundedInjection(ChannelAttack):
    """Ω_i(x_i, t) = amplitude·sin(freq·t + state_coef·x_i1 + phase), |Ω| <= |amplitude|."""

    generic: ClassVar[tuple[str, ...]] = INJECTION_GENERIC
    amplitude: float = 0.5
    freq: float = 1.0
    state_coef: float = 1.0
    phase: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("amplitude", "freq", "state_coef", "phase"):
            check_finite(f"injection {name}", getattr(self, name))

    def rows(self, v, agent):
        cols = [v["amplitude"], v["freq"], v["state_coef"], v["phase"], v["onset"], v["end"]]
        return np.stack(cols, axis=1)


@dataclass(frozen=True)
class DoSAttack:
    """Denial of service on communication links.

    ``intervals`` gives explicit ``(start, end)`` attack intervals; otherwise they are drawn per
    episode (seeded) on ``[onset, end)``: alternating quiet and attack periods with exponential
    lengths, attack mean ``mean_duration`` and quiet mean ``mean_duration·(1 - d)/d`` so that the
    long-run fraction of attacked time is the ``duty_cycle`` d. ``links`` lists ``(i, j)`` pairs
    (i receives from j, j = 0 the leader); empty means every link. ``per_link`` draws an
    independent schedule per link instead of one shared by all.
    """

    duty_cycle: float = 0.3
    mean_duration: float = 0.5
    intervals: tuple[tuple[float, float], ...] = ()
    links: tuple[tuple[int, int], ...] = ()
    per_link: bool = False
    onset: float = 0.0
    end: float = math.inf

    def __post_init__(self) -> None:
        check_range("dos duty_cycle", self.duty_cycle, 0.0, 1.0, low_open=True, high_open=True)
        check_range("dos mean_duration", self.mean_duration, 0.0, low_open=True)
        check_range("dos onset", self.onset, 0.0)
        check_range("dos end", self.end, 0.0, allow_inf=True)
        for a, b in self.intervals:
            if not (0 <= a < b):
                raise ScenarioError(
                    f"dos interval ({a}, {b}) is not allowed; need 0 <= start < end"
                )
        for i, j in self.links:
            if i < 1 or j < 0 or i == j:
                raise ScenarioError(
                    f"dos link ({i}, {j}) is not allowed; need receiver i >= 1, sender j >= 0 "
                    "(0 = leader), i != j"
                )

    def draw_intervals(
        self, n_env: int, n_groups: int, horizon: float, rng: np.random.Generator
    ) -> np.ndarray:
        """Attack intervals ``(E, G, K, 2)`` (padded with ``inf``)."""
        if self.intervals:
            iv = np.asarray(self.intervals, float)
            return np.broadcast_to(iv, (n_env, n_groups) + iv.shape).copy()
        stop = min(self.end, horizon)
        quiet_mean = self.mean_duration * (1 - self.duty_cycle) / self.duty_cycle
        lists = []
        for _ in range(n_env * n_groups):
            t, ivs = self.onset, []
            while True:
                t += rng.exponential(quiet_mean)
                if t >= stop:
                    break
                d = rng.exponential(self.mean_duration)
                ivs.append((t, min(t + d, stop)))
                t += d
            lists.append(ivs)
        k = max(1, max(len(v) for v in lists))
        out = np.full((n_env * n_groups, k, 2), np.inf)
        for r, ivs in enumerate(lists):
            if ivs:
                out[r, : len(ivs)] = ivs
        return out.reshape(n_env, n_groups, k, 2)


@dataclass(frozen=True)
class AttackConfig:
    """The attacks of a scenario."""

    sensor: tuple[SensorAttack, ...] = ()
    channel: tuple[ChannelAttack, ...] = ()
    dos: DoSAttack | None = None


@nb.njit(cache=True, nogil=True)
def _sensor_kernel(rows, t, m, gamma, inj):
    n_env, n_agents, n_terms = rows.shape[0], rows.shape[1], rows.shape[2]
    for e in range(n_env):
        for i in range(n_agents):
            for k in range(m):
                gamma[e, i, k] = 0.0
                inj[e, i, k] = 0.0
            for q in range(n_terms):
                r = rows[e, i, q]
                if not in_window_jit(r[7], r[8], t[e]):  # the one window rule (windowed.py)
                    continue
                val = r[5]
                if r[1] != 0.0:
                    val += r[1] * math.sin(r[2] * t[e] + r[3]) * math.cos(r[4] * t[e])
                mask = int(r[6])
                for k in range(m):
                    if mask < 0 or (mask >> k) & 1:
                        if r[0] > 0.5:
                            inj[e, i, k] += val
                        else:
                            gamma[e, i, k] += val


def sensor_signals(rows: np.ndarray, t: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Γ and a, each ``(E, N, m)``, from sensor rows ``(E, N, K, 9)`` at times ``t`` ``(E,)``
    (eq. 2.2): ``Γ = Σ_mult amp·sin(w1 t + phase)·cos(w2 t)``, ``a = Σ_add offset + amp·sin(w1 t + phase)``
    over the terms active at ``t`` and covering the state."""
    n_env, n_agents = rows.shape[:2]
    gamma = np.empty((n_env, n_agents, m))
    inj = np.empty((n_env, n_agents, m))
    _sensor_kernel(rows, np.ascontiguousarray(t, dtype=float), m, gamma, inj)
    return gamma, inj


def dos_blocked(intervals: np.ndarray, t: np.ndarray, ordered: bool = False) -> np.ndarray:
    """``(E, G)`` True where a DoS interval covers ``t`` ``(E,)``.

    ``ordered``: every row's intervals are sorted by start and disjoint (drawn schedules are;
    :func:`intervals_ordered` checks), so only the last interval starting at or before ``t`` can
    cover it — found by a binary search over the rows at once, ``O(log K)`` instead of ``O(K)``
    per step (a high duty cycle of short attacks draws thousands of intervals per episode).
    """
    starts, ends = intervals[..., 0], intervals[..., 1]
    k = starts.shape[-1]
    if not ordered or k <= 16:
        return np.any(in_window(starts, ends, t[:, None, None]), axis=-1)
    tt = t[:, None]
    lo = np.zeros(starts.shape[:2], np.intp)  # number of starts <= t, by bisection
    hi = np.full(starts.shape[:2], k, np.intp)
    while True:
        todo = lo < hi
        if not todo.any():
            break
        mid = (lo + hi) // 2
        go = np.take_along_axis(starts, np.minimum(mid, k - 1)[..., None], -1)[..., 0] <= tt
        lo = np.where(todo & go, mid + 1, lo)
        hi = np.where(todo & ~go, mid, hi)
    last = np.maximum(lo - 1, 0)[..., None]
    s = np.take_along_axis(starts, last, -1)[..., 0]
    e = np.take_along_axis(ends, last, -1)[..., 0]
    return (lo > 0) & in_window(s, e, tt)


def intervals_ordered(intervals: np.ndarray) -> bool:
    """Every row of ``(…, K, 2)`` intervals is sorted by start and disjoint (``inf`` padding
    last)."""
    starts, ends = intervals[..., 0], intervals[..., 1]
    with np.errstate(invalid="ignore"):  # inf - inf in the padding
        return bool(np.all(ends[..., :-1] <= starts[..., 1:]) and np.all(starts <= ends))
