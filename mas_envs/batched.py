"""The batched simulation core: ``E`` independent envs of ``N`` followers of order ``m``.

Every array carries the env axis first: states ``(E, N, m)``, commands ``(E, N)``,
observations ``(E, N, obs_dim)``. Each env has its own ``numpy.random.Generator``, seeded
at :meth:`BatchedCore.reset`; all its random draws (initial state, fault and attack
parameters, DoS schedule) come from it in a fixed order, so env ``e`` reset with seed ``s``
is identical to a single env reset with seed ``s``. The facades (PettingZoo, Gymnasium, SB3
VecEnv) only reshape and name what this class computes.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mas_envs.core import jit, kernel, kernel_params
from mas_envs.core.network import Network
from mas_envs.core.observation import (
    OBS_CLIP,
    assemble_global,
    observation_size,
)
from mas_envs.core.plant import compile_plant
from mas_envs.core.reward import reward_params
from mas_envs.core.sensor_signals import sensor_signals
from mas_envs.core.step_tail import step_tail, step_tail_parallel, tail_buffers
from mas_envs.core.switching import GraphSchedule
from mas_envs.core.tableau import method_code
from mas_envs.core.terms import SIG_U_APPLIED
from mas_envs.core.windowed import compile_terms
from mas_envs.external import ExternalChannels
from mas_envs.scenario import Scenario
from mas_envs.sharing import check_env_scenarios, row_components
from mas_envs.step_result import (  # noqa: F401  (SIGNALS, FAULT_SIGNALS: re-exported)
    FAULT_SIGNAL_COLUMNS,
    FAULT_SIGNALS,
    SIGNALS,
    StepResult,
    hold,
    holds_in_one_pass,
    step_held_compiled,
)


class BatchedCore:
    """Simulate ``n_envs`` copies of ``scenario`` in lockstep arrays.

    ``env_scenarios`` (one per env) lets the envs differ in their fault, attack and
    initial-state parameters (per-env parameter rows, DoS schedules, start states) while sharing
    everything else with ``scenario`` (plant, graph, reference, timing, reward): env ``e`` then
    runs ``env_scenarios[e]`` exactly as a core built for that scenario alone would
    (:meth:`from_scenarios`; the robustness sweep runs whole grids this way).

    ``external`` names channels of :data:`~mas_envs.core.families.EXTERNAL` (``"sensor"``,
    ``"injection"``, ``"jam"``) that the caller drives per control step with
    :meth:`set_external`, on top of the scenario's own faults and attacks.
    """

    def __init__(
        self, scenario: Scenario, n_envs: int = 1, env_scenarios: Sequence[Scenario] | None = None,
        external: Sequence[str] = (),
    ):  # fmt: skip
        if isinstance(n_envs, bool) or not isinstance(n_envs, (int, np.integer)) or n_envs < 1:
            raise ValueError(f"n_envs = {n_envs!r} is not allowed; allowed: an integer >= 1")
        self.scenario = sc = scenario
        self.n_envs = E = int(n_envs)
        self.n_agents = N = sc.n_agents
        self.m = m = sc.order
        self._graphs = GraphSchedule(sc.graph, N, E, sc.control_dt)  # docs/model.md §5.2
        self.codes, self.params, self.dist = compile_plant(sc.plant, N)
        self.layout = sc.observation_layout
        self.obs_dim = observation_size(self.layout)
        names = ("time", "x_measured", "ref", "error_measured", "u_prev")
        # the compiled global-mode assembly's offsets (graph mode assembles in _observe)
        self._offsets = np.array([self.layout[k].start if k in self.layout else -1
                                  for k in names], np.int64)  # fmt: skip
        # the leader's signal on the control grid t_k = k·Δ (the same values computed per step)
        self._ref_grid = sc.reference.derivatives(np.arange(sc.max_steps + 1) * sc.control_dt, m)
        g = self._graphs
        self.network = Network(E, g.a, g.b, m, sc.graph.mode, sc.attacks.dos, g.links)
        # per-env parts, computed once per distinct scenario (a sweep repeats each cell per seed)
        if env_scenarios is None:
            distinct, self._which = [sc], np.zeros(E, np.intp)
        else:
            scs = check_env_scenarios(sc, env_scenarios, E)
            index: dict[int, int] = {}
            for s in scs:
                index.setdefault(id(s), len(index))
            distinct = list({id(s): s for s in scs}.values())
            self._which = np.array([index[id(s)] for s in scs], np.intp)
        self._components = [row_components(s) for s in distinct]
        self._randomised = [any(c.is_random() for _, items, _ in comp for c in items)
                            for comp in self._components]  # fmt: skip
        self._slots: dict[str, int] = {}  # term slots per follower: the most any env needs
        rows: dict[str, np.ndarray] = {}
        for j, (name, _, _) in enumerate(self._components[0]):
            # placeholder rows (randomised components are redrawn per env at reset), padded
            # with the neutral row to the most slots any distinct scenario needs
            raw = [self._rows(comp[j], np.random.default_rng(0)) for comp in self._components]
            self._slots[name] = max(r.shape[2] for r in raw)
            padded = [self._pad(comp[j], r) for comp, r in zip(self._components, raw)]
            rows[name] = np.concatenate(padded)[self._which]
        # per-env, per-follower parameter rows (E, N, slots, P) of each component, kernel order
        self.gain: np.ndarray = rows["gain"]  # gain (loss-of-effectiveness) faults
        self.bias: np.ndarray = rows["bias"]  # bias faults
        self.sensor: np.ndarray = rows["sensor"]  # sensor deception
        self.chgain: np.ndarray = rows["chgain"]  # channel-gain attacks (reversal, direction)
        self.inj: np.ndarray = rows["inj"]  # bounded injections into the channel
        self._has_sensor = any(bool(s.attacks.sensor) for s in distinct)
        self._ext = ExternalChannels(self, external)
        self.external = self._ext.names
        self._x0 = [None if s.random_init else np.asarray(s.initial_state.values, float)
                    for s in distinct]  # fmt: skip
        self._bounds = [s.initial_state.bounds(m) for s in distinct]
        self._dos = [s.attacks.dos for s in distinct]
        self.rngs = [np.random.default_rng() for _ in range(E)]
        self.x = np.zeros((E, N, m))
        self.steps = np.zeros(E, dtype=np.int64)
        self.u_prev = np.zeros((E, N))
        self.diverged = np.zeros(E, bool)
        self._active = np.ones(E, bool)
        self._all_envs = np.ones(E, bool)  # ``advance`` when none is given
        self._all_links = np.ones((1, 1), bool)  # ``leader_ok`` without a DoS attack
        self._needs_reset = True
        self._sig = np.zeros((E, N, 5))
        self._kparams: kernel_params.KernelParams | None = None  # rebuilt after rows change
        self._layouts: dict = {}  # the kernel's slot layouts built so far (make_params)
        self._reward = reward_params(sc)
        self._reward_t = jit.plain(self._reward)  # the compiled calls' form (jit.plain)

    @classmethod
    def from_scenarios(cls, scenarios: Sequence[Scenario]) -> BatchedCore:
        """One env per scenario; they must differ only in fault, attack and initial-state
        parameters (:func:`check_env_scenarios` names the first field that differs)."""
        scenarios = list(scenarios)
        if not scenarios:
            raise ValueError("from_scenarios needs at least one scenario")
        return cls(scenarios[0], len(scenarios), env_scenarios=scenarios)

    def _rows(self, component: tuple, rng: np.random.Generator) -> np.ndarray:
        """``(1, N, K, W)`` rows of one component (``K`` the slots it needs itself)."""
        _, items, neutral = component
        return compile_terms(items, len(neutral), 1, self.n_agents, rng, neutral)

    def _pad(self, component: tuple, rows: np.ndarray) -> np.ndarray:
        """``rows`` padded with the component's neutral row to the core's slot count."""
        name, _, neutral = component
        k = self._slots[name]
        if rows.shape[2] < k:
            pad = np.broadcast_to(neutral, rows.shape[:2] + (k - rows.shape[2], len(neutral)))
            rows = np.concatenate([rows, pad], axis=2)
        return rows

    @property
    def a(self) -> np.ndarray:
        """The adjacency in force: ``(N, N)``, or ``(E, N, N)`` per env for a time-varying
        graph (docs/model.md §5.2)."""
        return self.network.a

    @property
    def b(self) -> np.ndarray:
        """The pinning gains in force: ``(N,)``, or ``(E, N)`` per env (as :attr:`a`)."""
        return self.network.b

    # ------------------------------------------------------------------ external channels
    def set_external(self, **values) -> None:
        """Drive the external channels for the next control step
        (:meth:`ExternalChannels.set <mas_envs.external.ExternalChannels.set>`)."""
        self._ext.set(**values)

    # ------------------------------------------------------------------ time
    @property
    def time(self) -> np.ndarray:
        return self.steps * self.scenario.control_dt

    # ------------------------------------------------------------------ reset
    def reset(self, seeds=None, mask: np.ndarray | None = None) -> np.ndarray:
        """Reset the envs in ``mask`` (``(E,)`` bool, default all); returns the observations
        ``(E, N, D)`` of all envs.

        ``seeds`` is one of:

        * ``None``: each reset env continues its own random generator (on the first reset,
          a generator seeded from fresh entropy);
        * an int ``s``: env ``e`` is seeded with ``s + e``, ``e`` its index among all ``E``
          envs (SB3's VecEnv convention), so a single env reset with ``s`` matches env 0;
        * a sequence with one seed (or ``None``, as above) per reset env, in index order.

        A reset env draws its initial state (unless the scenario fixes it), its random fault
        and attack parameters and its DoS schedule from that generator, and starts at step 0
        with the previous command at 0, not diverged, and its external channels at 0.
        """
        idx = np.arange(self.n_envs) if mask is None else np.flatnonzero(mask)
        if seeds is None or isinstance(seeds, (int, np.integer)):
            seed_list = [None if seeds is None else int(seeds) + int(e) for e in idx]
        else:
            seed_list = list(seeds)
            if len(seed_list) != len(idx):
                raise ValueError(f"got {len(seed_list)} seeds for {len(idx)} envs to reset")
        sc = self.scenario
        self.x = self.x.copy()  # never mutate arrays handed out in a StepResult
        for e, seed in zip(idx, seed_list):
            if seed is not None or self._needs_reset:
                self.rngs[e] = np.random.default_rng(seed)
            rng = self.rngs[e]
            w = self._which[e]  # env e's scenario among the distinct ones
            x0, (low, high) = self._x0[w], self._bounds[w]
            if x0 is None:
                self.x[e] = rng.uniform(low, high, size=(self.n_agents, self.m))
            else:
                self.x[e] = x0
            if self._randomised[w]:
                for comp in self._components[w]:
                    if any(c.is_random() for c in comp[1]):
                        k = self._slots[comp[0]]  # the external slots after them stay
                        getattr(self, comp[0])[e, :, :k] = self._pad(comp, self._rows(comp, rng))[0]
                self._kparams = None
            self.network.draw(int(e), sc.duration, rng, self._dos[w])
            self._graphs.draw(int(e), rng)  # graph.randomize: the episode's graph, drawn last
        self._needs_reset = False
        sel = np.zeros(self.n_envs, bool)
        sel[idx] = True
        self.steps[sel] = 0
        self.u_prev[sel] = 0.0
        self.diverged[sel] = False
        self._active[sel] = True
        self.network.clear(sel)
        self._ext.clear(sel)  # a reset env starts with its external channels at 0
        t = self.time
        obs, *_ = self._observe(t, self.reference(t, self.steps), force=sel)  # the grid: same bits
        return obs

    # ------------------------------------------------------------------ step
    def step(self, u: np.ndarray, advance: np.ndarray | None = None) -> StepResult:
        """Advance every env by one control step under commanded inputs ``u`` ``(E, N)``.

        ``u`` is clipped to ``[-u_max, u_max]`` (actuator limit, docs/model.md §2 step 3). Envs
        that diverged are frozen until reset; so are the envs where ``advance`` (``(E,)``
        bool, default all) is False (their rows of the result repeat their current state).
        """
        if self._needs_reset:
            raise RuntimeError("step() called before reset(); call reset() first")
        sc = self.scenario
        u = np.asarray(u, dtype=float).reshape(self.n_envs, self.n_agents).clip(-sc.u_max, sc.u_max)
        live = self._active if advance is None else self._active & advance
        t0 = self.steps * sc.control_dt
        x_new, sig = self._integrate(u, t0, live)
        self.x = x_new
        obs, e_true, r, t, truncated, active, u_prev, ref, gamma, inj = self._tail(
            x_new, u, live, advance
        )
        self._active, self.u_prev = active, u_prev
        if sc.graph.mode != "global":
            obs, gamma, inj = self._observe(t, ref)
        return StepResult(
            obs=obs, reward=r, terminated=self.diverged.copy(), truncated=truncated,
            diverged=self.diverged.copy(), time=t, state=x_new,
            tracking_error=e_true, u_commanded=u, u_applied=sig[..., SIG_U_APPLIED].copy(), signals=sig,
            gamma=gamma, injection=inj, steps_taken=live.astype(np.int64),
        )  # fmt: skip

    def _tail(self, x_new: np.ndarray, u: np.ndarray, live: np.ndarray,
              advance: np.ndarray | None) -> tuple:  # fmt: skip
        """:func:`~mas_envs.core.step_tail.step_tail` after the plant moved to ``x_new``: its
        ``out`` tuple; ``steps``, ``diverged`` and the received leader signal advance in place."""
        sc, net = self.scenario, self.network
        glob = sc.graph.mode == "global"
        use_ok = glob and net.attacked_at_all
        if use_ok:  # the DoS schedule at the new time decides which leader links deliver
            ok = net.delivered((self.steps + live) * sc.control_dt)
            leader_ok = np.ascontiguousarray(ok[:, net.lead])
        else:
            leader_ok = self._all_links
        out = tail_buffers(self.n_envs, self.n_agents, self.m, self.obs_dim, glob)
        tail = jit.dispatch(step_tail, step_tail_parallel, self.n_envs)
        while not tail(
            x_new, u, live, self._all_envs if advance is None else advance, self.steps,
            self._ref_grid, self._reward_t, self.u_prev, self.diverged, net.leader, leader_ok,
            use_ok, self.sensor, self._has_sensor, self._offsets, self.obs_dim, glob, out,
        ):  # fmt: skip
            self._extend_grid()
        return out

    def compile_step_tail(self) -> None:
        """Compile (or load from the cache) the compiled tail of :meth:`step` without taking a
        step: the tail of a zero command on the current state, whose in-place changes are
        undone, so the core is as before. A cold start calls this while the block kernel
        compiles in a second process (:mod:`mas_envs.core.side_compile`), which the first
        :meth:`step` waits for."""
        if self._needs_reset:
            raise RuntimeError("compile_step_tail() called before reset(); call reset() first")
        kept = (self.steps.copy(), self.diverged.copy(), self.network.leader.copy())
        try:
            self._tail(np.array(self.x, dtype=float, order="C"),
                       np.zeros((self.n_envs, self.n_agents)), self._active, None)  # fmt: skip
        finally:
            self.steps[...], self.diverged[...], self.network.leader[...] = kept

    def step_held(self, u: np.ndarray, k: int = 1, advance: np.ndarray | None = None) -> StepResult:
        """Hold ``u`` for ``k`` control steps (one decision per ``k·control_dt``).

        The reward is summed over the steps each env took. An env that terminates or
        truncates inside the hold stops there (its rows of the result are those of its last
        step, ``steps_taken`` says how many it took); the other envs finish their hold.
        ``advance`` is :meth:`step`'s (the envs that hold still, e.g. one just reset by a
        next-step autoreset). ``k = 1`` is exactly :meth:`step`.
        """
        if k > 1 and holds_in_one_pass(self, k, BatchedCore):
            return step_held_compiled(self, u, k, advance)
        return hold(self.step, u, k, advance)

    def initial_result(self) -> StepResult:
        """A :class:`StepResult` describing the current state without stepping (after a
        reset: t = 0, zero command, the fault and attack signals at that instant, reward 0;
        ``obs`` is None — the observation is what reset returned)."""
        E, N = self.n_envs, self.n_agents
        sc = self.scenario
        t = self.time
        zero_u = np.zeros((E, N))
        _, sig = self._integrate(zero_u, t, np.zeros(E, bool))  # signals only: nothing moves
        _, gamma, inj = self.measured(t)
        return StepResult(
            obs=None, reward=np.zeros((E, N)), terminated=self.diverged.copy(),
            truncated=(self.steps >= sc.max_steps) & ~self.diverged, diverged=self.diverged.copy(),
            time=t, state=self.x.copy(), tracking_error=self.x[..., 0] - self.reference(t)[:, :1],
            u_commanded=zero_u, u_applied=sig[..., SIG_U_APPLIED].copy(), signals=sig, gamma=gamma,
            injection=inj, steps_taken=np.zeros(E, np.int64),
        )  # fmt: skip

    def _integrate(self, u: np.ndarray, t0: np.ndarray, live: np.ndarray):
        """``(x_new (E, N, m), signals (E, N, 5))`` after one control step (the kernel; a
        reference integrator can override this to check the kernel, benchmarks/accuracy.py)."""
        sc = self.scenario
        method = method_code(sc.integrator)
        return kernel.control_step(
            self.x, np.ascontiguousarray(u), t0, sc.sim_dt, sc.substeps, method, self._params(),
            live,
        )  # fmt: skip

    def _params(self) -> kernel_params.KernelParams:
        """The kernel's parameters, built on the first step after the per-env rows change."""
        if self._kparams is None:
            sc = self.scenario
            self._kparams = kernel_params.make_params(
                self.codes, self.params, self.dist, self.gain, self.bias, self.chgain, self.inj,
                t_max=sc.duration + sc.control_dt, layouts=self._layouts,
            )  # fmt: skip
        return self._kparams

    # ------------------------------------------------------------------ observation
    def reference(self, t: np.ndarray | None = None, steps: np.ndarray | None = None) -> np.ndarray:
        """``(E, m+1)`` true leader signal (y_r, ẏ_r, …) at ``t`` (default: now); with ``steps``
        (``t = steps·Δ``) read from the control grid (extended past the episode's end when a
        core is stepped beyond it)."""
        if t is None:
            t, steps = self.time, self.steps
        if steps is None:
            return self.scenario.reference.derivatives(t, self.m)
        while steps.max(initial=0) >= len(self._ref_grid):
            self._extend_grid()
        return self._ref_grid[steps]

    def _extend_grid(self) -> None:
        """Twice as many rows of the control grid (a core stepped past its episode's end): the
        new rows come from the same formula, the old ones are kept as they are."""
        n = len(self._ref_grid)
        more = self.scenario.reference.derivatives(
            np.arange(n, 2 * n) * self.scenario.control_dt, self.m
        )
        self._ref_grid = np.concatenate([self._ref_grid, more])

    def _deception(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Sensor deception (Γ, a) at ``t``, each ``(E, N, m)`` (eq. 2.2; one zero array for
        both without a sensor attack)."""
        if not self._has_sensor:
            z = np.zeros_like(self.x)
            return z, z
        return sensor_signals(self.sensor, t, self.m)

    def measured(self, t: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Measured states x̄ = (1 + Γ)·x + a (eq. 2.2) and (Γ, a), each ``(E, N, m)``; the true
        state is sanitised first (NaN -> 0, clipped to ±1e6), so a diverged env's observations
        stay finite."""
        x = np.clip(np.nan_to_num(self.x, nan=0.0), -OBS_CLIP, OBS_CLIP)
        gamma, inj = self._deception(self.time if t is None else t)
        if not self._has_sensor:
            return x, gamma, inj
        return (1.0 + gamma) * x + inj, gamma, inj

    def _observe(self, t: np.ndarray, ref: np.ndarray, force: np.ndarray | None = None):
        net = self.network
        obs = np.empty((self.n_envs, self.n_agents, self.obs_dim), np.float32)
        if self.scenario.graph.mode == "global":  # one compiled pass (the common case)
            net.transmit(t, None, ref, force)  # global mode transmits the leader's signal only
            gamma, inj = self._deception(t)
            assemble_global(self.x, t, net.leader, self.u_prev, gamma, inj, self._has_sensor,
                            self._offsets, obs)  # fmt: skip
            return obs, gamma, inj
        x_meas, gamma, inj = self.measured(t)
        if not self._graphs.static:  # the graph in force at t_k (docs/model.md §5.2)
            net.set_graph(*self._graphs.at(self.steps))
        net.transmit(t, x_meas, ref, force)
        lay = self.layout
        if "time" in lay:  # not in the local layout (docs/model.md §5.3)
            obs[..., lay["time"]] = t[:, None, None]
        obs[..., lay["x_measured"]] = x_meas
        obs[..., lay["ref"]] = net.leader
        obs[..., lay["u_prev"]] = self.u_prev[..., None]
        if self.scenario.graph.mode != "graph":
            obs[..., lay["error_measured"]] = net.local_error(x_meas[..., 0])[..., None]
        else:
            err, sums = net.neighbourhood(x_meas[..., 0])
            obs[..., lay["error_measured"]] = err[..., None]
            obs[..., lay["leader_weight"]] = net.b[..., None]
            if "neighbour_states" in lay:  # the dense layout
                E, N = self.n_envs, self.n_agents
                obs[..., lay["neighbour_states"]] = net.dense_neighbours().reshape(E, N, -1)
                obs[..., lay["neighbour_weights"]] = net.a
                obs[..., lay["link_fresh"]] = net.dense_fresh()
            else:
                self._observe_local(obs, sums)
        np.clip(obs, -OBS_CLIP, OBS_CLIP, out=obs)
        return obs, gamma, inj

    def _observe_local(self, obs: np.ndarray, sums: np.ndarray) -> None:
        """The ``local`` graph-mode fields (docs/model.md §6): the weighted mean of the held
        neighbour states, the in-degree, and which incoming links delivered this step."""
        net, lay = self.network, self.layout
        deg = net.in_degree[..., None]
        with np.errstate(invalid="ignore", divide="ignore"):
            obs[..., lay["neighbour_mean"]] = np.where(deg > 0, sums / deg, 0.0)
        obs[..., lay["in_degree"]] = deg
        fresh = np.broadcast_to(net.fresh, (self.n_envs, net.n_links))
        obs[..., lay["leader_fresh"]] = fresh[:, net.lead, None]
        got = np.add.reduceat(fresh.astype(np.int64), net.ptr[:-1], axis=1) - fresh[:, net.lead]
        with np.errstate(invalid="ignore", divide="ignore"):
            obs[..., lay["neighbour_fresh"]] = np.where(net.n_in > 0, got / net.n_in, 1.0)[
                ..., None
            ]

    # ------------------------------------------------------------------ snapshot
    _STATE = ("x", "steps", "u_prev", "diverged", "_active", "_needs_reset", "gain", "bias",
              "sensor", "chgain", "inj")  # fmt: skip

    def snapshot(self) -> dict:
        """Everything that a step changes, for exact restore (used to prove rejected calls
        change nothing, and by users who branch rollouts)."""
        import copy

        snap = {k: copy.deepcopy(getattr(self, k)) for k in self._STATE}
        snap["rngs"] = copy.deepcopy(self.rngs)
        snap["network"] = copy.deepcopy(self.network.__dict__)
        snap["graphs"] = {k: copy.deepcopy(getattr(self._graphs, k)) for k in ("a", "b", "_idx")}
        return snap

    def restore(self, snap: dict) -> None:
        import copy

        for k in self._STATE:
            setattr(self, k, copy.deepcopy(snap[k]))
        self.rngs = copy.deepcopy(snap["rngs"])
        self.network.__dict__.update(copy.deepcopy(snap["network"]))
        self._graphs.__dict__.update(copy.deepcopy(snap["graphs"]))  # the graph in force
        self._kparams = None
