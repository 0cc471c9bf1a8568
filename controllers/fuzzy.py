"""Fuzzy logic system: Gaussian memberships and the normalised fuzzy basis.

Paper eq. (2.26)–(2.27) and (5.3)–(5.4); project ``docs/model.md`` §6.1.

Each input ``v_k`` has ``L`` Gaussian membership functions (eq. 5.3)::

    mu_l(v) = exp(-(v - c_l)**2 / (2 sigma**2)),     l = 1..L

(paper: ``L = 11`` centres ``c = -5..5``, ``sigma = 1``). A rule ``j`` picks one membership
function per input, and the normalised fuzzy basis (eq. 2.27, 5.4) and the approximator
(eq. 2.26) are::

    phi_j(v) = prod_k mu_{j_k}(v_k) / sum_j prod_k mu_{j_k}(v_k),      f_hat(v) = H_hat^T phi(v)

Rule layouts (``FuzzyBasis.layout``):

- ``"grid"``: every combination of one centre per input, ``L**n_inputs`` rules in C order
  (input 1 varies slowest): rule ``j = j_1 L**(n-1) + ... + j_n`` uses centre ``j_k`` on input
  ``k``, so ``phi.reshape(..., L, L, ..., L)[..., j_1, ..., j_n]`` is that rule.
- ``"diagonal"``: the paper's literal rule list, ``L`` rules, rule ``j`` uses centre ``j`` on
  every input (docs/model.md §9). Since ``sum_k (v_k - c)**2 = n (mean(v) - c)**2 + const``, this basis
  depends on ``v`` only through ``mean(v)``: it is the 1-D basis at ``mean(v)`` with width
  ``sigma / sqrt(n_inputs)``, and can only represent functions of ``v_1 + ... + v_n``.
- one input: ``"grid"`` and ``"diagonal"`` coincide.

Numerical safety: everything is computed from log-memberships ``-(v - c)**2 / (2 sigma**2)`` with
the maximum subtracted before exponentiating (log-sum-exp), so ``phi`` is finite, non-negative
and sums to 1 for every finite input; far from the centres all weight goes to the nearest rule.
The grid normaliser factorises over inputs, so the per-input factors are normalised separately
and multiplied: the same ``phi`` with ``n L`` exponentials instead of ``L**n``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from operator import index

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mas_envs.config.validation import did_you_mean

LAYOUTS = ("grid", "diagonal")
MAX_GRID_RULES = 1_000_000
PAPER_CENTRES: tuple[float, ...] = tuple(float(c) for c in range(-5, 6))
PAPER_SIGMA = 1.0

# exp(-800) is exactly 0.0 in float64: a rule this far behind the best one has zero weight.
_ZERO_WEIGHT_LOG_GAP = 800.0


def _as_float_array(value: ArrayLike, name: str) -> NDArray[np.float64]:
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be real numbers; got {value!r}") from err


def _validated_centres(centres: Sequence[float] | ArrayLike) -> tuple[float, ...]:
    arr = _as_float_array(centres, "centres")
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(
            f"centres must be a non-empty 1-D sequence of numbers; got shape {arr.shape} "
            f"({centres!r}). Example: centres=tuple(range(-5, 6))"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"centres must all be finite; got {centres!r}")
    return tuple(float(c) for c in arr)


def _validated_sigma(sigma: float) -> float:
    try:
        value = float(sigma)
    except (TypeError, ValueError) as err:
        raise ValueError(f"sigma must be a positive finite number; got {sigma!r}") from err
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"sigma must be a positive finite number; got {sigma!r}")
    return value


def gaussian_membership(
    v: ArrayLike, centres: Sequence[float] | ArrayLike, sigma: float
) -> NDArray[np.float64]:
    """Gaussian membership values ``mu_l(v) = exp(-(v - c_l)**2 / (2 sigma**2))`` (eq. 5.3).

    Parameters
    ----------
    v : array_like, shape (...)
        Input values (any shape, no trailing input axis needed).
    centres : sequence of float, length L
        Centres ``c_l``; non-empty, finite.
    sigma : float
        Common width, > 0.

    Returns
    -------
    ndarray, shape (..., L)
        Membership values in [0, 1]; 1 at a centre, ``exp(-1/2)`` at ``c_l +- sigma``, and 0.0
        (not NaN) far away, including for ``v = +-inf``.
    """
    c = np.asarray(_validated_centres(centres))
    s = _validated_sigma(sigma)
    x = _as_float_array(v, "v")
    # (v - c)**2 overflowing to inf means mu = 0, which exp(-inf) gives
    with np.errstate(over="ignore"):
        z = (x[..., None] - c) / s
        return np.exp(-0.5 * z * z)


def _normalised_memberships(
    x: NDArray[np.float64],
    centres: NDArray[np.float64],
    sigma: float,
    lo: float,
    hi: float,
) -> NDArray[np.float64]:
    """1-D normalised basis ``mu_l(x) / sum_l mu_l(x)`` in log space, (K, B) -> (K, L, B).

    ``centres`` has shape (L, 1). The batch axis is innermost so that the reductions over the
    few centres run as long vectorised loops.
    """
    # Beyond [lo, hi] the result is already exactly one-hot, so clipping changes nothing and
    # keeps the square below overflow for any input.
    z = np.clip(x, lo, hi)[:, None, :] - centres
    z /= sigma
    log_w = np.multiply(z, z, out=z)
    log_w *= -0.5
    log_w -= log_w.max(axis=1, keepdims=True)
    w = np.exp(log_w, out=log_w)
    w /= w.sum(axis=1, keepdims=True)
    return w


def _clip_range(centres: NDArray[np.float64], sigma: float) -> tuple[float, float]:
    """Input interval outside which the normalised 1-D basis is exactly one-hot (see above)."""
    distinct = np.unique(centres)
    margin = sigma
    if distinct.size > 1:
        # At distance D past the outer centre the next centre (gap >= min_gap) trails by
        # at least D * min_gap / sigma**2 in log-weight.
        min_gap = float(np.min(np.diff(distinct)))
        margin = max(margin, _ZERO_WEIGHT_LOG_GAP * sigma * sigma / min_gap)
    lo, hi = float(distinct[0]) - margin, float(distinct[-1]) + margin
    z_span = (hi - lo) / sigma
    if not math.isfinite(z_span * z_span):
        raise ValueError(
            f"sigma={sigma!r} is too extreme for centres spanning [{distinct[0]}, {distinct[-1]}]:"
            " the log-memberships would overflow. Use a sigma comparable to the centre spacing."
        )
    return lo, hi


@dataclass(frozen=True)
class FuzzyBasis:
    """Normalised Gaussian fuzzy basis ``phi(v)`` (eq. 2.27, 5.3–5.4; docs/model.md §6.1).

    Parameters
    ----------
    centres : tuple of float, length L
        Membership-function centres, shared by every input. Default: the paper's ``-5..5``.
        Stored as a tuple of floats; duplicates are allowed (they duplicate rules).
    sigma : float
        Common Gaussian width, > 0. Default: the paper's 1.0.
    n_inputs : int
        Number of inputs ``n`` (the trailing axis of ``v``), >= 1.
    layout : {"grid", "diagonal"}
        ``"grid"``: ``L**n`` rules, C order (input 1 slowest), at most 1e6 rules.
        ``"diagonal"``: the paper's literal list, ``L`` rules, rule j uses centre j on every
        input. See the module docstring.

    Calling the basis maps ``v`` of shape ``(..., n_inputs)`` to ``phi`` of shape
    ``(..., n_rules)``: finite, >= 0, summing to 1 for every finite input, however far from
    the centres. Non-finite input (NaN, +-inf) raises ``ValueError``.
    """

    centres: tuple[float, ...] = PAPER_CENTRES
    sigma: float = PAPER_SIGMA
    n_inputs: int = 1
    layout: str = "grid"
    _centres_array: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    _centres_column: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    _basis_sigma: float = field(init=False, repr=False, compare=False)
    _clip: tuple[float, float] = field(init=False, repr=False, compare=False)
    _n_rules: int = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        centres = _validated_centres(self.centres)
        sigma = _validated_sigma(self.sigma)
        try:
            n_inputs = index(self.n_inputs)
        except TypeError as err:
            raise ValueError(f"n_inputs must be an integer >= 1; got {self.n_inputs!r}") from err
        if n_inputs < 1:
            raise ValueError(f"n_inputs must be an integer >= 1; got {self.n_inputs!r}")
        if self.layout not in LAYOUTS:
            hint = did_you_mean(str(self.layout), LAYOUTS)
            raise ValueError(f"unknown layout {self.layout!r}; allowed: {LAYOUTS}{hint}")

        n_centres = len(centres)
        if self.layout == "grid":
            n_rules = 1
            for _ in range(n_inputs if n_centres > 1 else 0):
                n_rules *= n_centres
                if n_rules > MAX_GRID_RULES:
                    raise ValueError(
                        f"layout='grid' with {n_centres} centres and n_inputs={n_inputs} gives "
                        f"{n_centres}**{n_inputs} rules, more than the allowed {MAX_GRID_RULES}; "
                        "use fewer centres, fewer inputs, or layout='diagonal'"
                    )
            basis_sigma = sigma
        else:
            n_rules = n_centres
            basis_sigma = sigma / math.sqrt(n_inputs)  # diagonal = 1-D basis at mean(v)
        centres_array = np.asarray(centres, dtype=np.float64)
        centres_array.flags.writeable = False

        object.__setattr__(self, "centres", centres)
        object.__setattr__(self, "sigma", sigma)
        object.__setattr__(self, "n_inputs", n_inputs)
        object.__setattr__(self, "_centres_array", centres_array)
        object.__setattr__(self, "_centres_column", centres_array[:, None])
        object.__setattr__(self, "_basis_sigma", basis_sigma)
        object.__setattr__(self, "_clip", _clip_range(centres_array, basis_sigma))
        object.__setattr__(self, "_n_rules", n_rules)

    @property
    def n_rules(self) -> int:
        """Number of rules: ``L**n_inputs`` for ``"grid"``, ``L`` for ``"diagonal"``."""
        return self._n_rules

    def _checked_input(self, v: ArrayLike) -> NDArray[np.float64]:
        x = _as_float_array(v, "v")
        if x.ndim == 0 or x.shape[-1] != self.n_inputs:
            raise ValueError(
                f"v must have shape (..., n_inputs) with n_inputs={self.n_inputs}; got shape "
                f"{x.shape}. Add a trailing axis for a single input, e.g. v[..., None]."
            )
        if not np.isfinite(x).all():
            raise ValueError("v must be finite; it contains NaN or +-inf")
        return x

    def __call__(self, v: ArrayLike) -> NDArray[np.float64]:
        """Normalised basis ``phi(v)`` (eq. 2.27, 5.4).

        Parameters
        ----------
        v : array_like, shape (..., n_inputs)

        Returns
        -------
        ndarray, shape (..., n_rules)
            Non-negative, finite, each row summing to 1.
        """
        x = self._checked_input(v)
        batch, n = x.shape[:-1], self.n_inputs
        flat = x.reshape(-1, n).T  # (n, B)
        args = (self._centres_column, self._basis_sigma, *self._clip)
        if self.layout == "diagonal" or n == 1:
            if n == 1:
                mean = flat
            else:  # summing v / n overflows only when the mean is near +-1.8e308: clipped
                with np.errstate(over="ignore"):
                    mean = np.sum(flat / n, axis=0, keepdims=True)
            phi = _normalised_memberships(mean, *args)[0].T
            return np.ascontiguousarray(phi).reshape(*batch, self.n_rules)
        per_input = _normalised_memberships(flat, *args)  # (n, L, B)
        rules = per_input[0]
        for k in range(1, n - 1):  # loops over inputs; the rules are broadcast, C order
            rules = rules[:, None, :] * per_input[k]
            rules = rules.reshape(rules.shape[0] * rules.shape[1], -1)
        phi = np.einsum("ib,jb->bij", rules, per_input[-1], order="C")
        return phi.reshape(*batch, self.n_rules)

    def membership(self, v: ArrayLike) -> NDArray[np.float64]:
        """Per-input membership values ``mu_l(v_k)`` (eq. 5.3), unnormalised, e.g. for plots.

        Parameters
        ----------
        v : array_like, shape (..., n_inputs)

        Returns
        -------
        ndarray, shape (..., n_inputs, L)
        """
        x = self._checked_input(v)
        return gaussian_membership(x, self._centres_array, self.sigma)

    def approximate(self, v: ArrayLike, weights: ArrayLike) -> NDArray[np.float64]:
        """Fuzzy approximation ``f_hat(v) = H_hat^T phi(v)`` (eq. 2.26).

        Parameters
        ----------
        v : array_like, shape (..., n_inputs)
        weights : array_like, shape (..., n_rules)
            ``H_hat``, broadcast against ``phi(v)`` (one weight vector per batch row, or one
            shared vector of shape ``(n_rules,)``).

        Returns
        -------
        ndarray, shape (...)
        """
        w = _as_float_array(weights, "weights")
        if w.ndim == 0 or w.shape[-1] != self.n_rules:
            raise ValueError(
                f"weights must have shape (..., n_rules) with n_rules={self.n_rules}; "
                f"got shape {w.shape}"
            )
        return np.einsum("...j,...j->...", self(v), w)
