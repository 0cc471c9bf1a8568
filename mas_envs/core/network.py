"""What each follower receives (docs/model.md §2 step 2, §4 DoS, §5 information modes).

Follower i receives the transmitted (measured, possibly deceived) states x̄_j of its
in-neighbours and, if pinned, the leader's signal (y_r, ẏ_r, …). During a DoS interval on a
link the receiver keeps the last value it received on that link (hold-last-value). In
``global`` mode every follower receives the leader's signal; a DoS attack there acts on that
leader link. In graph mode the links are those of the graph in force (docs/model.md §5.2,
:mod:`mas_envs.core.switching`): a link absent from it delivers nothing, and its receiver
holds the last value received on it, exactly as during DoS.
"""

from __future__ import annotations

import numpy as np

from mas_envs.core.dos import DoSAttack, dos_blocked, intervals_ordered


class Network:
    """Received-value buffers for ``E`` envs and ``N`` followers of order ``m``."""

    def __init__(
        self, n_env: int, a: np.ndarray, b: np.ndarray, m: int, mode: str, dos: DoSAttack | None,
        links: np.ndarray | None = None,
    ):  # fmt: skip
        n = b.shape[-1]
        self.mode = mode
        self.dos = dos
        self.set_graph(a, b)
        exists = self.exists
        attacked = np.zeros((n, n + 1), bool)
        if dos is not None:
            if dos.links:
                for i, j in dos.links:
                    attacked[i - 1, j] = True
            else:
                attacked[:] = True
        # the links a DoS attack can block: the static graph's, or (``links``, (N, N+1)) those
        # of every graph a time-varying one can put in force (docs/model.md §5.2)
        self.attacked = attacked & (exists if links is None else links)
        self.n_groups = int(self.attacked.sum()) if (dos and dos.per_link) else 1
        self.neighbours = np.zeros((n_env, n, n, m))  # received x̄_j
        self.leader = np.zeros((n_env, n, m + 1))  # received (y_r, ..., y_r^(m))
        self.fresh = np.broadcast_to(exists, (n_env, n, n + 1))
        self.intervals = np.full((n_env, self.n_groups, 1, 2), np.inf)
        self._ordered: bool | None = None  # intervals sorted and disjoint (fast DoS lookup)
        #: ``(E, N)`` True where follower i's incoming links are jammed this step (the
        #: external ``jam`` channel, :data:`mas_envs.core.families.EXTERNAL`); None: no jam
        self.jam: np.ndarray | None = None

    def set_graph(self, a: np.ndarray, b: np.ndarray) -> None:
        """The graph in force from now on: ``a`` (N, N) and ``b`` (N) for every env, or per env
        ``(E, N, N)`` and ``(E, N)`` (a time-varying graph, docs/model.md §5.2). ``exists``
        (``(N, N+1)`` or ``(E, N, N+1)``): link (i, j), i receives from j, j = 0 the leader,
        j >= 1 followers (column j). A link absent from the graph in force delivers nothing:
        its receiver holds the last value it received on it, as under DoS."""
        if getattr(self, "a", None) is a and getattr(self, "b", None) is b:
            return
        self.a, self.b = a, b
        exists = np.zeros(b.shape + (b.shape[-1] + 1,), bool)
        exists[..., 0] = True if self.mode == "global" else b > 0
        if self.mode == "graph":
            exists[..., 1:] = a > 0
        self.exists = exists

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
        """``(E, N, N+1)`` True where link (i, j) is under DoS at ``t``."""
        n_env = len(t)
        out = np.zeros((n_env,) + self.attacked.shape, bool)
        if self.dos is not None:
            if self._ordered is None:
                self._ordered = intervals_ordered(self.intervals)
            groups = dos_blocked(self.intervals, t, self._ordered)  # (E, G)
            if self.n_groups == 1:
                out[:] = self.attacked & groups[:, :1, None]
            else:
                out[:, self.attacked] = groups
        if self.jam is not None:
            out |= self.jam[:, :, None] & self.exists
        return out

    def delivered(self, t: np.ndarray, force: np.ndarray | None = None) -> np.ndarray:
        """``(E, N, N+1)`` True on the links that deliver at ``t`` (also kept as ``fresh``): every
        existing link without a DoS attack or where ``force`` (a reset), otherwise the existing
        links the attack does not block."""
        if not self.attacked_at_all:
            ok = np.broadcast_to(self.exists, (len(t),) + self.exists.shape[-2:])
        else:
            ok = self.exists & ~self.blocked(t)
            if force is not None:
                ok = np.where(force[:, None, None], self.exists, ok)
        self.fresh = ok
        return ok

    def transmit(
        self, t: np.ndarray, x_meas: np.ndarray, ref: np.ndarray, force: np.ndarray | None = None
    ) -> None:
        """Deliver this step's values on the links that deliver (:meth:`delivered`); the others
        keep the last value received (zero on a link that does not exist)."""
        if not self.attacked_at_all and self.mode == "global":
            self.leader[:] = ref[:, None, :]
            return
        ok = self.delivered(t, force)
        self.leader[:] = np.where(ok[:, :, 0, None], ref[:, None, :], self.leader)
        if self.mode == "graph":
            self.neighbours[:] = np.where(
                ok[:, :, 1:, None], x_meas[:, None, :, :], self.neighbours
            )

    def stale_links(self) -> np.ndarray:
        """``(E, N)`` fresh array: per follower, the existing links that did not deliver in the
        last step (held stale by the DoS attack; a link absent from the graph in force does
        not count)."""
        if not self.attacked_at_all:  # every existing link delivers
            return np.zeros(self.fresh.shape[:2], np.int64)
        return (self.exists & ~self.fresh).sum(axis=-1)

    def stale_links_of(self, e: int) -> list[int]:
        """Row ``e`` of :meth:`stale_links` as Python ints (the ParallelEnv's per-agent info,
        every step: without a DoS attack no array is built)."""
        if not self.attacked_at_all:
            return [0] * self.fresh.shape[1]
        return self.stale_links()[e].tolist()

    def local_error(self, x_meas1: np.ndarray) -> np.ndarray:
        """Measured tracking error: ``x̄_i1 - y_r`` (global) or the neighbourhood error
        ``ε_i = Σ_j a_ij (x̄_i1 - ŷ_j) + b_i (x̄_i1 - ŷ_r)`` (graph, eq. 3.1) from received values."""
        if self.mode == "global":
            return x_meas1 - self.leader[..., 0]
        yj = self.neighbours[..., 0]  # (E, N, N)
        return (self.a * (x_meas1[..., None] - yj)).sum(-1) + self.b * (
            x_meas1 - self.leader[..., 0]
        )
