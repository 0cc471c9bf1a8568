"""Does an off-policy run's critic know what one decision's action is worth? (docs/offpolicy.md,
"Why plain SAC and TD3 do not track"; the full table: docs/negative-results/learning.md, "What
the critics know".)

For decisions k of one episode of the run's policy π (``paper-fault-attack``, random initial
state, evaluation seed 1000; every ~0.2 s from 2 s on), the *true* one-decision advantage of
PPO's action: the return G (discounted per decision by the run's γ, per follower) of the same
episode with PPO's action at decision k and π's before and after, minus π's own, from k on.
Beside it the critic's estimate of the same thing, ``min Q(s_k, a_PPO) − min Q(s_k, a_π)``. A
critic that guides its actor well has estimates correlated with the true values. With
``--step U`` the swapped action is π's moved by U (in u) towards PPO's instead: the local slope
that an actor's gradient follows. With ``--noise-seeds N`` π continues with its own stochastic
actions (SAC's critic values that policy), the same noise with and without the swap, and the
true advantage is the mean over N noise seeds.

    python research/offpolicy_critic_check.py RUN_DIR [RUN_DIR ...] [--ppo PPO_RUN] [--out F.json]

(``--ppo`` defaults to the committed ``examples/runs/ppo-randomized-s0``.)

Deterministic (no sampling); about 15 s for a TD3 run (a decision every 0.1 s) and 50 s for a
SAC run (every 0.02 s) on one core.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import torch

import mas_envs
from training.policy import load_policy


def min_q(critic, obs, actions):
    """The minimum over a critic's Q-networks (the Q that SAC's and TD3's actors maximise)."""
    return torch.cat(critic(obs, actions), 1).min(1, keepdim=True).values


def episode(env, pol, ppo, n_dec: int, deviate=None, step=None, noise_seed=None):
    """Rewards (decisions × followers) of one episode of ``pol``; at decision ``deviate`` the
    action is PPO's (or, with ``step``, π's moved by ``step``, in units of u_max, towards PPO's).
    With ``noise_seed`` π acts stochastically, its noise drawn from that torch seed (the same
    draws with and without the deviation: common random numbers). Returns the rewards and
    (observation, π's action, the action taken) there."""
    agents = env.possible_agents
    obs, _ = env.reset(seed=1000)
    if noise_seed is not None:
        torch.manual_seed(noise_seed)
    rewards, at = [], None
    for k in range(n_dec):
        o = np.stack([obs[a] for a in agents])[None]
        if noise_seed is None:
            a = pol.act_batch(o)[0]
        else:  # π's own sample, as SAC's critic assumes of the continuation
            x = pol._normalise(o[0])
            a = np.clip(pol.model.predict(x, deterministic=False)[0].reshape(-1), -1.0, 1.0)
        if k == deviate:  # PPO's policy has no memory: asking it only here is the same
            b = ppo.act_batch(o)[0]
            if step is not None:
                b = np.clip(a + step * np.sign(b - a), -1.0, 1.0)
            at = (o[0].copy(), a.copy(), b.copy())
            a = b
        obs, r, *_ = env.step({ag: np.array([a[i]], np.float32) for i, ag in enumerate(agents)})
        rewards.append([r[ag] for ag in agents])
        if not env.agents:
            break
    return np.array(rewards), at


