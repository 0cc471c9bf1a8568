"""The adversary game over a batched core: ``N`` attackers, one per follower, drive the external
channels (:mod:`mas_envs.external`) against a defender policy, in ``E`` envs at once.

One attacker decision lasts ``decision_interval`` control steps (default 10: 0.1 s). Within it
the defender decides every ``k_d`` control steps (its own decision interval, which must divide
the attacker's) on its observation, exactly as an evaluation drives it
(:func:`training.evaluation.episodes.drive`'s rule: the action through float32, held).

**Channels.** The budget (:class:`~mas_envs.adversary.budget.AttackBudget`) says which
channels the attacker holds: the sensor deception always, the injection when Ω̄ > 0, the jam
when the duty is > 0. The scenario's own attacks on those channels are replaced (its sensor
deceptions; its bounded injections; its DoS); everything else — faults, channel-gain
attacks — stays.

**Observation** of attacker i, ``(2m + 5,)``, what the network carries about follower i:

| index | name | meaning |
|---|---|---|
| 0 | time | time (s) |
| 1..m | x_measured | the follower's measured (deceived) state x̄_i, as transmitted |
| m+1..2m+1 | leader | the leader's broadcast y_r, ẏ_r, …, y_r^(m) |
| 2m+2 | error | x̄_i1 − y_r |
| 2m+3 | u | the follower's last command on the control channel, u_i / u_max |
| 2m+4 | jam_left | the share of the jam budget left (1 with no jam budget) |

**Reward** (zero-sum): every attacker receives ``−R``, ``R`` the defenders' team reward of
the decision: the mean over followers of their rewards (docs/model.md §10), summed over the
control steps each env took. With ``objective="tracking"`` the game is played on the
defenders' tracking cost alone: the scenario's reward with its effort and rate weights set to
0 (its error term and divergence penalty stay), so that an attacker is paid for tracking error
and not for making the defender's command move; with ``objective="steady"`` on that tracking
cost from ``STEADY_FROM`` = 10 s on (the window of the steady-state error, docs/model.md §7),
and on a divergence whenever it happens; with ``objective="peak"`` on the steady-state error
itself: ``R`` is minus the rise, during the decision, of the team's running peak
``max_i |e_i|`` over t ≥ ``STEADY_FROM`` (capped at the reward's ``error_cap``; a divergence
raises it to the cap), so the attackers' return over an episode is the team's steady-state
error (docs/model.md §7) up to the cap. An episode ends when the defenders' does
(divergence: terminated; the time limit: truncated).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mas_envs.adversary.budget import AttackBudget, make_budget
from mas_envs.batched import BatchedCore, StepResult
from mas_envs.config.validation import check_choice, check_decision_interval
from mas_envs.core.attacks import BoundedInjection
from mas_envs.presets import make_scenario
from mas_envs.scenario import Scenario

#: the games an attacker can be paid on (module docstring, "Reward")
OBJECTIVES = ("reward", "tracking", "steady", "peak")
#: where ``objective="steady"`` starts paying (s): the steady-state window of docs/model.md §7
STEADY_FROM = 10.0
#: the attacker's observation fields (name -> width in units of m: (a, b) = a·m + b)
OBS_FIELDS = ("time", "x_measured", "leader", "error", "u", "jam_left")


def attacker_layout(m: int) -> dict[str, slice]:
    """The attacker's observation layout (module docstring) for a plant of order ``m``."""
    widths = {"time": 1, "x_measured": m, "leader": m + 1, "error": 1, "u": 1, "jam_left": 1}
    out, start = {}, 0
    for name in OBS_FIELDS:
        out[name] = slice(start, start + widths[name])
        start += widths[name]
    return out


def attacked_scenario(sc: Scenario, budget: AttackBudget) -> Scenario:
    """``sc`` without its own attacks on the channels ``budget`` holds."""
    held = budget.channels
    over: dict[str, Any] = {"attacks.sensor": []}
    if "injection" in held:
        over["attacks.channel"] = [
            c for c in sc.attacks.channel if not isinstance(c, BoundedInjection)
        ]
    if "jam" in held:
        over["attacks.dos"] = None
    return sc.replace(**over)


