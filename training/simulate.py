"""``mas-envs simulate``: one episode of the ParallelEnv under a simple policy, saved."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import mas_envs


def simulate(
    scenario: str = "paper-fault-attack",
    policy: str = "zero",
    seed: int = 0,
    out_dir: str | Path = "results/simulate",
) -> dict[str, Path]:
    """Run ``policy`` (``zero``, ``random`` or any controller name) step by step on the
    ParallelEnv; write ``trajectory.npz`` (t, true states, errors, commanded/applied inputs,
    fault signals, rewards) and ``trajectory.png``. Returns the paths."""
    env = mas_envs.parallel_env(scenario, render_mode="rgb_array")
    obs, infos = env.reset(seed=seed)
    agents = env.possible_agents
    if policy == "random":
        for i, a in enumerate(agents):
            env.action_space(a).seed(seed + i)
        act = lambda o: {a: env.action_space(a).sample() for a in env.agents}  # noqa: E731
    else:
        import controllers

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
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    arrays = {k: np.asarray(v) for k, v in rec.items()}
    arrays["diverged"] = np.array(bool(infos[agents[0]]["diverged"]))
    npz = out / "trajectory.npz"
    np.savez_compressed(npz, **arrays)
    png = out / "trajectory.png"
    import matplotlib.image

    matplotlib.image.imsave(png, env.render())
    env.close()
    return {"trajectory": npz, "plot": png}
