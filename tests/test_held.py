"""A held decision in one compiled pass (mas_envs/core/held.py) against the same hold taken
step by step (``k`` calls of ``BatchedCore.step`` with ``step_held``'s bookkeeping): the same
bits for every field, with envs that diverge, truncate or hold still inside the hold, a single
env and batches, every global-mode preset and Euler."""

from __future__ import annotations

import numpy as np
import pytest

import mas_envs
from mas_envs.batched import BatchedCore
from mas_envs.step_result import holds_in_one_pass

FIELDS = ("obs", "reward", "terminated", "truncated", "diverged", "time", "state",
          "tracking_error", "u_commanded", "u_applied", "signals", "gamma", "injection",
          "steps_taken")  # fmt: skip


class StepByStepCore(BatchedCore):
    """A core that never takes the one-pass hold (its ``step`` is its own)."""

    def step(self, u, advance=None):
        return super().step(u, advance)


def _assert_same(a, b, where):
    for field in FIELDS:
        x, y = np.asarray(getattr(a, field)), np.asarray(getattr(b, field))
        assert x.dtype == y.dtype and x.shape == y.shape, f"{where}: {field}"
        # the same bits: equal, NaN where NaN, and the same sign of zero
        np.testing.assert_array_equal(x, y, err_msg=f"{where}: {field}")
        if x.dtype.kind == "f":
            np.testing.assert_array_equal(np.signbit(x), np.signbit(y), err_msg=f"{where}: {field}")


def _run(name, n_envs, overrides, steps=40, k=7):
    sc = mas_envs.make_scenario(name, **overrides)
    fast, slow = BatchedCore(sc, n_envs), StepByStepCore(sc, n_envs)
    assert (
        holds_in_one_pass(fast, k, BatchedCore) is False
    )  # before reset: the step-by-step path's error
    for core in (fast, slow):
        core.reset(seeds=list(range(n_envs)))
    assert holds_in_one_pass(fast, k, BatchedCore) and not holds_in_one_pass(slow, k, BatchedCore)
    rng = np.random.default_rng(5)
    ended_inside = {"terminated": 0, "truncated": 0}  # envs that stopped inside a hold
    for j in range(steps):
        u = rng.uniform(-3.0, 3.0, (n_envs, sc.n_agents))
        u[: n_envs // 3] = 50.0  # a third of the envs pushed to diverge (and freeze)
        adv = rng.random(n_envs) < 0.6 if j % 4 == 1 else None
        results = [core.step_held(u, k, adv) for core in (fast, slow)]
        _assert_same(*results, f"hold {j}")
        for attr in ("x", "u_prev", "steps", "diverged", "_active"):
            np.testing.assert_array_equal(getattr(fast, attr), getattr(slow, attr), attr)
        np.testing.assert_array_equal(fast.network.leader, slow.network.leader)
        res = results[0]
        for what in ended_inside:
            ended_inside[what] += int(np.sum(getattr(res, what) & (res.steps_taken < k)))
        done = res.terminated | res.truncated
        if done.any() and j % 3 == 0:  # reset some ended envs, as a VecEnv does
            for core in (fast, slow):
                core.reset(mask=done)
    return ended_inside


GLOBAL_PRESETS = [n for n in mas_envs.list_scenarios()
                  if mas_envs.make_scenario(n).graph.mode == "global"
                  and mas_envs.make_scenario(n).attacks.dos is None]  # fmt: skip


@pytest.mark.parametrize("name", GLOBAL_PRESETS)
@pytest.mark.parametrize("n_envs", [1, 3, 12])
def test_a_held_decision_in_one_pass_gives_the_bits_of_the_step_by_step_hold(name, n_envs):
    # 40 holds of 7 steps with a 2-s episode (200 steps): envs truncate inside a hold, and
    # (under the command of +50) diverge inside one
    ended_inside = _run(name, n_envs, {"duration": 2.0})
    assert ended_inside["truncated"] > 0
    assert ended_inside["terminated"] > 0 or n_envs < 3


def test_euler_and_a_hold_that_outlasts_the_episode():
    ended_inside = _run("paper-fault-attack", 9, {"integrator": "euler", "duration": 0.5}, 20, 13)
    assert ended_inside["truncated"] > 0


def test_the_one_pass_is_not_taken_where_it_does_not_apply():
    k = 10
    cases = {
        "graph mode": mas_envs.make_scenario("paper-fault-attack", **{"graph.mode": "graph"}),
        "DoS": mas_envs.make_scenario(
            "paper-fault-attack", **{"attacks.dos": {"duty_cycle": 0.5, "mean_duration": 0.05}}
        ),
    }
    for what, sc in cases.items():
        core = BatchedCore(sc, 2)
        core.reset(seeds=[0, 1])
        assert not holds_in_one_pass(core, k, BatchedCore), what
    jammed = BatchedCore(mas_envs.make_scenario("paper-fault-attack"), 2, external=("jam",))
    jammed.reset(seeds=[0, 1])
    assert not holds_in_one_pass(jammed, k, BatchedCore)  # a jam acts between the steps
    core = BatchedCore(mas_envs.make_scenario("paper-fault-attack"), 2)
    core.reset(seeds=[0, 1])
    core.steps[:] = core.scenario.max_steps - 3  # the grid would need extending
    assert not holds_in_one_pass(core, k, BatchedCore)
    core.steps[:] = 0
    assert holds_in_one_pass(core, k, BatchedCore)


def test_a_rejected_command_changes_nothing():
    core = BatchedCore(mas_envs.make_scenario("paper-fault-attack"), 3)
    core.reset(seeds=[0, 1, 2])
    core.step_held(np.ones((3, 4)), 5)
    before = core.snapshot()
    with pytest.raises(ValueError):
        core.step_held(np.ones((2, 4)), 5)
    after = core.snapshot()
    for key in ("x", "steps", "u_prev", "diverged", "_active"):
        np.testing.assert_array_equal(before[key], after[key], key)
