"""The graph in force in each env at each control step (docs/model.md §5.2).

A static graph is one ``(A, b)`` for every env and step. A time-varying graph
(:attr:`GraphConfig.time_varying <mas_envs.core.graph.GraphConfig.time_varying>`) is one
``(A, b)`` per env, read at every control instant ``t_k = k·Δ`` from the env's step count:

* a ``graph.switching`` list: graph i is in force from its switch time
  ``S = c·P + dwell_0 + … + dwell_{i-1}`` (cycle c, period ``P`` = the sum of the dwells) on;
* a random switch: draw ``j`` from ``j·tau`` on (drawn when first needed, then kept);
* ``graph.randomize``: the graph the env drew at its reset, for the whole episode.

A switch takes effect at the first control instant with ``t_k >= S`` (up to
:data:`~mas_envs.core.graph.SWITCH_MARGIN` steps), so switches happen at control-step
boundaries. :class:`~mas_envs.core.network.Network` delivers on the links of the graph in force.
"""

from __future__ import annotations

import numpy as np

from mas_envs.core.graph import SWITCH_MARGIN, GraphConfig, RandomSwitching


class GraphSchedule:
    """The graphs of ``graph`` over ``n`` followers in ``n_env`` envs, control step ``dt``."""

    def __init__(self, graph: GraphConfig, n: int, n_env: int, dt: float):
        self.graph, self.n, self.n_env, self.dt = graph, n, n_env, dt
        self.static = not graph.time_varying
        self._random = graph.switching if isinstance(graph.switching, RandomSwitching) else None
        self._idx: np.ndarray | None = None  # the stack index of each env's graph in force
        if self.static:
            self.a, self.b = graph.matrices(n)
            self.links: np.ndarray | None = None  # the static graph's own links
            return
        if graph.randomize is not None or self._random is not None:
            self.links = np.ones((n, n + 1), bool)  # any link can be drawn
            self.links[:, 1:] &= ~np.eye(n, dtype=bool)
        if graph.randomize is not None:  # placeholders until each env's reset draws its graph
            self.a, self.b = np.zeros((n_env, n, n)), np.zeros((n_env, n))
            return
        if self._random is not None:
            self._stack = [self._random.draw(n, 0)]
        else:
            self._stack = [item.matrices(n) for item in graph.switching]
            dwell = np.array([item.dwell for item in graph.switching])
            self._starts = np.concatenate([[0.0], np.cumsum(dwell)[:-1]])
            self._period = float(dwell.sum())
            self.links = np.zeros((n, n + 1), bool)
            for a, b in self._stack:
                self.links[:, 0] |= b > 0
                self.links[:, 1:] |= a > 0
        self.a, self.b = self.at(np.zeros(n_env, np.int64))

    def index(self, steps: np.ndarray) -> np.ndarray:
        """``(E,)`` the graph in force at ``t_k = steps·Δ``: its place in the switching list, or
        the random draw's number."""
        u = (np.asarray(steps, float) + SWITCH_MARGIN) * self.dt
        if self._random is not None:
            j = self._random.index(u)
            while int(j.max(initial=0)) >= len(self._stack):  # past the draws made so far
                self._stack.append(self._random.draw(self.n, len(self._stack)))
            return j
        r = u - np.floor(u / self._period) * self._period
        return np.maximum(np.searchsorted(self._starts, r, side="right") - 1, 0)

    def at(self, steps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(A (E, N, N), b (E, N))`` in force at ``steps`` (the same arrays while no env
        switches; a static graph's ``(A, b)`` as they are)."""
        if self.static or self.graph.randomize is not None:
            return self.a, self.b
        idx = self.index(steps)
        if self._idx is None or not np.array_equal(idx, self._idx):
            self._idx = idx
            self.a = np.stack([self._stack[i][0] for i in idx])
            self.b = np.stack([self._stack[i][1] for i in idx])
        return self.a, self.b

    def draw(self, e: int, rng: np.random.Generator) -> None:
        """Env ``e``'s graph for its next episode, from ``rng`` (``graph.randomize`` only;
        fresh arrays, so the network sees the change)."""
        if self.graph.randomize is None:
            return
        a, b = self.graph.randomize.draw(self.n, rng)
        self.a, self.b = self.a.copy(), self.b.copy()
        self.a[e], self.b[e] = a, b
