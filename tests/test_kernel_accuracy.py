"""Integration accuracy against an independent reference (docs/model.md §1-3).

The right-hand sides below are written from docs/model.md directly (not from the package):

    ẋ_i1 = x_i2 + x_i1 sin(3 x_i1)
    ẋ_i2 = x_i2 cos(x_i2) + ρ_i(x_i, t)·(d_i·u_i) + ζ_i(t)        (u_i held over the step)

and integrated with ``scipy.integrate.solve_ivp(method="DOP853", rtol=1e-10, atol=1e-12)``.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import mas_envs
from mas_envs import BatchedCore, make_scenario
from tests.helpers import leader

N = 4
IDX = np.arange(1, N + 1)  # follower index i = 1..N (paper: m_i = i)
TIGHT = dict(method="DOP853", rtol=1e-10, atol=1e-12)


# --------------------------------------------------------------------------- model (docs/model.md)
def f1(x1):
    return x1 * np.sin(3.0 * x1)


def f2(x2):
    return x2 * np.cos(x2)


def df1(x1):
    return np.sin(3.0 * x1) + 3.0 * x1 * np.cos(3.0 * x1)


def rho_paper(x1, t):
    return 1.0 + 0.3 * np.sin(x1 + IDX * t)


def zeta_paper(t):
    return 0.15 * np.cos(1.5 * t)


def rho_severe(x1, t):
    return np.where((t >= 5.0) & np.isin(IDX, (1, 3)), 0.4, 1.0)


def zeta_severe(t):
    return 0.5 if t >= 8.0 else 0.0


def make_rhs(u, rho, zeta, d=1.0):
    """Right-hand side of all N followers, state flattened as (x_11, x_12, x_21, ...)."""

    def rhs(t, y):
        x = y.reshape(N, 2)
        x1, x2 = x[:, 0], x[:, 1]
        u_app = rho(x1, t) * (d * u) + zeta(t)
        return np.stack([x2 + f1(x1), f2(x2) + u_app], axis=1).ravel()

    return rhs


def reference_step(x0, t0, dt, u, rho, zeta, d=1.0):
    sol = solve_ivp(make_rhs(u, rho, zeta, d), (t0, t0 + dt), x0.ravel(), **TIGHT)
    assert sol.success
    return sol.y[:, -1].reshape(N, 2)


# --------------------------------------------------------------------------- helpers
def core_step_from(core: BatchedCore, states: np.ndarray, steps: np.ndarray, u: np.ndarray):
    """One core step where env e starts at ``states[e]`` at time ``steps[e]·Δ``."""
    core.reset(seeds=0)
    core.x = np.array(states, float)
    core.steps[:] = steps
    return core.step(u)


def random_cases(n_env, seed, step_choices):
    rng = np.random.default_rng(seed)
    states = np.stack([rng.uniform([-1.5, -1.5], [1.5, 1.5], size=(N, 2)) for _ in range(n_env)])
    steps = rng.choice(step_choices, size=n_env)
    u = rng.uniform(-50.0, 50.0, size=(n_env, N))
    return states, steps, u


# step indices (×Δ = 0.01 s): t = 0, inside the deception window 10-18 s and beyond it
PAPER_STEPS = np.array([0, 1, 137, 999, 1000, 1234, 1500, 1799, 1800, 1999])


@pytest.mark.parametrize("n_env", [len(PAPER_STEPS), 20])  # serial and parallel kernel builds
def test_one_step_paper_fault_attack_matches_scipy(n_env):
    sc = make_scenario("paper-fault-attack")
    core = BatchedCore(sc, n_env)
    states, steps, u = random_cases(n_env, 1 + n_env, PAPER_STEPS)
    if n_env == len(PAPER_STEPS):
        steps = PAPER_STEPS  # every listed time once
    res = core_step_from(core, states, steps, u)
    for e in range(n_env):
        t0 = steps[e] * sc.control_dt
        ref = reference_step(states[e], t0, sc.control_dt, u[e], rho_paper, zeta_paper)
        np.testing.assert_allclose(res.state[e], ref, rtol=0, atol=1e-8, err_msg=f"t0={t0}")
        # the reported fault signals at the step start are the paper's ρ and ζ
        np.testing.assert_allclose(res.signals[e, :, 0], rho_paper(states[e, :, 0], t0), atol=1e-12)
        np.testing.assert_allclose(res.signals[e, :, 1], zeta_paper(t0), atol=1e-12)
        np.testing.assert_allclose(
            res.u_applied[e],
            rho_paper(states[e, :, 0], t0) * u[e] + zeta_paper(t0),
            atol=1e-10,
        )
    # the commanded input is not clipped in this range and is reported unchanged
    np.testing.assert_array_equal(res.u_commanded, u)


def test_one_step_matches_scipy_at_large_state_and_paper_setting():
    """Near the divergence threshold and with the paper's own Δ = h = 0.001."""
    for sc in (
        make_scenario("paper-fault-attack"),
        make_scenario("paper-fault-attack", control_dt=0.001, sim_dt=0.001, integrator="rk4"),
    ):
        core = BatchedCore(sc, 3)
        states = np.array(
            [
                [[3.0, -2.0], [-4.0, 5.0], [2.5, 2.5], [-0.1, 0.0]],
                [[0.0, 0.0]] * 4,
                [[1.0, -1.0], [-1.0, 1.0], [0.5, 0.5], [-0.5, -0.5]],
            ]
        )
        steps = np.array([1100, 0, 1600]) * (10 if sc.control_dt == 0.001 else 1)
        u = np.array([[50.0, -50.0, 20.0, 0.0], [0.0] * 4, [-7.0, 3.0, 11.0, -49.0]])
        res = core_step_from(core, states, steps, u)
        for e in range(3):
            t0 = steps[e] * sc.control_dt
            ref = reference_step(states[e], t0, sc.control_dt, u[e], rho_paper, zeta_paper)
            np.testing.assert_allclose(res.state[e], ref, rtol=0, atol=1e-8)


