"""Communication graph over the followers plus leader pinning (docs/model.md §5; paper §2.2).

``A = [a_ij]`` with ``a_ij > 0`` when follower i receives from follower j, pinning gains
``b_i >= 0`` (``b_i > 0``: i receives the leader), in-degree ``d_i = Σ_j a_ij + b_i`` and
Laplacian ``L = D - A``. Default: a ring (i receives from i-1 mod N), the leader pinned to
follower 1. The graph must contain a spanning tree rooted at the leader.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mas_envs.config.validation import ScenarioError, check_choice

MODES = ("global", "graph")


@dataclass(frozen=True)
class GraphConfig:
    """``mode``: ``global`` (everyone knows y_r; the paper's example) or ``graph`` (eq. 3.1).

    ``adjacency`` (N×N, rows = receivers) and ``pinning`` (N) default to the ring / follower 1
    when empty.
    """

    mode: str = "global"
    adjacency: tuple[tuple[float, ...], ...] = ()
    pinning: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        check_choice("graph mode", self.mode, MODES)

    def matrices(self, n_agents: int) -> tuple[np.ndarray, np.ndarray]:
        """``(A, b)`` validated for ``n_agents`` followers."""
        a = np.asarray(self.adjacency, float) if self.adjacency else ring_adjacency(n_agents)
        b = np.asarray(self.pinning, float) if self.pinning else np.eye(n_agents)[0]
        if a.shape != (n_agents, n_agents):
            raise ScenarioError(
                f"graph adjacency has shape {a.shape}; allowed: ({n_agents}, {n_agents}) "
                f"for n_agents = {n_agents}"
            )
        if b.shape != (n_agents,):
            raise ScenarioError(
                f"graph pinning has {b.size} entries; allowed: {n_agents} (one per follower)"
            )
        if (
            not np.all(np.isfinite(a))
            or np.any(a < 0)
            or not np.all(np.isfinite(b))
            or np.any(b < 0)
        ):
            raise ScenarioError("graph adjacency and pinning must be finite and >= 0")
        if np.any(np.diag(a) != 0):
            raise ScenarioError("graph adjacency must have a zero diagonal (no self-loops)")
        unreachable = unreachable_from_leader(a, b)
        if unreachable:
            names = ", ".join(f"follower_{i}" for i in unreachable)
            raise ScenarioError(
                f"graph has no spanning tree rooted at the leader: {names} cannot be reached "
                "(pin them (pinning > 0) or add a path from a pinned follower)"
            )
        return a, b


def ring_adjacency(n: int) -> np.ndarray:
    """Directed ring: follower i receives from follower i-1 (mod N)."""
    a = np.zeros((n, n))
    if n > 1:
        for i in range(n):
            a[i, (i - 1) % n] = 1.0
    return a


def unreachable_from_leader(a: np.ndarray, b: np.ndarray) -> list[int]:
    """1-based followers with no directed path from the leader (breadth-first search)."""
    n = len(b)
    reached = set(np.flatnonzero(b > 0).tolist())
    frontier = list(reached)
    while frontier:
        j = frontier.pop()
        for i in np.flatnonzero(a[:, j] > 0).tolist():
            if i not in reached:
                reached.add(i)
                frontier.append(i)
    return [i + 1 for i in range(n) if i not in reached]


def laplacian(a: np.ndarray) -> np.ndarray:
    """``L = D - A`` (in-degree Laplacian over followers)."""
    return np.diag(a.sum(axis=1)) - a
