"""Named communication topologies over N followers (docs/model.md §5.1).

Every generator is a pure numpy function returning ``(A, b)``: the adjacency ``A`` (N×N,
``A[i, j] = 1`` when follower i+1 receives from follower j+1; rows are receivers, the
convention of :mod:`mas_envs.core.graph`) and the pinning gains ``b`` (N, ``b[i] = 1`` when
follower i+1 receives the leader). The first ``pinned`` followers are pinned, in every
topology. ``ring``, ``line``, ``star`` and ``complete`` are fixed; ``random-regular`` and
``erdos-renyi`` are drawn from ``numpy.random.default_rng(seed)`` with integer and
uniform-[0, 1) draws only, so one seed gives one graph on every machine (for a given numpy).

:func:`generate` is what a scenario's ``graph.topology`` calls: it checks the parameters for
N followers, and redraws a random graph without a spanning tree rooted at the leader with the
next seed, up to :data:`MAX_DRAWS` seeds, before refusing it.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from mas_envs.config.validation import ScenarioError, check_choice

#: the names ``graph.topology`` accepts (docs/model.md §5.1)
TOPOLOGIES = ("ring", "line", "star", "complete", "random-regular", "erdos-renyi")
#: the topologies drawn from ``graph.seed``
RANDOM_TOPOLOGIES = ("random-regular", "erdos-renyi")
#: the parameter each topology takes besides ``pinned`` (and ``seed`` for a random one)
PARAMETERS = {"random-regular": "degree", "erdos-renyi": "p"}
#: seeds ``seed, seed + 1, ..., seed + MAX_DRAWS - 1`` are tried for a spanning tree
MAX_DRAWS = 100
#: degree-preserving edge switches per edge of a random-regular draw
SWITCHES_PER_EDGE = 10


def pinning(n: int, pinned: int = 1) -> np.ndarray:
    """Pinning gains with the first ``pinned`` followers pinned (gain 1), the rest 0."""
    b = np.zeros(n)
    b[:pinned] = 1.0
    return b


def ring(n: int, pinned: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Directed ring, the paper's graph: follower i receives from follower i-1 (mod N)."""
    a = np.zeros((n, n))
    if n > 1:
        i = np.arange(n)
        a[i, (i - 1) % n] = 1.0
    return a, pinning(n, pinned)