def test_one_step_severe_fault_matches_scipy():
    sc = make_scenario("severe-fault")
    # steps fully before, at and after the onsets (ρ at t = 5 s, ζ at t = 8 s), none ending on one
    steps = np.array([0, 250, 500, 501, 650, 800, 801, 1200, 1999])
    core = BatchedCore(sc, len(steps))
    states, _, u = random_cases(len(steps), 7, steps)
    res = core_step_from(core, states, steps, u)
    for e in range(len(steps)):
        t0 = steps[e] * sc.control_dt
        ref = reference_step(states[e], t0, sc.control_dt, u[e], rho_severe, zeta_severe)
        np.testing.assert_allclose(res.state[e], ref, rtol=0, atol=1e-8, err_msg=f"t0={t0}")
        np.testing.assert_allclose(res.signals[e, :, 0], rho_severe(states[e, :, 0], t0))
        assert res.signals[e, 0, 1] == zeta_severe(t0)


def test_step_ending_exactly_at_onset_matches_scipy():
    sc = make_scenario("severe-fault")
    steps = np.array([499, 799])  # [4.99, 5.00] and [7.99, 8.00]: entirely before the onsets
    core = BatchedCore(sc, 2)
    states = np.full((2, N, 2), 0.2)
    u = np.full((2, N), 40.0)
    res = core_step_from(core, states, steps, u)
    for e in range(2):
        t0 = steps[e] * sc.control_dt
        ref = reference_step(states[e], t0, sc.control_dt, u[e], rho_severe, zeta_severe)
        np.testing.assert_allclose(res.state[e], ref, rtol=0, atol=1e-8, err_msg=f"t0={t0}")


def test_one_step_reversed_direction_matches_scipy():
    sc = make_scenario("reversed-direction")
    core = BatchedCore(sc, 6)
    states, steps, u = random_cases(6, 11, PAPER_STEPS)
    res = core_step_from(core, states, steps, u)
    for e in range(6):
        t0 = steps[e] * sc.control_dt
        ref = reference_step(states[e], t0, sc.control_dt, u[e], rho_paper, zeta_paper, d=-1.0)
        np.testing.assert_allclose(res.state[e], ref, rtol=0, atol=1e-8)
        np.testing.assert_array_equal(res.signals[e, :, 2], -1.0)  # d_i reported
    # sanity: the sign really matters (the d = +1 solution is far away)
    t0 = steps[0] * sc.control_dt
    wrong = reference_step(states[0], t0, sc.control_dt, u[0], rho_paper, zeta_paper, d=1.0)
    assert np.abs(res.state[0] - wrong).max() > 1e-3


