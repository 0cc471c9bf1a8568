"""The compiled controller laws (controllers/_kernels.py) against independent references:
the numpy fuzzy basis, a literal transcription of docs/model.md §6.3, and themselves (serial vs
parallel build, batched vs one env at a time)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

import controllers
import mas_envs
from controllers import _basis_kernel as B
from controllers.fuzzy import FuzzyBasis
from controllers.nussbaum import DEFAULT_KAPPA_BOUND
from mas_envs.core import jit
from training.evaluation.rollout import rollout

PAPER = tuple(float(c) for c in range(-5, 6))


# --------------------------------------------------------------------------- fuzzy basis
def _kernel_phi(basis: FuzzyBasis, v: np.ndarray) -> np.ndarray:
    lo, hi = basis._clip
    return B.fuzzy_basis(
        np.ascontiguousarray(v, dtype=np.float64),
        np.array(basis.centres),
        basis._basis_sigma,
        lo,
        hi,
        basis.layout == "diagonal",
    )


@pytest.mark.parametrize(
    "centres, sigma, n, layout",
    [
        (PAPER, 1.0, 1, "grid"),
        (PAPER, 1.0, 2, "grid"),
        (PAPER, 1.0, 3, "grid"),
        ((-2.0, -0.5, 0.0, 1.5, 3.0), 0.7, 3, "grid"),
        ((-1.0, 1.0), 0.4, 4, "grid"),
        ((0.5,), 1.0, 2, "grid"),  # one set: a single rule
        (PAPER, 1.0, 2, "diagonal"),  # smc-paper's rule list
        ((-2.0, 0.0, 2.0), 0.8, 3, "diagonal"),
        # narrow sets: the recurrence's far memberships underflow towards 0, as exp's do
        (PAPER, 0.2, 2, "grid"),
    ],
)
def test_kernel_basis_equals_fuzzy_basis(centres, sigma, n, layout):
    """The kernel's basis (two exponentials and a recurrence for equally spaced centres, the
    L exponentials otherwise) against the numpy basis, far inputs and midpoints included."""
    rng = np.random.default_rng(7)
    v = rng.uniform(-7.0, 7.0, size=(300, n))
    v[:5] = [[1e3] * n, [-1e3] * n, [1e200] * n, [-1e300] * n, [0.0] * n]  # far away, clipped
    v[5:8] = [[0.5] * n, [-4.5] * n, [2.5] * n]  # half-way between two centres (a tie)
    basis = FuzzyBasis(centres, sigma, n_inputs=n, layout=layout)
    ref = basis(v)
    got = _kernel_phi(basis, v)
    assert got.shape == ref.shape == (300, basis.n_rules)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got.sum(-1), 1.0, rtol=0, atol=1e-12)


def test_kernel_pairwise_sum_is_numpys():
    """f̂ = Ĥᵀφ is summed in numpy's pairwise order, so it equals ``(H * phi).sum(-1)``."""
    from numba import njit

    dot = njit(lambda h, p, lo, n: B.dot(h, p, lo, n))
    rng = np.random.default_rng(3)
    for n in [*range(1, 140), 1331, 4097, 14641]:
        h = rng.standard_normal(n + 3) * np.exp(3 * rng.standard_normal(n + 3))
        p = rng.random(n + 3)
        assert dot(h, p, 3, n) == (h[3:] * p[3:]).sum(), n


# ------------------------------------------------- literal transcription of docs/model.md §6.3
def _phi(v, centres, sigma):
    """Eq. (2.27) over the full grid of rules (C order): Π_k μ_jk(v_k) / Σ_j Π_k μ_jk(v_k),
    the products taken as sums of log-memberships (scaled by the largest) so that a rule
    far from the sets does not underflow to 0/0."""
    c = np.asarray(centres)
    rules = list(itertools.product(range(len(c)), repeat=len(v)))
    log_w = [sum(-((vk - c[j]) ** 2) / (2 * sigma**2) for vk, j in zip(v, r)) for r in rules]
    top = max(log_w)
    w = np.array([math.exp(lw - top) for lw in log_w])
    return w / w.sum()


def _sigp(z, p):
    return math.copysign(abs(z) ** p, z) if z != 0 else 0.0


