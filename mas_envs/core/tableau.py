"""The explicit Runge–Kutta methods the kernels integrate with (docs/model.md §2 step 6), as
Butcher tableaux both kernels read.

A substep of length h from (t, x) evaluates the stages

    k_s = ẋ(t + c_s·h,  x + Σ_{j<s} (h·a_sj)·k_j)        (zero a_sj skipped)

and ends at ``x + (h / den)·Σ_s w_s·k_s`` (zero w_s skipped), the weights kept as integers
over one denominator so that RK4 and Euler give the same bits as their textbook one-line forms
(``x + h/6·(k1 + 2k2 + 2k3 + k4)``, ``x + h·k1``).

* ``euler``: one stage, order 1.
* ``rk4``: the classical fourth-order method, 4 stages.
* ``rk6``: Butcher's sixth-order method with 7 stages (J. C. Butcher, "On Runge-Kutta processes
  of high order", J. Austral. Math. Soc. 4, 1964; Hairer, Nørsett & Wanner, *Solving ODEs I*,
  §II.5, the 7-stage order-6 example), the default: one 10 ms step of it is as accurate as four
  2.5 ms RK4 steps (docs/accuracy.md) for 7 instead of 16 right-hand-side evaluations.
"""

from __future__ import annotations

import numpy as np

#: integrator names, in the order of their codes (the kernels take the code)
INTEGRATORS = ("euler", "rk4", "rk6")
#: the most stages of any method (the kernels' scratch size)
MAX_STAGES = 7

_TABLEAUX = {
    "euler": ([0.0], [[]], [1.0], 1.0),
    "rk4": (
        [0.0, 0.5, 0.5, 1.0],
        [[], [0.5], [0.0, 0.5], [0.0, 0.0, 1.0]],
        [1.0, 2.0, 2.0, 1.0],
        6.0,
    ),
    "rk6": (
        [0.0, 1 / 3, 2 / 3, 1 / 3, 0.5, 0.5, 1.0],
        [
            [],
            [1 / 3],
            [0.0, 2 / 3],
            [1 / 12, 1 / 3, -1 / 12],
            [-1 / 16, 9 / 8, -3 / 16, -3 / 8],
            [0.0, 9 / 8, -3 / 8, -3 / 4, 1 / 2],
            [9 / 44, -9 / 11, 63 / 44, 18 / 11, 0.0, -16 / 11],
        ],
        [11.0, 0.0, 81.0, 81.0, -32.0, -32.0, 11.0],
        120.0,
    ),
}


def _tables() -> tuple[np.ndarray, ...]:
    n = len(INTEGRATORS)
    stages = np.zeros(n, np.int64)
    c = np.zeros((n, MAX_STAGES))
    a = np.zeros((n, MAX_STAGES, MAX_STAGES))
    w = np.zeros((n, MAX_STAGES))
    den = np.ones(n)
    for code, name in enumerate(INTEGRATORS):
        cs, rows, ws, d = _TABLEAUX[name]
        stages[code] = len(cs)
        c[code, : len(cs)] = cs
        for s, row in enumerate(rows):
            a[code, s, : len(row)] = row
        w[code, : len(ws)] = ws
        den[code] = d
    return stages, c, a, w, den


#: per code: the number of stages, the stage times c (fraction of h), the stage matrix a
#: (fraction of h), the integer weights w and their denominator
STAGES, C, A, W, DEN = _tables()


def method_code(name: str) -> int:
    """The kernels' code of integrator ``name`` (one of :data:`INTEGRATORS`)."""
    return INTEGRATORS.index(name)
