"""The vectorised kernel (structure of arrays, fast sin/cos) against a scalar kernel
(tests/reference_kernel.py, libm sin/cos) on every preset, over a block boundary, with the
Euler integrator and with a state far outside the fast sin/cos range."""

from __future__ import annotations

import numpy as np
import pytest

import mas_envs
from mas_envs.batched import BatchedCore
from mas_envs.core import kernel, kernel_params
from mas_envs.core.tableau import method_code
from tests import reference_kernel as ref
from tests.conftest import ROOT


def _both(core: BatchedCore, x, u, t0, active):
    sc = core.scenario
    method = method_code(sc.integrator)
    E, N, m = x.shape
    out_ref, sig_ref = np.empty_like(x), np.empty((E, N, 5))
    ref.control_step_serial(x, u, t0, sc.sim_dt, sc.substeps, method, core.codes, core.params,
                            core.dist, core.gain, core.bias, core.chgain, core.inj, active,
                            out_ref, sig_ref)  # fmt: skip
    p = kernel_params.make_params(core.codes, core.params, core.dist, core.gain, core.bias, core.chgain,
                           core.inj, sc.duration)  # fmt: skip
    xs, sig = kernel.control_step(x, u, t0, sc.sim_dt, sc.substeps, method, p, active)
    return (out_ref, sig_ref), (xs, sig)


def _each_env_alone(core: BatchedCore, x, u, t0, active):
    """The block kernel run on each env of ``core`` as a batch of one (its own rows and slot
    layout): ``(x_new, signals)`` stacked over the envs."""
    sc = core.scenario
    meth = method_code(sc.integrator)
    out = []
    for e in range(x.shape[0]):
        one = slice(e, e + 1)
        p = kernel_params.make_params(core.codes, core.params, core.dist, core.gain[one],
                                      core.bias[one], core.chgain[one], core.inj[one],
                                      t_max=sc.duration + sc.control_dt)  # fmt: skip
        out.append(kernel.control_step(x[one], u[one], t0[one], sc.sim_dt, sc.substeps, meth, p,
                                       active[one]))  # fmt: skip
    return np.concatenate([a for a, _ in out]), np.concatenate([s for _, s in out])


#: the default (one RK6 step per control step) and RK4 at h = 2.5 ms (four substeps)
SETTINGS = [{}, {"integrator": "rk4", "sim_dt": 0.0025}]