class _Reference:
    """docs/model.md §6.3 for one follower, m = 2, written out term by term."""

    def __init__(self, g, dt, u_max, nussbaum=False):
        self.g, self.dt, self.u_max, self.nuss = g, dt, u_max, nussbaum
        L = len(g.centres)
        self.H1, self.H2 = np.zeros(L), np.zeros(L * L)
        self.rho, self.zeta, self.kappa, self.r = 1.0, 0.0, 0.0, None

    def step(self, x1, x2, z1, yd, graph=None):
        g, dt = self.g, self.dt
        phi1 = _phi([x1], g.centres, g.mf_sigma)
        phi2 = _phi([x1, x2], g.centres, g.mf_sigma)
        f1, f2 = self.H1 @ phi1, self.H2 @ phi2
        if graph is None:  # global: α_1 = -c z_1 - c_f sig(z_1)^p - f̂_1 + ẏ_r
            d = 1.0
            alpha = -g.c * z1 - g.c_f * _sigp(z1, g.p) - f1 + yd
        else:  # graph, eq. (3.4): (-c ε - c_f sig(ε)^p + Σ a_ij x̄_j2 + b ẏ_r) / d - f̂_1
            a, xj2, b = graph
            d = sum(a) + b
            alpha = (-g.c * z1 - g.c_f * _sigp(z1, g.p) + sum(ai * xi for ai, xi in zip(a, xj2)) + b * yd) / d - f1  # fmt: skip
        r_prev = alpha if self.r is None else self.r  # r(0) = α(0)
        r_dot = (alpha - r_prev) / g.tau
        self.r = r_prev + (1 - math.exp(-dt / g.tau)) * (alpha - r_prev)  # τ ṙ + r = α, held α
        z2 = x2 - r_prev
        v = -g.c * z2 - g.c_f * _sigp(z2, g.p) - d * z1 - f2 + r_dot
        if self.nuss:  # u = N(κ) v, κ̇ = γ_κ z_m v; ρ̂ stays 1
            v = v - self.zeta
            nk = math.exp(self.kappa**2 / 2) * math.cos(math.pi * self.kappa / 2)
            u = nk * v
            bound = g.kappa_bound or DEFAULT_KAPPA_BOUND  # κ bounded so N stays finite
            self.kappa = min(max(self.kappa + dt * g.gamma_kappa * z2 * v, -bound), bound)
        else:
            v = v - self.zeta
            u = v / self.rho
        u = min(max(u, -self.u_max), self.u_max)
        self.H1 = self.H1 + dt * (g.gamma_H * d * z1 * phi1 - g.sigma_H * self.H1)
        self.H2 = self.H2 + dt * (g.gamma_H * z2 * phi2 - g.sigma_H * self.H2)
        if not self.nuss:
            rho = self.rho + dt * (g.gamma_rho * z2 * u - g.sigma_rho * (self.rho - 1))
            self.rho = min(max(rho, g.rho_min), g.rho_max)
        self.zeta += dt * (g.gamma_zeta * z2 - g.sigma_zeta * self.zeta)
        return u, (f1, f2), (z1, z2)


def _obs(layout, n_agents, rows):
    D = max(s.stop for s in layout.values())
    obs = np.zeros((1, n_agents, D), np.float32)
    for i, row in enumerate(rows):
        for name, value in row.items():
            obs[0, i, layout[name]] = value
    return obs


