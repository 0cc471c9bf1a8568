"""What each follower receives (docs/model.md §2 step 2, §4 DoS, §5 information modes).

Follower i receives the transmitted (measured, possibly deceived) states x̄_j of its
in-neighbours and, if pinned, the leader's signal (y_r, ẏ_r, …). During a DoS interval on a
link the receiver keeps the last value it received on that link (hold-last-value). In
``global`` mode every follower receives the leader's signal; a DoS attack there acts on that
leader link. In graph mode the links are those of the graph in force (docs/model.md §5.2,
:mod:`mas_envs.core.switching`): a link absent from it delivers nothing, and its receiver
holds the last value received on it, exactly as during DoS.

The links are stored as a list (docs/model.md §5.3): every follower's leader link, then the
follower links any graph in force can use, in row-major order of the ``(N, N+1)`` link matrix
(receiver i, sender j; j = 0 the leader). Memory and cost per step are O(E·links), not
O(E·N²); the dense ``(E, N, N, m)`` view of the received states is built only on request
(:meth:`Network.dense_neighbours`, the ``dense`` observation layout).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from mas_envs.core.dos import DoSAttack, dos_blocked, intervals_ordered
from mas_envs.core.jit import JIT


@nb.njit(**JIT)
def neighbour_sums(ptr, w, vals, x1, out_sum, out_err):
    """Per follower i of every env: ``out_sum = Σ_k w_k·vals_k`` (m) and ``out_err =
    Σ_k w_k·(x1_i − vals_k1)`` over its follower links ``k ∈ [ptr_i, ptr_{i+1})`` in order
    (eq. 3.1 without the leader term); ``w`` ``(1, K)`` for every env or ``(E, K)``."""
    n_env, n = x1.shape
    m = vals.shape[2]
    per_env = w.shape[0] > 1
    for e in range(n_env):
        we = e if per_env else 0
        for i in range(n):
            err = 0.0
            for c in range(m):
                out_sum[e, i, c] = 0.0
            for k in range(ptr[i], ptr[i + 1]):
                wk = w[we, k]
                err += wk * (x1[e, i] - vals[e, k, 0])
                for c in range(m):
                    out_sum[e, i, c] += wk * vals[e, k, c]
            out_err[e, i] = err


class Network:
    """Received-value buffers for ``E`` envs and ``N`` followers of order ``m``."""

    def __init__(
        self, n_env: int, a: np.ndarray, b: np.ndarray, m: int, mode: str, dos: DoSAttack | None,
        links: np.ndarray | None = None,
    ):  # fmt: skip
        n = b.shape[-1]
        self.n_env, self.n, self.m = n_env, n, m
        self.mode = mode
        self.dos = dos
        # the links any graph in force can use: every leader link (present or not), and the
        # follower links of the static graph or (``links``, (N, N+1)) of every graph a
        # time-varying one can put in force (docs/model.md §5.2)
        union = np.zeros((n, n + 1), bool)
        union[:, 0] = True
        if mode == "graph":
            union[:, 1:] = (a > 0) if a.ndim == 2 else (a > 0).any(axis=0)
            if links is not None:
                union[:, 1:] |= links[:, 1:]
        self.recv, self.send = (v.astype(np.int64) for v in np.nonzero(union))
        self.lead = np.searchsorted(self.recv, np.arange(n))  # each follower's leader link
        self.ptr = np.searchsorted(self.recv, np.arange(n + 1))  # its links: [ptr_i, ptr_i+1)
        self.fidx = np.flatnonzero(self.send > 0)  # the follower links among all links
        self.f_recv, self.f_send = self.recv[self.fidx], self.send[self.fidx] - 1
        self.fptr = np.searchsorted(self.f_recv, np.arange(n + 1))
        self.set_graph(a, b)
        attacked = np.zeros((n, n + 1), bool)
        if dos is not None:
            if dos.links:
                for i, j in dos.links:
                    attacked[i - 1, j] = True
            else:
                attacked[:] = True
        if links is None:  # the static graph: only its own links can be blocked
            attacked &= self._dense(self.exists)
        else:
            attacked &= links
        self.attacked = attacked[self.recv, self.send]  # (L,), in link order
        self.n_groups = int(self.attacked.sum()) if (dos and dos.per_link) else 1
        k = len(self.fidx)
        self.neighbours = np.zeros((n_env, k, m))  # received x̄_j, per follower link
        self.leader = np.zeros((n_env, n, m + 1))  # received (y_r, ..., y_r^(m))
        self.fresh = np.broadcast_to(self.exists, (n_env, len(self.recv)))
        self.intervals = np.full((n_env, self.n_groups, 1, 2), np.inf)
        self._ordered: bool | None = None  # intervals sorted and disjoint (fast DoS lookup)
        #: ``(E, N)`` True where follower i's incoming links are jammed this step (the
        #: external ``jam`` channel, :data:`mas_envs.core.families.EXTERNAL`); None: no jam
        self.jam: np.ndarray | None = None

    @property
    def n_links(self) -> int:
        """How many links are stored (every leader link and the follower links in use)."""
        return len(self.recv)

    def set_graph(self, a: np.ndarray, b: np.ndarray) -> None:
        """The graph in force from now on: ``a`` (N, N) and ``b`` (N) for every env, or per env
        ``(E, N, N)`` and ``(E, N)`` (a time-varying graph, docs/model.md §5.2). ``exists``
        (``(L,)`` or ``(E, L)``): which stored links the graph in force has. A link absent from
        it delivers nothing: its receiver holds the last value it received on it, as under DoS."""
        if getattr(self, "a", None) is a and getattr(self, "b", None) is b:
            return
        self.a, self.b = a, b
        self.w = a[..., self.f_recv, self.f_send]  # a_ij of each follower link, (K,) or (E, K)
        exists = np.zeros(b.shape[:-1] + (len(self.recv),), bool)
        exists[..., self.lead] = True if self.mode == "global" else b > 0
        exists[..., self.fidx] = self.w > 0
        self.exists = exists
        self.in_degree = a.sum(axis=-1)  # Σ_j a_ij, (N,) or (E, N)
        #: per follower, how many of its in-neighbour links the graph in force has (every
        #: follower's run of links starts with its leader slot: no run is empty)
        self.n_in = (np.add.reduceat(exists.astype(np.int64), self.ptr[:-1], axis=-1)
                     - exists[..., self.lead])  # fmt: skip
        self._w2 = np.ascontiguousarray(self.w if self.w.ndim == 2 else self.w[None])

    def _dense(self, per_link: np.ndarray) -> np.ndarray:
        """``(..., L)`` per-link values as the ``(..., N, N+1)`` link matrix (zero elsewhere)."""
        out = np.zeros(per_link.shape[:-1] + (self.n, self.n + 1), per_link.dtype)
        out[..., self.recv, self.send] = per_link
        return out

    def dense_fresh(self) -> np.ndarray:
        """``(E, N, N+1)``: 1 where link (i, j) delivered in the last step, leader first."""
        return self._dense(np.broadcast_to(self.fresh, (self.n_env, self.n_links)))

    def dense_neighbours(self) -> np.ndarray:
        """``(E, N, N, m)``: the x̄_j follower i holds from each follower j (zero without a link)."""
        out = np.zeros((self.n_env, self.n, self.n, self.m))
        out[:, self.f_recv, self.f_send] = self.neighbours
        return out

    @property
    def attacked_at_all(self) -> bool:
        """Whether any link can be blocked (a DoS schedule or the external jam)."""
        return self.dos is not None or self.jam is not None

    def draw(
        self, e: int, horizon: float, rng: np.random.Generator, dos: DoSAttack | None = None
    ) -> None:
        """Draw env ``e``'s DoS schedule (from ``dos`` when given: an env of a core whose envs
        differ in DoS timing — same links, own duty cycle, durations, onset and end)."""
        if self.dos is None:
            return
        iv = (dos or self.dos).draw_intervals(1, self.n_groups, horizon, rng)[0]
        k = max(iv.shape[1], self.intervals.shape[2])
        if k > self.intervals.shape[2]:
            pad = np.full(self.intervals.shape[:2] + (k - self.intervals.shape[2], 2), np.inf)
            self.intervals = np.concatenate([self.intervals, pad], axis=2)
        self.intervals[e] = np.inf
        self.intervals[e, :, : iv.shape[1]] = iv
        self._ordered = None  # rechecked at the next step

    def clear(self, mask: np.ndarray) -> None:
        """Forget everything received by the envs in ``mask`` (at reset)."""
        self.neighbours[mask] = 0.0
        self.leader[mask] = 0.0

    def blocked(self, t: np.ndarray) -> np.ndarray:
        """``(E, L)`` True where a stored link is under DoS (or jammed) at ``t``."""
        out = np.zeros((len(t), self.n_links), bool)
        if self.dos is not None:
            if self._ordered is None:
                self._ordered = intervals_ordered(self.intervals)
            groups = dos_blocked(self.intervals, t, self._ordered)  # (E, G)
            if self.n_groups == 1:
                out[:] = self.attacked & groups[:, :1]
            else:
                out[:, self.attacked] = groups
        if self.jam is not None:
            out |= self.jam[:, self.recv] & self.exists
        return out

    def delivered(self, t: np.ndarray, force: np.ndarray | None = None) -> np.ndarray:
        """``(E, L)`` True on the links that deliver at ``t`` (also kept as ``fresh``): every
        existing link without a DoS attack or where ``force`` (a reset), otherwise the existing
        links the attack does not block."""
        if not self.attacked_at_all:
            ok = np.broadcast_to(self.exists, (len(t), self.n_links))
        else:
            ok = self.exists & ~self.blocked(t)
            if force is not None:
                ok = np.where(force[:, None], self.exists, ok)
        self.fresh = ok
        return ok

    def transmit(
        self, t: np.ndarray, x_meas: np.ndarray, ref: np.ndarray, force: np.ndarray | None = None
    ) -> None:
        """Deliver this step's values on the links that deliver (:meth:`delivered`); the others
        keep the last value received (zero on a link that never delivered)."""
        if not self.attacked_at_all and self.mode == "global":
            self.leader[:] = ref[:, None, :]
            return
        ok = self.delivered(t, force)
        self.leader[:] = np.where(ok[:, self.lead, None], ref[:, None, :], self.leader)
        if self.mode == "graph" and len(self.fidx):
            self.neighbours[:] = np.where(
                ok[:, self.fidx, None], x_meas[:, self.f_send, :], self.neighbours
            )

    def stale_links(self) -> np.ndarray:
        """``(E, N)`` int: per follower, the existing links that did not deliver in the last
        step (held stale by the DoS attack; a link absent from the graph in force does not
        count)."""
        if not self.attacked_at_all:  # every existing link delivers
            return np.zeros((self.n_env, self.n), np.int64)
        stale = (self.exists & ~self.fresh).astype(np.int64)
        return np.add.reduceat(stale, self.ptr[:-1], axis=1)  # every follower has a link

    def stale_links_of(self, e: int) -> list[int]:
        """Row ``e`` of :meth:`stale_links` as Python ints (the ParallelEnv's per-agent info,
        every step: without a DoS attack no array is built)."""
        if not self.attacked_at_all:
            return [0] * self.n
        return self.stale_links()[e].tolist()

    def neighbourhood(self, x_meas1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(ε (E, N), Σ_j a_ij x̄_j (E, N, m))`` from the received values: the neighbourhood
        error ``ε_i = Σ_j a_ij (x̄_i1 - ŷ_j) + b_i (x̄_i1 - ŷ_r)`` (eq. 3.1) and the weighted
        sum of the states follower i holds from its in-neighbours."""
        x1 = np.ascontiguousarray(x_meas1, dtype=float)
        sums = np.empty((self.n_env, self.n, self.m))
        err = np.empty((self.n_env, self.n))
        neighbour_sums(self.fptr, self._w2, self.neighbours, x1, sums, err)
        return err + self.b * (x1 - self.leader[..., 0]), sums

    def local_error(self, x_meas1: np.ndarray) -> np.ndarray:
        """Measured tracking error: ``x̄_i1 - y_r`` (global) or the neighbourhood error ε_i
        (graph, eq. 3.1, :meth:`neighbourhood`) from received values."""
        if self.mode == "global":
            return x_meas1 - self.leader[..., 0]
        return self.neighbourhood(x_meas1)[0]