def check(run: str, ppo_run: str, step_u: float | None = None, noise_seeds: int = 0) -> dict:
    """The check of one run; ``step_u`` (in u) replaces PPO's action by π's moved that far
    towards it: the local slope an actor's gradient follows instead of a whole other action.
    ``noise_seeds`` > 0: π continues stochastically, and the true advantage is the mean over
    that many noise seeds (SAC's critic estimates the value of its stochastic policy)."""
    torch.set_num_threads(1)
    pol = load_policy(run, "paper-fault-attack")
    ppo = load_policy(ppo_run, "paper-fault-attack")
    sc = mas_envs.make_scenario("paper-fault-attack", random_init=True)
    cfg = pol.config
    env = mas_envs.parallel_env(sc, decision_interval=cfg.decision_interval)
    dt = cfg.decision_interval * sc.control_dt
    n_dec = int(round(sc.duration / dt))
    t_col, e_col = (sc.observation_layout[f].start for f in ("time", "error_measured"))

    def ret(r, k):  # the discounted return from decision k on, per follower
        g = r[k:]
        return (g * cfg.gamma ** np.arange(len(g))[:, None]).sum(0)

    def scaled(a):  # the critic's action: the command's share of the action bound
        return torch.as_tensor(np.clip(a / cfg.action_limit, -1, 1), dtype=torch.float32)[:, None]

    seeds = list(range(noise_seeds)) or [None]
    base = [episode(env, pol, ppo, n_dec, noise_seed=n)[0] for n in seeds]
    step = None if step_u is None else step_u / sc.u_max
    rows = []
    for k in range(int(round(2.0 / dt)), n_dec - 1, max(1, n_dec // 90)):
        true = 0.0
        for n, b in zip(seeds, base):
            r, (o, a_pi, a_ppo) = episode(env, pol, ppo, n_dec, k, step, n)
            true = true + (ret(r, k) - ret(b, k)) / len(seeds)
        x = torch.as_tensor(pol._normalise(o))
        with torch.no_grad():
            q_pi, q_ppo = (min_q(pol.model.critic, x, scaled(a)).reshape(-1).numpy()
                           for a in (a_pi, a_ppo))  # fmt: skip
        for i in range(len(o)):
            rows.append({"t": float(o[i, t_col]), "error": float(o[i, e_col]),
                         "u_pi": sc.u_max * float(a_pi[i]), "u_ppo": sc.u_max * float(a_ppo[i]),
                         "true": float(true[i]), "critic": float(q_ppo[i] - q_pi[i])})  # fmt: skip
    t = np.array([r["true"] for r in rows])
    c = np.array([r["critic"] for r in rows])
    summary = {
        "run": run, "algo": cfg.algo, "decision_s": dt, "step_u": step_u,
        "noise_seeds": noise_seeds, "pairs": len(rows),
        "true_mean": float(t.mean()), "true_std": float(t.std()), "true_positive": float(np.mean(t > 0)),
        "critic_mean": float(c.mean()), "critic_std": float(c.std()),
        "critic_positive": float(np.mean(c > 0)),
        "sign_agreement": float(np.mean(np.sign(t) == np.sign(c))),
        "correlation": float(np.corrcoef(t, c)[0, 1]),
        **gains(rows, step_u),
    }  # fmt: skip
    return {"summary": summary, "rows": rows}


def gains(rows: list[dict], step_u: float | None) -> dict:
    """The effective proportional gains at the states the check visited: the least-squares
    slope of −u against the measured error, of π's action (its sample with ``--noise-seeds``)
    and of PPO's (None with ``--step``: the swapped action is then π's moved, not PPO's)."""
    e = np.array([r["error"] for r in rows])

    def slope(key):
        return float(-np.polyfit(e, np.array([r[key] for r in rows]), 1)[0])

    return {"gain_pi": slope("u_pi"), "gain_ppo": None if step_u is not None else slope("u_ppo")}


COLUMNS = ("t", "error", "u_pi", "u_ppo", "true", "critic")


def write(results: list[dict], path: str) -> None:
    """The checks as JSON, one line per (state, follower) row (columns ``COLUMNS``)."""
    lines = ["{", f' "columns": {json.dumps(COLUMNS)},', ' "runs": [']
    for j, res in enumerate(results):
        rows = [json.dumps([round(row[c], 6) for c in COLUMNS]) for row in res["rows"]]
        lines += ['  {"summary": ' + json.dumps(res["summary"]) + ",", '   "rows": [']
        lines += [
            ",\n".join("    " + r for r in rows),
            "   ]}" + ("," if j < len(results) - 1 else ""),
        ]
    with open(path, "w") as f:
        f.write("\n".join([*lines, " ]", "}"]) + "\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--ppo", default="examples/runs/ppo-randomized-s0")
    ap.add_argument("--step", type=float, help="deviate by this much in u towards PPO's action")
    ap.add_argument("--noise-seeds", type=int, default=0,
                    help="continue with π's stochastic actions, averaged over this many seeds")  # fmt: skip
    ap.add_argument("--out")
    args = ap.parse_args()
    results = []
    for run in args.runs:
        res = check(run, args.ppo, args.step, args.noise_seeds)
        results.append(res)
        s = res["summary"]
        print(
            f"{s['run']} ({s['algo']}, a decision every {s['decision_s']:.2f} s): {s['pairs']} pairs"
        )
        what = "PPO's action" if s["step_u"] is None else f"a step of {s['step_u']:g} towards it"
        print(f"  true advantage of {what}: mean {s['true_mean']:.5f}, "
              f"std {s['true_std']:.5f}, > 0 on {s['true_positive']:.0%}")  # fmt: skip
        print(f"  the critic's estimate:          mean {s['critic_mean']:.5f}, "
              f"std {s['critic_std']:.5f}, > 0 on {s['critic_positive']:.0%}")  # fmt: skip
        print(f"  signs agree on {s['sign_agreement']:.0%}; correlation {s['correlation']:.2f}")
        ppo_gain = "" if s["gain_ppo"] is None else f", PPO's {s['gain_ppo']:.1f}"
        print(
            f"  effective gain (slope of -u on the measured error): π's {s['gain_pi']:.2f}{ppo_gain}"
        )
    if args.out:
        write(results, args.out)


if __name__ == "__main__":
    main()
