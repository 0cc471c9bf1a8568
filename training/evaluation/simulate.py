"""``mas-envs simulate``: one episode under a simple policy, saved as a :class:`Rollout`.

The episode is the one a step-by-step ParallelEnv run reset with ``seed`` produces (the same
:func:`~training.evaluation.rollout.rollout` as every evaluation); ``trajectory.npz`` reads back with
:meth:`Rollout.load <training.evaluation.rollout.Rollout.load>` and ``trajectory.png`` is the
ParallelEnv's ``render()`` of it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from gymnasium import spaces

import mas_envs
from mas_envs.config.validation import check_integer
from mas_envs.envs.render import TrajectoryRecorder, render_rgb
from mas_envs.files import atomic_dir, check_out_dir
from training.evaluation.methods import check_controllers
from training.evaluation.rollout import Rollout, rollout


class RandomPolicy:
    """Uniform random actions, drawn as the ParallelEnv's ``action_space(agent).sample()``
    with follower i's space seeded ``seed + i``."""

    name = "random"
    decision_interval = 1

    def __init__(self, n_agents: int, seed: int):
        self._spaces = [spaces.Box(-1.0, 1.0, (1,), np.float32) for _ in range(n_agents)]
        for i, space in enumerate(self._spaces):
            space.seed(seed + i)

    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        return np.stack([np.concatenate([s.sample() for s in self._spaces])] * len(obs))


def simulate(
    scenario: str = "paper-fault-attack",
    policy: str = "zero",
    seed: int = 0,
    out_dir: str | Path = "results/simulate",
) -> dict[str, Path]:
    """Run ``policy`` (``zero``, ``random`` or any controller name) for one episode; write
    ``trajectory.npz`` (a :class:`Rollout`: states, errors, measured states, commanded and
    applied inputs, fault and attack signals, rewards, the controller's estimates) and
    ``trajectory.png`` (the directory is replaced only once both are written). Returns the
    paths."""
    out = check_out_dir(out_dir, "simulate")
    check_integer("seed", seed, 0)
    if policy != "random":
        check_controllers([policy])  # the did-you-mean error, before anything runs
    sc = mas_envs.make_scenario(scenario)
    run = rollout(RandomPolicy(sc.n_agents, seed) if policy == "random" else policy, sc, [seed])
    import matplotlib.image

    with atomic_dir(out, "simulate") as tmp:
        run.save(tmp / "trajectory.npz")
        matplotlib.image.imsave(tmp / "trajectory.png", render(run, sc.name))
    return {"trajectory": out / "trajectory.npz", "plot": out / "trajectory.png"}


def render(run: Rollout, title: str, seed_index: int = 0) -> np.ndarray:
    """The ParallelEnv's ``render()`` image of one recorded episode (up to its end or
    divergence): outputs vs the leader, applied inputs."""
    n = run.diverged_step[seed_index]
    last = len(run.t) - 1 if n < 0 else int(n)
    rec = TrajectoryRecorder()
    for k in range(last + 1):
        u = None if k == 0 else run.u_applied[seed_index, :, k - 1]
        rec.add(run.t[k], run.y_r[k], run.state[seed_index, :, 0, k], u)
    return render_rgb(rec, title=f"{title}  t = {run.t[last]:.2f} s")