def test_euler_matches_own_explicit_euler_loop():
    sc = make_scenario("paper-fault-attack", integrator="euler", sim_dt=0.0025)
    core = BatchedCore(sc, 5)
    states, steps, u = random_cases(5, 3, PAPER_STEPS)
    res = core_step_from(core, states, steps, u)
    h = sc.sim_dt
    for e in range(5):
        x = states[e].copy()
        t0 = steps[e] * sc.control_dt
        for s in range(sc.substeps):
            t = t0 + s * h
            x = x + h * make_rhs(u[e], rho_paper, zeta_paper)(t, x.ravel()).reshape(N, 2)
        np.testing.assert_allclose(res.state[e], x, rtol=0, atol=1e-12)
        # and Euler is first order: measurably different from the exact solution
        exact = reference_step(states[e], t0, sc.control_dt, u[e], rho_paper, zeta_paper)
        assert np.abs(res.state[e] - exact).max() > 1e-7


@pytest.mark.parametrize(
    ("integrator", "steps", "ratio_range"),
    [("rk4", (0.01, 0.005), (10.0, 25.0)), ("rk6", (0.02, 0.01), (40.0, 100.0))],
)
def test_order_in_sim_dt(integrator, steps, ratio_range):
    """Halving h divides the one-step error by ~2^4 (RK4) or ~2^6 (RK6): checks the stage
    times, the stage matrix and the weights of each tableau."""
    errs = []
    x0 = np.array([[1.2, -0.8], [-1.1, 0.9], [0.7, 1.3], [-0.4, -1.2]])
    u = np.array([[45.0, -40.0, 30.0, -35.0]])
    for h in steps:
        sc = make_scenario("paper-fault-attack", control_dt=0.04, sim_dt=h, integrator=integrator)
        core = BatchedCore(sc, 1)
        res = core_step_from(core, x0[None], np.array([25]), u)
        ref = reference_step(x0, 25 * 0.04, 0.04, u[0], rho_paper, zeta_paper)
        errs.append(np.abs(res.state[0] - ref).max())
    ratio = errs[0] / errs[1]
    assert ratio_range[0] < ratio < ratio_range[1], (errs, ratio)


# --------------------------------------------------------------------------- closed loop
K1, K2 = 4.0, 4.0


def feedback(x, yr):
    """Feedback linearisation of the known nominal plant on the TRUE state (docs/model.md §1):
    z1 = x1 - y_r, z2 = x2 + f1(x1) - ẏ_r,
    u = -f2(x2) - f1'(x1)(x2 + f1(x1)) + ÿ_r - K1 z1 - K2 z2 (faults treated as uncertainty)."""
    x1, x2 = x[:, 0], x[:, 1]
    z1 = x1 - yr[0]
    z2 = x2 + f1(x1) - yr[1]
    return -f2(x2) - df1(x1) * (x2 + f1(x1)) + yr[2] - K1 * z1 - K2 * z2


@pytest.mark.slow
def test_closed_loop_20s_matches_scipy():
    sc = make_scenario("paper-fault-attack")
    core = BatchedCore(sc, 1)
    core.reset(seeds=0)
    dt = sc.control_dt
    x_core = core.x[0].copy()
    x_ref = x_core.copy()
    worst = 0.0
    max_u = 0.0
    for k in range(sc.max_steps):
        t0 = k * dt
        u_core = feedback(x_core, leader(t0))
        res = core.step(u_core[None])
        x_core = res.state[0]
        u_ref = feedback(x_ref, leader(t0))
        x_ref = reference_step(x_ref, t0, dt, u_ref, rho_paper, zeta_paper)
        worst = max(worst, np.abs(x_core - x_ref).max())
        max_u = max(max_u, np.abs(u_core).max())
        assert not res.terminated[0]
    assert res.truncated[0] and res.time[0] == pytest.approx(20.0)
    assert max_u < sc.u_max  # never clipped, so the two loops see the same inputs
    assert worst < 1e-6, worst
    # the loop really tracks (so the comparison is over a meaningful trajectory)
    assert np.abs(x_core[:, 0] - leader(20.0)[0]).max() < 0.1


