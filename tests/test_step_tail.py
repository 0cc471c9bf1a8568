"""The compiled tail of a step (mas_envs/core/step_tail.py) against the step written out with
the separate functions (reward, network delivery, sensor deception, observation assembly),
numpy call by numpy call as the core computed it before: the same bits for every field of
every step, with DoS in both modes, frozen envs, held steps and steps past the episode's end."""

from __future__ import annotations

import numpy as np
import pytest

import mas_envs
from mas_envs.batched import SIG_U_APPLIED, BatchedCore, StepResult
from mas_envs.core import jit
from mas_envs.core.reward import step_reward
from mas_envs.core.step_tail import TAIL_RUN


class SeparateCallsCore(BatchedCore):
    """A core whose step calls each part on its own (the oracle)."""

    def step(self, u, advance=None):
        sc = self.scenario
        u = np.asarray(u, dtype=float).reshape(self.n_envs, self.n_agents).clip(-sc.u_max, sc.u_max)
        live = self._active if advance is None else self._active & advance
        x_new, sig = self._integrate(u, self.steps * sc.control_dt, live)
        self.x = x_new
        self.steps += live
        t = self.steps * sc.control_dt
        ref = self.reference(t, self.steps)
        e_true, r, new_div = step_reward(
            self._reward, x_new, ref[:, 0], u, self.u_prev, live, self.steps
        )
        self.diverged |= new_div
        self._active = ~self.diverged
        if advance is None:
            self.u_prev = u / sc.u_max
        else:
            self.u_prev = np.where(advance[:, None], u / sc.u_max, self.u_prev)
        obs, gamma, inj = self._observe(t, ref)
        return StepResult(
            obs=obs, reward=r, terminated=self.diverged.copy(),
            truncated=(self.steps >= sc.max_steps) & ~self.diverged,
            diverged=self.diverged.copy(), time=t, state=x_new, tracking_error=e_true,
            u_commanded=u, u_applied=sig[..., SIG_U_APPLIED].copy(), signals=sig,
            gamma=gamma, injection=inj, steps_taken=live.astype(np.int64),
        )  # fmt: skip


FIELDS = ("obs", "reward", "terminated", "truncated", "diverged", "time", "state",
          "tracking_error", "u_commanded", "u_applied", "signals", "gamma", "injection",
          "steps_taken")  # fmt: skip
SCENARIOS = [
    ("paper-fault-attack", {}),  # global, sensor deception
    ("direction-switch", {}),  # global, no sensor attack
    ("paper-fault-attack", {"attacks.dos": {"duty_cycle": 0.5, "mean_duration": 0.05}}),
    ("dos", {}),  # graph mode under DoS: the observation outside the compiled tail
]


@pytest.mark.parametrize("n_envs", [1, 9, 600])  # 600: the threaded tail, in three runs
@pytest.mark.parametrize(("name", "overrides"), SCENARIOS)
def test_compiled_tail_gives_the_bits_of_the_separate_calls(name, overrides, n_envs):
    assert (n_envs >= jit.PARALLEL_MIN_ENVS) == (n_envs == 600) and 600 > 2 * TAIL_RUN
    sc = mas_envs.make_scenario(name, **overrides)
    cores = [cls(sc, n_envs) for cls in (BatchedCore, SeparateCallsCore)]
    for core in cores:
        core.reset(seeds=list(range(n_envs)))
    rng = np.random.default_rng(3)
    for k in range(120):
        u = rng.uniform(-60.0, 60.0, (n_envs, sc.n_agents))
        u[: n_envs // 3] = 50.0  # a third of the envs pushed to diverge (and freeze)
        adv = rng.random(n_envs) < 0.7 if k % 5 == 2 else None
        if k == 80:  # past the episode's end: the reference grid is extended
            for core in cores:
                core.steps[:] = sc.max_steps - 1
        results = [core.step_held(u, 3, adv) if k % 9 == 4 else core.step(u, adv) for core in cores]
        for field in FIELDS:
            a, b = (np.asarray(getattr(r, field)) for r in results)
            assert a.dtype == b.dtype and a.shape == b.shape, field
            np.testing.assert_array_equal(a, b, err_msg=f"step {k}: {field}")
        for attr in ("u_prev", "steps", "diverged", "_active"):
            np.testing.assert_array_equal(*(getattr(c, attr) for c in cores), err_msg=attr)
        np.testing.assert_array_equal(*(c.network.leader for c in cores))
        np.testing.assert_array_equal(*(np.asarray(c.network.fresh) for c in cores))
    assert cores[0].diverged.any() or n_envs == 1


def test_compiling_the_step_tail_leaves_the_core_as_it_was():
    """compile_step_tail runs the tail on copies of what it changes in place: the next step
    is the step an untouched core takes, bit for bit."""
    sc = mas_envs.make_scenario("paper-fault-attack", random_init=True)
    a, b = BatchedCore(sc, 3), BatchedCore(sc, 3)
    a.reset(seeds=[0, 1, 2])
    b.reset(seeds=[0, 1, 2])
    u = np.full((3, sc.n_agents), 3.0)
    a.step(u)
    b.step(u)
    a.compile_step_tail()
    ra, rb = a.step(u), b.step(u)
    for name in ("obs", "reward", "state", "time", "tracking_error"):
        assert np.array_equal(getattr(ra, name), getattr(rb, name)), name
    assert np.array_equal(a.steps, b.steps) and np.array_equal(a.network.leader, b.network.leader)
    with pytest.raises(RuntimeError, match="before reset"):
        BatchedCore(sc, 1).compile_step_tail()
