"""An attack played against a defender, measured on the defenders' metrics (docs/model.md §7).

An *attack* is either a policy over the attackers' observations — ``act_batch(obs (E, N,
2m+5)) -> (E, N, 3)``, e.g. :class:`training.attacker.AttackerPolicy` — or a scripted waveform,
a callable ``waveform(t (E,), n_agents) -> (E, N, 3)`` of the time alone
(:mod:`training.scripted_attacks`). :func:`run_attack` plays one through
:class:`~mas_envs.adversary.core.AdversaryCore`, the same channels and budget enforcement an
attacker trained by ``mas-envs attack`` acts through, and records the defenders' trajectories.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mas_envs.adversary.core import AdversaryCore
from training.evaluation.episodes import Recorder
from training.evaluation.metrics import compute_all


def run_attack(attack: Any, defender: Any, budget: Any, scenario: Any, seeds: list[int],
               decision_interval: int = 10, objective: str = "reward",
               **overrides: Any) -> dict[str, np.ndarray]:  # fmt: skip
    """Play ``attack`` (a policy, a waveform or None for no attack) against ``defender`` on
    ``scenario`` for ``seeds`` within ``budget``: the defenders' §7 metrics per seed
    (:func:`~training.evaluation.metrics.compute_all`'s ``team_*`` and ``diverged``) and the
    share of control steps each follower was jammed, ``jam_share`` ``(S, N)``, and the
    defenders' ``team_return`` ``(S,)`` in the game of ``objective`` (the attackers' return
    with its sign flipped)."""
    game = AdversaryCore(scenario, defender, budget, len(seeds), decision_interval, objective,
                         **overrides)  # fmt: skip
    obs = game.reset(seeds=list(seeds))
    sc, core = game.scenario, game.core
    E, N, T = game.n_envs, game.n_agents, sc.max_steps
    rec = Recorder(core, game._obs, T, full=False)
    jammed = np.zeros((E, N))
    step = [0]

    def record(res: Any) -> None:
        rec.add(step[0], res)
        jammed[:] += game.applied["jam"]
        step[0] += 1

    done = np.zeros(E, bool)
    team_return = np.zeros(E)
    while step[0] < T and not done.all():
        if attack is None:
            a = np.zeros((E, N, 3))
        elif hasattr(attack, "act_batch"):
            a = attack.act_batch(obs)
        else:
            a = attack(core.time.copy(), N)
        out = game.step(a, on_step=record)
        team_return += out["team_reward"]
        obs = out["obs"]
        done |= out["terminated"] | out["truncated"]
    t = np.arange(T + 1) * sc.control_dt
    y_r = sc.reference.derivatives(t, sc.order)[:, 0]
    y = rec.output
    m = compute_all(t, y - y_r, y, rec.u_commanded, rec.u_applied,
                    diverged=~rec.divergence.alive, t_u=t[:-1], dt=sc.control_dt)  # fmt: skip
    out = {k[5:]: np.asarray(v, float) for k, v in m.items() if k.startswith("team_")}
    out["diverged"] = np.asarray(m["diverged"], bool)
    out["jam_share"] = jammed / T
    out["team_return"] = team_return
    return out


__all__ = ["run_attack"]
