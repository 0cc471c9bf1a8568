"""``mas-envs simulate``: one episode of the ParallelEnv under a simple policy, saved."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import mas_envs
from evaluation.methods import check_controllers
from mas_envs.config.validation import check_integer


def simulate(
    scenario: str = "paper-fault-attack",
    policy: str = "zero",
    seed: int = 0,
    out_dir: str | Path = "results/simulate",
) -> dict[str, Path]:
    """Run ``policy`` (``zero``, ``random`` or any controller name) step by step on the
    ParallelEnv; write ``trajectory.npz`` (t, true states, errors, commanded/applied inputs,
    fault signals, rewards) and ``trajectory.png`` (the directory is replaced only once both
    are written). Returns the paths."""
    import controllers
    from mas_envs.files import atomic_dir, check_out_dir

    out = check_out_dir(out_dir, "simulate")
    check_integer("seed", seed, 0)
    if policy != "random":
        check_controllers([policy])  # the did-you-mean error, before anything runs
    env = mas_envs.parallel_env(scenario, render_mode="rgb_array")
    obs, infos = env.reset(seed=seed)
    agents = env.possible_agents
    if policy == "random":
        for i, a in enumerate(agents):
            env.action_space(a).seed(seed + i)
        act = lambda o: {a: env.action_space(a).sample() for a in env.agents}  # noqa: E731
    else:
        ctl = controllers.make(policy, env)
        act = ctl.act
    rec = {
        k: []
        for k in (
            "t",
            "state",
            "tracking_error",
            "u_commanded",
            "u_applied",
            "gain_fault",
            "bias_fault",
            "reward",
        )
    }
    rec["t"].append(0.0)
    rec["state"].append(np.stack([infos[a]["state"] for a in agents]))
    rec["tracking_error"].append([infos[a]["tracking_error"] for a in agents])
    while env.agents:
        obs, rew, term, trunc, infos = env.step(act(obs))
        rec["t"].append(infos[agents[0]]["time"])
        rec["state"].append(np.stack([infos[a]["state"] for a in agents]))
        for key in ("tracking_error", "u_commanded", "u_applied", "gain_fault", "bias_fault"):
            rec[key].append([infos[a][key] for a in agents])
        rec["reward"].append([rew[a] for a in agents])
    arrays = {k: np.asarray(v) for k, v in rec.items()}
    arrays["diverged"] = np.array(bool(infos[agents[0]]["diverged"]))
    import matplotlib.image

    with atomic_dir(out, "simulate") as tmp:
        np.savez_compressed(tmp / "trajectory.npz", **arrays)
        matplotlib.image.imsave(tmp / "trajectory.png", env.render())
    env.close()
    return {"trajectory": out / "trajectory.npz", "plot": out / "trajectory.png"}