@pytest.mark.parametrize("preset", mas_envs.list_scenarios())
@pytest.mark.parametrize("n_env", [3, kernel.BLOCK + 5])  # one partial block; two blocks
@pytest.mark.parametrize("setting", SETTINGS, ids=["rk6-default", "rk4-2.5ms"])
def test_new_kernel_equals_the_reference_kernel(preset, n_env, setting):
    sc = mas_envs.make_scenario(preset, random_init=True, **setting)
    core = BatchedCore(sc, n_env)
    core.reset(seeds=7)
    rng = np.random.default_rng(0)
    x = rng.uniform(-3, 3, core.x.shape)
    u = rng.uniform(-50, 50, (n_env, sc.n_agents))
    t0 = rng.uniform(0, 19.9, n_env).round(2)  # control instants, around every window
    t0[:2] = (10.0 - sc.control_dt, 10.0)  # a step ending exactly at an onset, one starting there
    active = rng.random(n_env) < 0.9
    (x_ref, s_ref), (x_new, s_new) = _both(core, x, u, t0, active)
    np.testing.assert_allclose(x_new, x_ref, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(s_new, s_ref, rtol=1e-13, atol=1e-14)
    np.testing.assert_array_equal(x_new[~active], x[~active])  # frozen envs are copied


def test_euler_integrator_matches_too():
    sc = mas_envs.make_scenario("severe-fault", integrator="euler", sim_dt=0.0025)
    core = BatchedCore(sc, 4)
    core.reset(seeds=1)
    rng = np.random.default_rng(1)
    x, u = rng.uniform(-2, 2, core.x.shape), rng.uniform(-50, 50, (4, 4))
    (x_ref, s_ref), (x_new, s_new) = _both(core, x, u, np.full(4, 4.99), np.ones(4, bool))
    np.testing.assert_allclose(x_new, x_ref, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(s_new, s_ref, rtol=1e-13, atol=1e-14)


def test_states_beyond_the_fast_range_fall_back_to_libm():
    """A diverged state of 1e9 (sin argument 3e9, past FAST_RANGE): that block integrates with
    libm, so it still equals the reference kernel — and the other envs are unaffected."""
    sc = mas_envs.make_scenario("paper-fault-attack")
    core = BatchedCore(sc, 3)
    core.reset(seeds=0)
    x = core.x.copy()
    x[1, 2, 0] = 1e9
    u = np.zeros((3, 4))
    (x_ref, _), (x_new, _) = _both(core, x, u, np.zeros(3), np.ones(3, bool))
    np.testing.assert_allclose(x_new, x_ref, rtol=1e-12)


@pytest.mark.parametrize("preset", mas_envs.list_scenarios())
def test_one_step_matches_solve_ivp_on_every_preset(preset):
    """One control step of every preset against solve_ivp(DOP853, rtol 1e-10) on a numpy
    right-hand side built from the same term tables (benchmarks/accuracy.py's ScipyCore)."""
    import importlib.util

    pytest.importorskip("scipy")
    path = ROOT / "benchmarks" / "accuracy.py"
    spec = importlib.util.spec_from_file_location("mas_accuracy", path)
    acc = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(acc)
    sc = mas_envs.make_scenario(preset, random_init=True)
    fast, slow = BatchedCore(sc, 3), acc.ScipyCore(sc, 3)
    for core in (fast, slow):
        core.reset(seeds=[4, 5, 6])
        core.steps[:] = [0, 499, 999]  # t = 0, 4.99 (a step ending at an onset), 9.99
    u = np.random.default_rng(2).uniform(-40, 40, (3, sc.n_agents))
    a, b = fast.step(u), slow.step(u)
    np.testing.assert_allclose(a.state, b.state, rtol=0, atol=1e-8)
    np.testing.assert_allclose(a.signals, b.signals, rtol=0, atol=1e-12)


@pytest.mark.parametrize("preset", mas_envs.list_scenarios())
def test_an_env_alone_gets_the_bits_it_gets_in_a_batch(preset):
    """Each env of a batch of 3 (one of them frozen), integrated as a batch of one, gives the
    batch's results bit for bit (so a ParallelEnv equals its env in any batch)."""
    sc = mas_envs.make_scenario(preset, random_init=True)
    core = BatchedCore(sc, 3)
    core.reset(seeds=[1, 2, 3])
    core._integrate(np.zeros((3, sc.n_agents)), core.time, np.ones(3, bool))  # builds params
    rng = np.random.default_rng(3)
    x = rng.uniform(-3, 3, core.x.shape)
    u = rng.uniform(-50, 50, (3, sc.n_agents))
    t0 = np.array([0.0, 4.99, 9.99])
    active = np.array([True, False, True])
    p = core._kparams
    meth = method_code(sc.integrator)
    xs, sig = kernel.control_step(x, u, t0, sc.sim_dt, sc.substeps, meth, p, active)
    x2, sig2 = _each_env_alone(core, x, u, t0, active)
    np.testing.assert_array_equal(x2, xs)
    np.testing.assert_array_equal(sig2, sig)


def _mixed_scenario():
    """Followers of three structures: the default plant, follower 2 with its own terms (a
    cubic, a tanh and a linear term), and a disturbance on followers 3 and 4 only; faults on
    followers 1 and 3; order 3."""
    from mas_envs.core.plant import AgentPlant, Disturbance, PlantConfig, PlantTerm

    f = ((PlantTerm("x_sin", 1.0, 3.0, 1),), (PlantTerm("x_cos", 0.5, 1.0, 2),),
         (PlantTerm("sin", 0.3, 2.0, 3),))  # fmt: skip
    own = ((PlantTerm("cubic", -0.2, 1.0, 1),), (PlantTerm("tanh", 0.4, 2.0, 2),),
           (PlantTerm("linear", -1.0, 1.0, 3),))  # fmt: skip
    plant = PlantConfig(order=3, f=f, heterogeneous=(AgentPlant(agent=2, f=own),),
                        disturbances=(Disturbance(state=3, amplitude=0.2, freq=2.0,
                                                  agents=(3, 4)),))  # fmt: skip
    return mas_envs.make_scenario(
        "severe-fault", plant=plant, random_init=True,
        **{"initial_state.values": [[0.1 * (i + 1), 0.0, -0.1] for i in range(4)]},
    )  # fmt: skip


def test_followers_are_grouped_by_structure():
    """The block kernel's vector axis runs over every follower of a group (same term kinds and
    inputs, disturbances and fault slots in use): the groups and their slots."""
    core = BatchedCore(_mixed_scenario(), 5)
    core.reset(seeds=0)
    p = core._params().slots
    # follower 1: the default plant and a fault (severe-fault's loss of effectiveness is on
    # followers 1 and 3); 2: its own plant; 3: the fault and the disturbance; 4: the disturbance
    on = kernel_params.slots_in_use(core.gain, core.bias, core.chgain, core.inj)
    assert kernel_params.groups(core.codes, core.params, core.dist, on) == [[0], [1], [2], [3]]
    assert p.blocks.tolist() == [[0, 0, 5], [1, 5, 5], [2, 10, 5], [3, 15, 5]]
    paper = BatchedCore(mas_envs.make_scenario("severe-fault"), 70)
    paper.reset(seeds=0)
    q = paper._params().slots
    on = kernel_params.slots_in_use(paper.gain, paper.bias, paper.chgain, paper.inj)
    assert kernel_params.groups(paper.codes, paper.params, paper.dist, on) == [[0, 2], [1, 3]]
    assert q.blocks.tolist() == [[0, 0, 140], [1, 140, 140]]
    np.testing.assert_array_equal(q.slot_agent[:140], np.repeat([0, 2], 70))
    np.testing.assert_array_equal(q.slot_env[:140], np.tile(np.arange(70), 2))


@pytest.mark.parametrize("n_env", [3, kernel.BLOCK // 2 + 3])  # one block; blocks across followers
@pytest.mark.parametrize("preset", ["mixed", "severe-fault", "randomized"])
def test_the_slot_layout_gives_the_bits_of_each_env_alone(preset, n_env):
    """Heterogeneous followers in groups, blocks that span followers and end inside one: the
    batch against each of its envs integrated as a batch of one, bit for bit, and against the
    reference kernel."""
    sc = (
        _mixed_scenario() if preset == "mixed" else mas_envs.make_scenario(preset, random_init=True)
    )
    core = BatchedCore(sc, n_env)
    core.reset(seeds=list(range(n_env)))
    p = core._params()
    rng = np.random.default_rng(4)
    x = rng.uniform(-2, 2, core.x.shape)
    u = rng.uniform(-50, 50, (n_env, sc.n_agents))
    t0 = rng.uniform(0, 19.9, n_env).round(2)
    active = rng.random(n_env) < 0.8
    meth = method_code(sc.integrator)
    xs, sig = kernel.control_step(x, u, t0, sc.sim_dt, sc.substeps, meth, p, active)
    x2, sig2 = _each_env_alone(core, x, u, t0, active)
    np.testing.assert_array_equal(xs, x2)
    np.testing.assert_array_equal(sig, sig2)
    (x_ref, s_ref), _ = _both(core, x, u, t0, active)
    np.testing.assert_allclose(xs, x_ref, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(sig, s_ref, rtol=1e-13, atol=1e-14)


def test_a_reused_slot_layout_is_the_one_a_fresh_build_gives():
    """make_params reuses a core's slot layouts (``layouts``) across resets: the result equals
    a fresh build, also when the rows change which slots are in use (a fault switched off on
    one follower merges two groups), and the layout of the first rows is not returned for the
    second."""
    from mas_envs.core.faults import GAIN_NEUTRAL

    core = BatchedCore(_mixed_scenario(), 6)
    core.reset(seeds=0)
    args = (core.codes, core.params, core.dist)
    gain = core.gain.copy()
    off = gain.copy()
    off[:, 2] = GAIN_NEUTRAL  # follower 3's fault off in every env: it joins follower 4's group
    layouts: dict = {}
    for rows in (gain, off, gain):
        fresh = kernel_params.make_params(*args, rows, core.bias, core.chgain, core.inj, 20.0)
        reused = kernel_params.make_params(*args, rows, core.bias, core.chgain, core.inj, 20.0,
                                           layouts=layouts)  # fmt: skip
        for name, a in fresh.slots._asdict().items():
            np.testing.assert_array_equal(a, getattr(reused.slots, name), err_msg=name)
    assert len(layouts) == 2
    assert (
        len(kernel_params.make_params(*args, off, core.bias, core.chgain, core.inj).slots.blocks)
        == 3
    )