@pytest.mark.parametrize(
    "name, preset, gains",
    [
        ("adaptive-fuzzy", "paper-fault-attack", {}),
        (
            "adaptive-fuzzy",
            "paper-fault-attack",
            {
                "gamma_H": 40.0,
                "gamma_rho": 30.0,
                "gamma_zeta": 20.0,
                "sigma_H": 0.5,
                "tau": 0.05,
                "p": 0.3,
            },
        ),  # fmt: skip
        ("adaptive-fuzzy-nussbaum", "paper-fault-attack", {"gamma_kappa": 3.0}),
        ("adaptive-fuzzy", "dos", {"gamma_H": 30.0}),  # graph mode
    ],
)
def test_kernel_matches_model_transcription(name, preset, gains):
    """A few steps from given observations (first step included: r(0) = α(0)); the kernel's
    u, f̂, z, r, Ĥ, ρ̂, ζ̂, κ equal the term-by-term transcription to 1e-10."""
    sc = mas_envs.make_scenario(preset)
    core = mas_envs.BatchedCore(sc, 1)
    lay, N, m = core.layout, sc.n_agents, sc.order
    ctl = controllers.make(name, core, **gains)
    graph = sc.graph.mode == "graph"
    refs = [
        _Reference(ctl.gains, sc.control_dt, sc.u_max, name.endswith("nussbaum")) for _ in range(N)
    ]
    rng = np.random.default_rng(11)
    a_mat, b_vec = core.a, core.b
    saturated = False
    for step in range(6):
        x = rng.uniform(-2.0, 2.0, size=(N, m)).astype(np.float32)
        if step == 3:
            x[0] = [40.0, -30.0]  # far outside the sets, saturates u
        yr = rng.uniform(-1, 1, size=3).astype(np.float32)
        e = rng.uniform(-1, 1, size=N).astype(np.float32)
        rows = []
        for i in range(N):
            row = {"x_measured": x[i], "ref": yr, "error_measured": e[i], "time": 0.01 * step}
            if graph:
                neigh = np.where(a_mat[i][:, None] > 0, x, 0.0)
                row |= {"neighbour_states": neigh.reshape(-1), "neighbour_weights": a_mat[i],
                        "leader_weight": b_vec[i]}  # fmt: skip
            rows.append(row)
        obs = _obs(lay, N, rows)
        act = ctl.act_batch(obs)[0]
        saturated |= bool(np.any(np.abs(ctl.u_last) == sc.u_max))
        for i in range(N):
            x1, x2, z1, yd = (float(obs[0, i, lay[k]][j]) for k, j in (("x_measured", 0), ("x_measured", 1), ("error_measured", 0), ("ref", 1)))  # fmt: skip
            g_i = None
            if graph:
                a_i = [float(v) for v in obs[0, i, lay["neighbour_weights"]]]
                xj2 = [float(v) for v in obs[0, i, lay["neighbour_states"]].reshape(N, m)[:, 1]]
                g_i = (a_i, xj2, float(obs[0, i, lay["leader_weight"]][0]))
            u, f, z = refs[i].step(x1, x2, z1, yd, g_i)
            tol = dict(rtol=0, atol=1e-10)
            np.testing.assert_allclose(ctl.u_last[0, i], u, **tol)
            np.testing.assert_allclose(act[i], np.clip(u / sc.u_max, -1, 1), **tol)
            np.testing.assert_allclose(ctl.f_hat[0, i], f, **tol)
            np.testing.assert_allclose(ctl.z[0, i], z, **tol)
            np.testing.assert_allclose(ctl.r[0, i, 0], refs[i].r, **tol)
            np.testing.assert_allclose(ctl.H[0][0, i], refs[i].H1, **tol)
            np.testing.assert_allclose(ctl.H[1][0, i], refs[i].H2, **tol)
            np.testing.assert_allclose(ctl.rho_hat[0, i], refs[i].rho, **tol)
            np.testing.assert_allclose(ctl.zeta_hat[0, i], refs[i].zeta, **tol)
            np.testing.assert_allclose(ctl.kappa[0, i], refs[i].kappa, **tol)
    assert saturated  # the saturation branch ran


# ----------------------------------------------------------------- builds and batching
def _random_obs(core, n, rng):
    lay = core.layout
    obs = rng.uniform(-3, 3, size=(n, core.n_envs, core.n_agents, core.obs_dim)).astype(np.float32)
    if "neighbour_weights" in lay:
        obs[..., lay["neighbour_weights"]] = core.a
        obs[..., lay["leader_weight"]] = core.b[:, None]
    return obs


@pytest.mark.parametrize(
    "name, preset",
    [("adaptive-fuzzy", "paper-fault-attack"), ("adaptive-fuzzy-nussbaum", "reversed-direction"),
     ("conventional", "dos"), ("smc-paper", "severe-fault")],
)  # fmt: skip
@pytest.mark.slow
def test_serial_and_parallel_builds_identical(name, preset, monkeypatch):
    core = mas_envs.BatchedCore(mas_envs.make_scenario(preset), 20)
    obs = _random_obs(core, 8, np.random.default_rng(5))
    runs = []
    for threshold in (10**9, 1):  # serial build, then parallel build
        monkeypatch.setattr(jit, "PARALLEL_MIN_ENVS", threshold)
        ctl = controllers.make(name, core)
        acts = [ctl.act_batch(o) for o in obs]
        runs.append((np.array(acts), ctl._S.copy()))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])