def line(n: int, pinned: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Directed path 1 → 2 → … → N: the ring without the link from follower N to follower 1."""
    a = np.zeros((n, n))
    i = np.arange(1, n)
    a[i, i - 1] = 1.0
    return a, pinning(n, pinned)


def star(n: int, pinned: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Directed star: every follower 2..N receives from the hub, follower 1."""
    a = np.zeros((n, n))
    a[1:, 0] = 1.0
    return a, pinning(n, pinned)


def complete(n: int, pinned: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Complete graph: every follower receives from every other follower."""
    return np.ones((n, n)) - np.eye(n), pinning(n, pinned)


def random_regular(n: int, degree: int, pinned: int = 1,
                   seed: int = 0) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Random directed graph in which every follower receives from exactly ``degree`` others
    and sends to exactly ``degree`` others (in- and out-degree ``degree``, no self-loops).

    Drawn from ``default_rng(seed)``: the circulant graph (i receives from i-1, …, i-degree
    mod N) with its followers relabelled by a random permutation, then
    :data:`SWITCHES_PER_EDGE` × N·degree proposed switches (links j→i, l→k become l→i, j→k
    when that makes no self-loop and no repeated link), which keep every degree."""
    rng = np.random.default_rng(seed)
    perm = rng.permutation(n)
    recv = np.repeat(np.arange(n), degree)
    send = (recv - np.tile(np.arange(1, degree + 1), n)) % n
    recv, send = perm[recv], perm[send]
    a = np.zeros((n, n), bool)
    a[recv, send] = True
    n_edges = len(recv)
    pairs = rng.integers(0, n_edges, size=(SWITCHES_PER_EDGE * n_edges, 2)) if n_edges else ()
    for e, f in pairs:
        i, j, k, el = recv[e], send[e], recv[f], send[f]
        if i == el or k == j or a[i, el] or a[k, j]:
            continue
        a[i, j] = a[k, el] = False
        a[i, el] = a[k, j] = True
        send[e], send[f] = el, j
    return a.astype(float), pinning(n, pinned)


def erdos_renyi(n: int, p: float, pinned: int = 1,
                seed: int = 0) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Directed Erdős–Rényi graph: each ordered pair (i, j), i ≠ j, is a link (i receives from
    j) independently with probability ``p``, drawn as ``default_rng(seed).random((N, N)) < p``."""
    a = np.random.default_rng(seed).random((n, n)) < p
    np.fill_diagonal(a, False)
    return a.astype(float), pinning(n, pinned)


def unreachable_from_leader(a: np.ndarray, b: np.ndarray) -> list[int]:
    """1-based followers with no directed path from the leader (breadth-first search from the
    pinned followers along links j → i, ``a[i, j] > 0``)."""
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


def has_spanning_tree(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether every follower is reachable from the leader (a spanning tree rooted at it)."""
    return not unreachable_from_leader(a, b)


def describe(topology: str, n: int, pinned: int, degree: int | None = None,
             p: float | None = None) -> str:  # fmt: skip
    """``"graph.topology = 'NAME' (PARAMS)"``, the head of every message about a topology."""
    params = {"degree": degree, "p": p}
    extra = "".join(
        f", {name} = {params[name]}" for name in ("degree", "p") if PARAMETERS.get(topology) == name
    )
    return f"graph.topology = {topology!r} (n_agents = {n}, pinned = {pinned}{extra})"


def check_parameters(topology: str, n: int, pinned: int, degree: int | None,
                     p: float | None) -> None:  # fmt: skip
    """Refuse, in one line, parameters that do not fit ``topology`` over ``n`` followers."""
    check_choice("graph.topology", topology, TOPOLOGIES)
    if not 1 <= pinned <= n:
        raise ScenarioError(
            f"graph.pinned = {pinned} is not allowed; allowed: 1..{n} (followers that hear the "
            f"leader, n_agents = {n})"
        )
    if topology == "random-regular":
        if degree is None:
            raise ScenarioError("graph.topology = 'random-regular' needs graph.degree")
        if n < 2:
            raise ScenarioError("graph.topology = 'random-regular' needs n_agents >= 2")
        if not 1 <= degree <= n - 1:
            raise ScenarioError(
                f"graph.degree = {degree} is not allowed for n_agents = {n}; allowed: 1..{n - 1} "
                "(each follower receives from degree others)"
            )
    if topology == "erdos-renyi" and p is None:
        raise ScenarioError("graph.topology = 'erdos-renyi' needs graph.p")


def generate(topology: str, n: int, pinned: int = 1, degree: int | None = None,
             p: float | None = None, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """``(A, b)`` of ``topology`` over ``n`` followers, with a spanning tree rooted at the
    leader. A random draw without one is redrawn with seed + 1, seed + 2, … up to
    :data:`MAX_DRAWS` seeds in all, then refused (:class:`ScenarioError`, one line naming the
    topology, its parameters and the seeds tried). The arrays are fresh copies."""
    a, b, _ = draw(topology, n, pinned, degree, p, seed)
    return a.copy(), b.copy()


def draw(topology: str, n: int, pinned: int = 1, degree: int | None = None,
         p: float | None = None, seed: int = 0) -> tuple[np.ndarray, np.ndarray, int]:  # fmt: skip
    """:func:`generate`'s ``(A, b)`` and the seed that drew them (``seed`` itself for a fixed
    topology). The arrays are shared between calls with the same arguments: do not write to
    them."""
    check_parameters(topology, n, pinned, degree, p)
    return _draw(topology, n, pinned, degree, p, seed)


@lru_cache(maxsize=64)
def _draw(topology: str, n: int, pinned: int, degree: int | None, p: float | None,
          seed: int) -> tuple[np.ndarray, np.ndarray, int]:  # fmt: skip
    fixed = {"ring": ring, "line": line, "star": star, "complete": complete}
    tries = range(seed, seed + MAX_DRAWS) if topology in RANDOM_TOPOLOGIES else (seed,)
    for s in tries:
        if topology == "random-regular":
            a, b = random_regular(n, degree, pinned, s)
        elif topology == "erdos-renyi":
            a, b = erdos_renyi(n, p, pinned, s)
        else:
            a, b = fixed[topology](n, pinned)
        if has_spanning_tree(a, b):
            a.flags.writeable = b.flags.writeable = False
            return a, b, s
    where = f"seeds {seed}..{tries[-1]}" if len(tries) > 1 else f"seed {seed}"
    raise_ = f"graph.{PARAMETERS[topology]} or " if topology in PARAMETERS else ""
    raise ScenarioError(
        f"{describe(topology, n, pinned, degree, p)}: no draw of {where} has a spanning tree "
        f"rooted at the leader; raise {raise_}graph.pinned, or choose another graph.seed"
    )
