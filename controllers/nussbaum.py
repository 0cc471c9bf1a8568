"""Nussbaum functions for an unknown control direction (paper eq. 3.35; docs/model.md §6.3).

A Nussbaum function ``N`` is smooth with::

    sup_{k > 0} (1/k) int_0^k N(s) ds = +inf,      inf_{k > 0} (1/k) int_0^k N(s) ds = -inf

so the gain ``u = N(kappa) v / rho_hat`` with ``d kappa/dt = gamma_kappa z v`` can find either
sign of the control coefficient. Two are provided:

- ``"exp-cos"`` (default, the paper's eq. 3.35 with the OCR-lost exponent restored, docs/model.md §9):
  ``N(kappa) = exp(kappa**2 / 2) cos(pi kappa / 2)``.
- ``"square-cos"``: ``N(kappa) = kappa**2 cos(kappa)``.

Bounding kappa (docs/model.md §6.3: "kappa is bounded so N never overflows"): a controller keeps its
``kappa`` state in ``[-bound, bound]`` with :func:`clip_kappa`. Each function carries a
``kappa_bound`` at which its envelope reaches 1e6 and the sign range is covered:

- exp-cos: ``sqrt(2 ln 1e6) = 5.2565``, so ``exp(kappa**2/2) <= 1e6``. Not the round 5.0:
  ``N(5) = exp(12.5) cos(5 pi / 2) = 0``, so a kappa parked at 5 would switch the control off,
  and on ``[-5, 5]`` the negative part of ``N`` only reaches -17.5 (positive: 3.1e4). On
  ``[-5.2565, 5.2565]``, ``N`` spans about ``[-3.9e5, 3.1e4]`` and the running mean
  ``(1/k) int_0^k N`` spans about ``[-3250, 3414]``.
- square-cos: 1000, so ``kappa**2 <= 1e6``.

Clipping replaces the unbounded search of the theory by a search over that range, which
offers large gains of both signs; the Nussbaum argument itself assumes unbounded kappa, so a
controller whose kappa sits at the bound is outside the theory (measure it, don't assume it).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mas_envs.config.validation import did_you_mean

FloatArray = NDArray[np.float64]

DEFAULT_NUSSBAUM = "exp-cos"
# exp(kappa**2 / 2) <= 1e6 for |kappa| <= DEFAULT_KAPPA_BOUND (see the module docstring).
DEFAULT_KAPPA_BOUND = math.sqrt(2.0 * math.log(1e6))


def _as_kappa(kappa: ArrayLike) -> FloatArray:
    try:
        return np.asarray(kappa, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"kappa must be real numbers; got {kappa!r}") from err


def exp_cos(kappa: ArrayLike) -> FloatArray:
    """``N(kappa) = exp(kappa**2 / 2) cos(pi kappa / 2)`` (eq. 3.35), elementwise.

    ``N(0) = 1``; zeros at odd integers. Overflows (inf, with numpy's warning) for
    ``|kappa| > 37.7``: clip kappa first (:func:`clip_kappa`).
    """
    k = _as_kappa(kappa)
    return np.exp(0.5 * k * k) * np.cos(0.5 * np.pi * k)


def exp_cos_zero_distance(kappa: ArrayLike) -> FloatArray:
    """Distance from ``kappa`` to the nearest zero of :func:`exp_cos` (the odd integers)."""
    y = np.mod(_as_kappa(kappa) - 1.0, 2.0)
    return np.minimum(y, 2.0 - y)


def square_cos(kappa: ArrayLike) -> FloatArray:
    """``N(kappa) = kappa**2 cos(kappa)``, elementwise (a Nussbaum alternative to eq. 3.35).

    ``N(0) = 0``; ``(1/k) int_0^k N = k sin k + 2 cos k - 2 sin(k) / k``.
    """
    k = _as_kappa(kappa)
    return k * k * np.cos(k)


def square_cos_zero_distance(kappa: ArrayLike) -> FloatArray:
    """Distance from ``kappa`` to the nearest zero of :func:`square_cos` (0, where the gain
    vanishes without changing sign, and π/2 + jπ)."""
    k = _as_kappa(kappa)
    y = np.mod(k - 0.5 * np.pi, np.pi)
    return np.minimum(np.abs(k), np.minimum(y, np.pi - y))


@dataclass(frozen=True)
class NussbaumFunction:
    """A named Nussbaum function with the kappa bound that keeps it finite.

    Attributes
    ----------
    name : str
        Registry name.
    formula : str
        The formula, for logs and plots.
    kappa_bound : float
        Bound for :func:`clip_kappa` (|N| <= about 1e6 inside it).
    function : callable
        Vectorised ``N``: array of kappa, any shape -> array of the same shape.
    zero_distance : callable
        Vectorised distance from kappa to the nearest zero of ``N``: where the gain vanishes,
        and (at every zero but square-cos's κ = 0, which it only touches) where its sign — the
        control direction the law assumes — changes.
    max_zero_distance : float
        The largest value ``zero_distance`` takes (half the widest gap between zeros).
    """

    name: str
    formula: str
    kappa_bound: float
    function: Callable[[ArrayLike], FloatArray]
    zero_distance: Callable[[ArrayLike], FloatArray]
    max_zero_distance: float

    def __call__(self, kappa: ArrayLike) -> FloatArray:
        """``N(kappa)``, elementwise; clip kappa with ``kappa_bound`` to keep it finite."""
        return self.function(kappa)


NUSSBAUM_FUNCTIONS: dict[str, NussbaumFunction] = {
    "exp-cos": NussbaumFunction(
        "exp-cos",
        "exp(kappa^2/2) cos(pi kappa/2)",
        DEFAULT_KAPPA_BOUND,
        exp_cos,
        exp_cos_zero_distance,
        1.0,  # zeros at the odd integers: at most 1 from one
    ),
    "square-cos": NussbaumFunction(
        "square-cos",
        "kappa^2 cos(kappa)",
        1000.0,
        square_cos,
        square_cos_zero_distance,
        0.5 * np.pi,  # zeros π apart (π/2 + jπ), and 0: at most π/2 from one
    ),  # fmt: skip
}


def get_nussbaum(name: str = DEFAULT_NUSSBAUM) -> NussbaumFunction:
    """The Nussbaum function registered as ``name`` (see ``NUSSBAUM_FUNCTIONS``).

    Raises
    ------
    ValueError
        For an unknown name, listing the allowed names and the closest match.
    """
    try:
        return NUSSBAUM_FUNCTIONS[name]
    except (KeyError, TypeError):
        allowed = sorted(NUSSBAUM_FUNCTIONS)
        hint = did_you_mean(str(name), allowed)
        raise ValueError(f"unknown Nussbaum function {name!r}; allowed: {allowed}{hint}") from None


def clip_kappa(kappa: ArrayLike, bound: float = DEFAULT_KAPPA_BOUND) -> FloatArray:
    """Clip the Nussbaum argument to ``[-bound, bound]`` so ``N(kappa)`` stays finite.

    Parameters
    ----------
    kappa : array_like
        Nussbaum argument(s), any shape. ``+-inf`` maps to ``+-bound``; NaN stays NaN.
    bound : float
        Positive finite bound. Default ``DEFAULT_KAPPA_BOUND = sqrt(2 ln 1e6)``, at which
        ``exp(kappa**2 / 2) = 1e6`` (the exp-cos function's ``kappa_bound``; use
        ``get_nussbaum(name).kappa_bound`` for the others).

    Returns
    -------
    ndarray (or float64 scalar for scalar input)
    """
    try:
        b = float(bound)
    except (TypeError, ValueError) as err:
        raise ValueError(f"bound must be a positive finite number; got {bound!r}") from err
    if not (math.isfinite(b) and b > 0.0):
        raise ValueError(f"bound must be a positive finite number; got {bound!r}")
    return np.clip(_as_kappa(kappa), -b, b)