def _order3_scenario():
    from mas_envs.core.plant import PlantConfig, PlantTerm

    f = ((PlantTerm("x_sin", 1.0, 3.0, 1),), (PlantTerm("x_cos", 0.5, 1.0, 2),),
         (PlantTerm("sin", 0.3, 2.0, 3),))  # fmt: skip
    return mas_envs.make_scenario(
        "paper-fault-attack", plant=PlantConfig(order=3, f=f),
        **{"initial_state.values": [[0.1 * (i + 1), 0.0, -0.1] for i in range(4)]},
    )  # fmt: skip


@pytest.mark.parametrize(
    "name, scenario, gains",
    [
        ("adaptive-fuzzy", "paper-fault-attack", {}),
        ("adaptive-fuzzy", "paper-fault-attack", {"gamma_H": 40.0, "p": 0.3, "tau": 0.05}),
        ("adaptive-fuzzy-nussbaum", "reversed-direction", {"kappa_normalised": True}),
        ("conventional", "dos", {}),  # graph mode
        ("adaptive-fuzzy", "paper-fault-attack", {"centres": (-3.0, -1.0, 0.0, 2.0, 5.0)}),
        ("adaptive-fuzzy", "paper-fault-attack", {"centres": (-1.0, 1.0)}),  # two sets
        ("adaptive-fuzzy", "order-3", {}),  # 1331 rules: the pairwise sums' split tree
    ],
)  # fmt: skip
@pytest.mark.parametrize("parallel", [False, True])
def test_lane_kernel_equals_per_env_kernel(name, scenario, gains, parallel, monkeypatch):
    """The lane kernel (envs as the vector lane, blocks of LANE_BLOCK) gives the per-env
    kernel's actions and state rows bit for bit: 300 envs (a full block and a partial one),
    9 steps of random observations (one with states midway between two centres, where the
    nearest centre is a tie, one across every set), a reset of some envs half way."""
    from controllers import _kernels

    sc = _order3_scenario() if scenario == "order-3" else mas_envs.make_scenario(scenario)
    core = mas_envs.BatchedCore(sc, 300)
    obs = _random_obs(core, 9, np.random.default_rng(3))
    obs[4, ::7, :, core.layout["x_measured"]] *= 20.0  # far outside the sets: saturation
    xs = core.layout["x_measured"]
    obs[2, ::2, :, xs] = np.array([0.5, -2.5, 4.5])[np.arange(150) % 3, None, None]  # midway
    obs[3, :, :, xs.start] = np.linspace(-6.0, 6.0, 300)[:, None]  # every set, both clips
    monkeypatch.setattr(jit, "PARALLEL_MIN_ENVS", 1 if parallel else 10**9)
    runs = []
    for lane_min in (10**9, 1):  # per-env kernel, then the lane kernel
        monkeypatch.setattr(_kernels, "LANE_MIN_ENVS", lane_min)
        ctl = controllers.make(name, core, **gains)
        acts = []
        for k, o in enumerate(obs):
            if k == 5:
                ctl.reset(np.arange(300) % 3 == 0)
            acts.append(ctl.act_batch(o))
        runs.append((np.array(acts), ctl._S.copy()))
    assert np.any(np.abs(runs[0][0]) == 1.0)  # the saturation branch ran
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])


def test_state_buffer_survives_copies_and_pickles():
    """The state rows are views of the lane-layout buffer; a deep copy or a pickle round trip
    rebuilds them as views of its own buffer, with the same values, and acts the same."""
    import copy
    import pickle

    core = mas_envs.BatchedCore(mas_envs.make_scenario("paper-fault-attack"), 20)
    obs = _random_obs(core, 4, np.random.default_rng(2))
    ctl = controllers.make("adaptive-fuzzy", core)
    for o in obs[:3]:
        ctl.act_batch(o)
    for twin in (copy.deepcopy(ctl), pickle.loads(pickle.dumps(ctl))):
        assert np.shares_memory(twin._S, twin._P) and np.shares_memory(twin.H[1], twin._P)
        assert not np.shares_memory(twin._P, ctl._P)
        np.testing.assert_array_equal(twin._S, ctl._S)
        np.testing.assert_array_equal(twin.act_batch(obs[3]), copy.deepcopy(ctl).act_batch(obs[3]))
        twin.rho_hat = 3.0
        assert np.all(twin._P[:, twin._cols["rho_hat"]] == 3.0) and not np.any(ctl.rho_hat == 3.0)


