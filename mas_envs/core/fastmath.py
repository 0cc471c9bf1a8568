"""sin / cos that LLVM can vectorise inside numba loops.

A call to libm's ``sin`` inside a numba loop costs about 20 ns here and stops the loop from
vectorising. These versions are branch-free on the plant's argument range, so a loop over envs
compiles to SIMD code (about 3 ns per element):

1. Cody–Waite reduction: ``n = round(x·2/π)``, ``r = x - n·(π/2)`` with π/2 split in three
   parts (fdlibm's ``pio2_1``, ``pio2_2``, ``pio2_3``; the first has 33 significant bits, so
   ``n·pio2_1`` is exact for ``|n| < 2^20``), leaving ``|r| <= π/4``;
2. fdlibm's minimax polynomials ``__kernel_sin`` / ``__kernel_cos`` on ``[-π/4, π/4]``;
3. the quadrant ``n mod 4`` selects ``±sin r`` or ``±cos r`` (selects, not branches).

Error: at most a few units in the last place against libm for ``|x| <= FAST_RANGE`` (tested in
``tests/test_fastmath.py`` against ``math.sin`` / ``math.cos``). Beyond ``FAST_RANGE`` the
reduction loses accuracy: ``sin_checked`` / ``cos_checked`` fall back to libm there (and for
NaN / inf). The kernel uses the branch-free versions in its loops and switches a whole block to
the checked ones when a state argument leaves the range (a state that has already diverged by
orders of magnitude) or a scenario's time arguments could.
"""

from __future__ import annotations

import math

import numba as nb

from mas_envs.core.jit import JIT_INLINE

#: |x| up to which the fast path is used (2^19·π/2, fdlibm's "medium" reduction range)
FAST_RANGE = 823549.6

_INVPIO2 = 6.36619772367581382433e-01
_PIO2_1 = 1.57079632673412561417e00
_PIO2_2 = 6.07710050630396597660e-11
_PIO2_3 = 2.02226624871116645580e-21

_S1 = -1.66666666666666324348e-01
_S2 = 8.33333333332248946124e-03
_S3 = -1.98412698298579493134e-04
_S4 = 2.75573137070700676789e-06
_S5 = -2.50507602534068634195e-08
_S6 = 1.58969099521155010221e-10

_C1 = 4.16666666666666019037e-02
_C2 = -1.38888888888741095749e-03
_C3 = 2.48015872894767294178e-05
_C4 = -2.75573143513906633035e-07
_C5 = 2.08757232129817482790e-09
_C6 = -1.13596475577881948265e-11


@nb.njit(**JIT_INLINE)
def _reduce(x):
    """``(r, q)``: ``x = n·π/2 + r`` with ``|r| <= π/4`` and the quadrant ``q = n mod 4`` as a
    float in {0, 1, 2, 3} (exact: ``n`` is an integer below 2^20; a float, because a
    float-to-int conversion per element keeps the loop from vectorising well)."""
    n = math.floor(x * _INVPIO2 + 0.5)
    r = ((x - n * _PIO2_1) - n * _PIO2_2) - n * _PIO2_3
    return r, n - 4.0 * math.floor(n * 0.25)


@nb.njit(**JIT_INLINE)
def _ksin(r):
    z = r * r
    return r + r * z * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))


@nb.njit(**JIT_INLINE)
def _kcos(r):
    z = r * r
    hz = 0.5 * z
    w = 1.0 - hz
    # fdlibm's correction: (1 - w) - hz recovers the rounding error of 1 - hz
    return w + (
        ((1.0 - w) - hz) + z * z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6)))))
    )


@nb.njit(**JIT_INLINE)
def fsin(x):
    """sin(x) for ``|x| <= FAST_RANGE``, branch-free (vectorisable); undefined beyond it and
    for NaN / ±inf (use :func:`sin_checked` there)."""
    r, q = _reduce(x)
    s, c = _ksin(r), _kcos(r)
    v = c if (q == 1.0) | (q == 3.0) else s
    return -v if q >= 2.0 else v


@nb.njit(**JIT_INLINE)
def fcos(x):
    """cos(x) for ``|x| <= FAST_RANGE``, branch-free (vectorisable); undefined beyond it and
    for NaN / ±inf (use :func:`cos_checked` there)."""
    r, q = _reduce(x)
    s, c = _ksin(r), _kcos(r)
    v = s if (q == 1.0) | (q == 3.0) else c
    return -v if (q == 1.0) | (q == 2.0) else v


@nb.njit(**JIT_INLINE)
def sin_checked(x):
    """:func:`fsin`, or libm's sin beyond ``FAST_RANGE`` (a branch: not for inner loops)."""
    return fsin(x) if abs(x) <= FAST_RANGE else math.sin(x)


@nb.njit(**JIT_INLINE)
def cos_checked(x):
    """:func:`fcos`, or libm's cos beyond ``FAST_RANGE``."""
    return fcos(x) if abs(x) <= FAST_RANGE else math.cos(x)