class AdversaryCore:
    """``n_envs`` envs of the adversary game; ``defender`` a policy object (``act_batch``,
    optionally ``bind``, ``reset``, ``decision_interval``) or a name resolved by
    :func:`mas_envs.adversary.defender.resolve_defender`, or None when the caller supplies
    the followers' actions (the game env)."""

    def __init__(
        self, scenario: str | Scenario = "paper-fault-attack", defender: Any = "adaptive-fuzzy",
        budget: str | AttackBudget | dict = "paper", n_envs: int = 1, decision_interval: int = 10,
        objective: str = "reward", **overrides: Any,
    ):  # fmt: skip
        self.budget = make_budget(budget)
        self.decision_interval = check_decision_interval(decision_interval)
        check_choice("objective", objective, OBJECTIVES)
        self.objective = objective
        base = make_scenario(scenario, **overrides)
        if objective in ("tracking", "steady", "peak"):
            base = base.replace(**{"reward.effort_weight": 0.0, "reward.rate_weight": 0.0})
        self.scenario = sc = attacked_scenario(base, self.budget)
        self.channels = self.budget.channels
        self.core = BatchedCore(sc, n_envs, external=self.channels)
        self.n_envs, self.n_agents, self.m = n_envs, sc.n_agents, sc.order
        self.layout = attacker_layout(self.m)
        self.obs_dim = self.layout["jam_left"].stop
        self.defender, self.defender_interval = None, 1
        if defender is not None:
            self.set_defender(defender)
        self.jam_cap = int(np.floor(self.budget.duty * sc.max_steps + 1e-9))
        E, N = n_envs, sc.n_agents
        self.jam_left = np.full((E, N), self.jam_cap, np.int64)
        self.applied = {c: np.zeros((E, N)) for c in ("sensor", "injection", "jam")}
        self._obs: np.ndarray | None = None  # the defender's latest observation
        self._u = np.zeros((E, N))
        self._peak = np.zeros(E)  # objective "peak": the team's running peak |e_i| (t >= 10 s)
        self.last_result: StepResult | None = None

    def set_defender(self, defender: Any) -> None:
        """Play against ``defender`` (as the constructor takes it) from the next step on; its
        decision interval must divide the attacker's."""
        from mas_envs.adversary.defender import resolve_defender

        pol = resolve_defender(defender, self.core)
        k = int(getattr(pol, "decision_interval", 1))
        if self.decision_interval % k:
            raise ValueError(
                f"decision_interval = {self.decision_interval} is not a multiple of the "
                f"defender's {k} control steps: the defender would decide inside an "
                "attacker's decision at different points from one decision to the next"
            )
        self.defender, self.defender_interval = pol, k

    # ------------------------------------------------------------------ observation
    def observe(self) -> np.ndarray:
        """``(E, N, 2m + 5)`` float32 attacker observations (module docstring)."""
        core, lay, m = self.core, self.layout, self.m
        t = core.time
        x_meas, _, _ = core.measured(t)
        ref = core.reference(t, core.steps)
        out = np.empty((self.n_envs, self.n_agents, self.obs_dim), np.float32)
        out[..., lay["time"]] = t[:, None, None]
        out[..., lay["x_measured"]] = x_meas
        out[..., lay["leader"]] = ref[:, None, : m + 1]
        out[..., lay["error"]] = (x_meas[..., 0] - ref[:, None, 0])[..., None]
        out[..., lay["u"]] = (core.u_prev / self.scenario.u_max)[..., None]
        share = self.jam_left / self.jam_cap if self.jam_cap else np.ones_like(self.jam_left)
        out[..., lay["jam_left"]] = share[..., None]
        np.clip(out, -1e6, 1e6, out=out)
        return out

    # ------------------------------------------------------------------ reset / step
    def reset(self, seeds: Any = None, mask: np.ndarray | None = None) -> np.ndarray:
        """Reset the envs in ``mask`` (default all; ``seeds`` as :meth:`BatchedCore.reset`)
        and the defender's state of those envs; returns every env's attacker observation."""
        sel = np.ones(self.n_envs, bool) if mask is None else np.asarray(mask, bool)
        obs = self.core.reset(seeds=seeds, mask=None if mask is None else sel)
        if self._obs is None:
            self._obs = obs
        else:
            self._obs = np.where(sel[:, None, None], obs, self._obs)
        if self.defender is not None and hasattr(self.defender, "reset"):
            try:
                self.defender.reset(sel)
            except TypeError:  # a policy whose reset takes no mask resets every env
                self.defender.reset()
        self.jam_left[sel] = self.jam_cap
        for v in self.applied.values():
            v[sel] = 0.0
        self._u[sel] = 0.0
        self._peak[sel] = 0.0
        return self.observe()

    def _raise_peak(self, res: StepResult, running: np.ndarray) -> np.ndarray:
        """``(E,)`` the rise of the running peak of ``max_i |e_i|`` after step ``res`` of the
        envs that were ``running`` (objective ``peak``; the error capped, a divergence at the
        cap)."""
        cap = float(self.scenario.reward.error_cap)
        with np.errstate(invalid="ignore"):
            err = np.minimum(np.nan_to_num(np.abs(res.tracking_error), nan=cap).max(axis=1), cap)
        err = np.where(res.diverged, cap, err)
        counts = running & ((res.time >= STEADY_FROM - 1e-9) | res.diverged)
        new = np.where(counts, np.maximum(self._peak, err), self._peak)
        rise, self._peak = new - self._peak, new
        return rise

    def channel_values(self, actions: np.ndarray) -> dict[str, np.ndarray]:
        """The budget applied to attacker actions ``(E, N, 3)`` (finite; clipped to [-1, 1]):
        Γ, Ω and the wanted jam (before its duty cap), each ``(E, N)``."""
        a = np.clip(np.asarray(actions, dtype=float), -1.0, 1.0)
        b = self.budget
        gamma, omega = a[..., 0] * b.sensor, a[..., 1] * b.injection
        if b.rate is not None:
            step = b.rate * self.decision_interval * self.scenario.control_dt
            gamma = np.clip(gamma, self.applied["sensor"] - step * b.sensor,
                            self.applied["sensor"] + step * b.sensor)  # fmt: skip
            omega = np.clip(omega, self.applied["injection"] - step * b.injection,
                            self.applied["injection"] + step * b.injection)  # fmt: skip
        return {"sensor": gamma, "injection": omega, "jam": (a[..., 2] > 0).astype(float)}

    def step(self, actions: np.ndarray, defender_actions: np.ndarray | None = None,
             on_step: Any = None) -> dict:  # fmt: skip
        """One attacker decision: ``actions`` ``(E, N, 3)`` (finite; validated by the views),
        ``defender_actions`` ``(E, N)`` in [-1, 1] when the core has no defender policy;
        ``on_step(result)`` is called after each control step (a recorder).
        Returns ``obs`` ``(E, N, 2m+5)``, ``reward`` ``(E, N)`` (the attackers'), the
        defenders' ``team_reward`` and ``follower_reward`` ``(E, N)``, ``terminated`` /
        ``truncated`` ``(E,)``, ``steps_taken`` and the last control step's ``result``."""
        core, sc = self.core, self.scenario
        if self._obs is None:
            raise RuntimeError("step() called before reset(); call reset() first")
        if self.defender is None and defender_actions is None:
            raise ValueError("this game has no defender policy: give defender_actions")
        want = self.channel_values(actions)
        for c in ("sensor", "injection"):
            if c in self.channels:
                self.applied[c] = want[c]
        core.set_external(**{c: self.applied[c] for c in ("sensor", "injection")
                             if c in self.channels})  # fmt: skip
        E, N = self.n_envs, self.n_agents
        running = ~(core.diverged | (core.steps >= sc.max_steps))
        follower = np.zeros((E, N))
        game = follower if self.objective != "steady" else np.zeros((E, N))  # what R sums
        taken = np.zeros(E, np.int64)
        rise = np.zeros(E)  # objective "peak": how much the running peak rose
        res = None
        for j in range(self.decision_interval):
            if "jam" in self.channels:
                jam = (want["jam"] > 0) & (self.jam_left > 0) & running[:, None]
                self.jam_left -= jam
                self.applied["jam"] = jam.astype(float)
                core.set_external(jam=jam)
            if j % self.defender_interval == 0:
                if self.defender is not None:
                    a = self.defender.act_batch(self._obs)
                else:
                    a = defender_actions
                self._u = np.asarray(a, dtype=np.float32).astype(float).reshape(E, N)
            res = core.step(self._u * sc.u_max, advance=running)
            if on_step is not None:
                on_step(res)
            self._obs = res.obs
            follower += np.where(running[:, None], res.reward, 0.0)
            if self.objective == "steady":
                paid = running & ((res.time >= STEADY_FROM - 1e-9) | res.diverged)
                game += np.where(paid[:, None], res.reward, 0.0)
            if self.objective == "peak":
                rise += self._raise_peak(res, running)
            taken += running
            running &= ~(res.terminated | res.truncated)
            if not running.any():
                break
        self.last_result = res
        team = -rise if self.objective == "peak" else game.mean(axis=1)
        return {
            "obs": self.observe(), "reward": np.repeat(-team[:, None], N, axis=1),
            "team_reward": team, "follower_reward": follower,
            "terminated": res.terminated.copy(), "truncated": res.truncated & ~res.terminated,
            "steps_taken": taken, "result": res, "defender_obs": self._obs,
        }  # fmt: skip