@pytest.mark.parametrize("name", ["adaptive-fuzzy", "adaptive-fuzzy-nussbaum", "smc-paper"])
@pytest.mark.parametrize("parallel", [False, True])
def test_batched_equals_one_env_at_a_time(name, parallel, monkeypatch):
    sc = mas_envs.make_scenario("paper-fault-attack", duration=1.5, random_init=True)
    seeds = [0, 1, 2, 3, 4]
    monkeypatch.setattr(jit, "PARALLEL_MIN_ENVS", 1 if parallel else 10**9)
    batch = rollout(name, sc, seeds)
    monkeypatch.setattr(jit, "PARALLEL_MIN_ENVS", 10**9)
    for j, seed in enumerate(seeds):
        one = rollout(name, sc, [seed])
        np.testing.assert_array_equal(batch.u_commanded[j], one.u_commanded[0])
        np.testing.assert_array_equal(batch.state[j], one.state[0])
        for key, val in one.estimates.items():
            np.testing.assert_array_equal(batch.estimates[key][j], val[0], err_msg=key)


# ----------------------------------------------------------------- public state
def test_state_views_interface():
    """``H`` (list of (E, N, rules_k)), the estimate arrays and their setters, reset(mask)
    and _resize behave as plain per-env arrays."""
    core = mas_envs.BatchedCore(mas_envs.make_scenario("paper-fault-attack"), 3)
    obs = core.reset(seeds=[0, 1, 2])
    ctl = controllers.make("adaptive-fuzzy", core)
    assert [h.shape for h in ctl.H] == [(3, 4, 11), (3, 4, 121)]
    for _ in range(5):
        ctl.act_batch(obs)
    est = ctl.estimates
    shapes = {"rho_hat": (3, 4), "zeta_hat": (3, 4), "kappa": (3, 4), "z": (3, 4, 2),
              "f_hat": (3, 4, 2), "r": (3, 4, 1)}  # fmt: skip
    assert {k: v.shape for k, v in est.items()} == shapes
    # a replaced H array is taken over by the kernel
    ctl.H[1] = np.full((3, 4, 121), 0.5)
    ctl.act_batch(obs)
    assert np.shares_memory(ctl.H[1], ctl._S)
    np.testing.assert_allclose(ctl.H[1], 0.5, atol=0.05)
    ctl.rho_hat = 2.0
    assert np.all(ctl.estimates["rho_hat"] == 2.0)
    ctl.reset(np.array([False, True, False]))
    assert np.all(ctl.H[1][1] == 0) and np.all(ctl.rho_hat[1] == 1.0) and np.all(ctl.r[1] == 0)
    assert np.all(ctl.rho_hat[0] == 2.0)
    ctl.act_batch(np.concatenate([obs, obs[:1]]))  # _resize to 4 envs: fresh state
    assert ctl.n_envs == 4 and ctl.H[0].shape == (4, 4, 11)
    a64 = controllers.make("adaptive-fuzzy", core).act_batch(obs.astype(np.float64))
    a32 = controllers.make("adaptive-fuzzy", core).act_batch(obs)
    np.testing.assert_array_equal(a64, a32)  # float64 observations of the same values


@pytest.mark.parametrize("name", ["adaptive-fuzzy", "smc-paper"])
def test_non_finite_measured_state_raises_and_changes_nothing(name):
    core = mas_envs.BatchedCore(mas_envs.make_scenario("paper-fault-attack"), 2)
    obs = core.reset(seeds=[0, 1])
    ctl = controllers.make(name, core)
    ctl.act_batch(obs)
    before = ctl._S.copy()
    bad = obs.copy()
    bad[1, 2, core.layout["x_measured"].start + 1] = np.inf
    with pytest.raises(ValueError, match="x_measured must be finite"):
        ctl.act_batch(bad)
    np.testing.assert_array_equal(ctl._S, before)