# --------------------------------------------------------------------------- references
REFERENCES = [
    {"kind": "cosine"},
    {"kind": "cosine", "amplitude": 1.3, "freq": 2.1, "phase": 0.4, "offset": -0.2},
    {
        "kind": "sines",
        "amplitudes": [0.5, 0.2, 0.1],
        "freqs": [0.5, 1.3, 3.0],
        "phases": [0.0, 1.0, -2.0],
    },
    {"kind": "step", "amplitude": 0.7, "offset": 0.1, "step_time": 2.0},
    {"kind": "constant", "offset": 0.35},
]


@pytest.mark.parametrize("ref", REFERENCES, ids=lambda r: r["kind"])
def test_reference_derivatives_match_finite_differences(ref):
    sc = make_scenario("paper-nominal", reference=ref)
    order = 4
    t = np.array([0.0, 0.37, 1.5, 3.3, 7.77, 12.0, 19.9])
    t = t[np.abs(t - 2.0) > 0.01]  # away from the step discontinuity
    d = 1e-4
    y = sc.reference.derivatives(t, order)
    yp = sc.reference.derivatives(t + d, order)
    ym = sc.reference.derivatives(t - d, order)
    assert y.shape == (len(t), order + 1)
    fd = (yp[:, :-1] - ym[:, :-1]) / (2 * d)
    scale = 1.0 + np.abs(y[:, 1:])
    np.testing.assert_allclose(fd / scale, y[:, 1:] / scale, rtol=0, atol=1e-6)


def test_reference_values_are_the_documented_formulas():
    t = np.linspace(0, 20, 41)
    y = make_scenario("paper-nominal").reference.derivatives(t, 3)
    w = 0.5
    np.testing.assert_allclose(y[:, 0], 0.5 * np.cos(w * t), atol=1e-14)
    np.testing.assert_allclose(y[:, 1], -0.5 * w * np.sin(w * t), atol=1e-14)
    np.testing.assert_allclose(y[:, 2], -0.5 * w**2 * np.cos(w * t), atol=1e-14)
    np.testing.assert_allclose(y[:, 3], 0.5 * w**3 * np.sin(w * t), atol=1e-14)

    sines = make_scenario("paper-nominal", reference=REFERENCES[2]).reference.derivatives(t, 1)
    a, f, p = np.array([0.5, 0.2, 0.1]), np.array([0.5, 1.3, 3.0]), np.array([0.0, 1.0, -2.0])
    np.testing.assert_allclose(sines[:, 0], (a * np.sin(f * t[:, None] + p)).sum(1), atol=1e-13)
    np.testing.assert_allclose(sines[:, 1], (a * f * np.cos(f * t[:, None] + p)).sum(1), atol=1e-13)

    step = make_scenario("paper-nominal", reference=REFERENCES[3]).reference.derivatives(t, 2)
    np.testing.assert_allclose(step[:, 0], np.where(t >= 2.0, 0.8, 0.1), atol=1e-15)
    np.testing.assert_array_equal(step[:, 1:], 0.0)

    const = make_scenario("paper-nominal", reference=REFERENCES[4]).reference.derivatives(t, 2)
    np.testing.assert_array_equal(const[:, 0], 0.35)
    np.testing.assert_array_equal(const[:, 1:], 0.0)


def test_core_reference_is_what_the_env_observes():
    env = mas_envs.parallel_env("paper-nominal")
    obs, _ = env.reset(seed=0)
    lay = env.observation_layout
    np.testing.assert_allclose(obs["follower_1"][lay["ref"]], leader(0.0), atol=1e-7)
