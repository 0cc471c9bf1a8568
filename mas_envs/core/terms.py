"""Row indices and the scalar formula of every right-hand-side term (docs/model.md §1-4).

Each fault / attack family compiles to a fixed-width row of generic coefficients whose names
are declared beside it (:data:`~mas_envs.core.faults.GAIN_GENERIC`, …); the index constants
below are derived from those names, so a kernel reads ``g[i, q, G_ONSET, e]``, never
``g[i, q, 7, e]``. The ``inline="always"`` functions hold each term's formula once, for the
block kernel (:mod:`mas_envs.core.kernel`, slot loop innermost). The sin/cos a term needs is
evaluated by the caller (fast or libm-checked) and passed in.
"""

from __future__ import annotations

import numba as nb

from mas_envs.core.attacks import CHANNEL_GAIN_GENERIC, INJECTION_GENERIC, SENSOR_GENERIC
from mas_envs.core.faults import BIAS_GENERIC, GAIN_GENERIC
from mas_envs.core.jit import JIT_INLINE
from mas_envs.core.plant import CODE_CUBIC, CODE_LINEAR, CODE_SIN, CODE_TANH, CODE_X_COS, CODE_X_SIN

# gain fault row ρ (eq. 2.4, faults.py)
G_BASE, G_AMP, G_STATE_COEF, G_FREQ, G_PHASE, G_RATE, G_FLOOR, G_ONSET, G_END = (
    GAIN_GENERIC.index(n)
    for n in ("base", "amp", "state_coef", "freq", "phase", "rate", "floor", "onset", "end")
)
# bias fault row ζ (eq. 2.4)
B_OFFSET, B_AMP, B_FREQ, B_PHASE, B_ONSET, B_END = (
    BIAS_GENERIC.index(n) for n in ("offset", "amp", "freq", "phase", "onset", "end")
)
# channel gain row d (eq. 2.3)
C_OUTSIDE, C_INSIDE, C_ONSET, C_END = (
    CHANNEL_GAIN_GENERIC.index(n) for n in ("outside", "inside", "onset", "end")
)
# channel injection row Ω (eq. 2.3)
J_AMP, J_FREQ, J_STATE_COEF, J_PHASE, J_ONSET, J_END = (
    INJECTION_GENERIC.index(n) for n in ("amp", "freq", "state_coef", "phase", "onset", "end")
)
# sensor deception row Γ, a (eq. 2.2)
S_ADDITIVE, S_AMP, S_W1, S_PHASE, S_W2, S_OFFSET, S_STATE_MASK, S_ONSET, S_END = (
    SENSOR_GENERIC.index(n)
    for n in ("additive", "amp", "w1", "phase", "w2", "offset", "state_mask", "onset", "end")
)
#: plant term table columns (plant.py): coefficient, frequency, input state
P_COEF, P_FREQ, P_INPUT = 0, 1, 2
#: disturbance table columns: amplitude, frequency, phase
D_AMP, D_FREQ, D_PHASE = 0, 1, 2
#: columns of the per-step signals (ρ, ζ, d, Ω, u_applied)
SIG_RHO, SIG_ZETA, SIG_D, SIG_OMEGA, SIG_U_APPLIED = range(5)


@nb.njit(**JIT_INLINE)
def plant_term(code, coef, xj, trig):
    """One term of f_ik (§1): ``trig`` is sin(fr·xj) (x_sin, sin), cos(fr·xj) (x_cos) or
    tanh(fr·xj) (tanh), unused by the others."""
    if code == CODE_X_SIN or code == CODE_X_COS:
        return coef * xj * trig
    if code == CODE_LINEAR:
        return coef * xj
    if code == CODE_SIN or code == CODE_TANH:
        return coef * trig
    if code == CODE_CUBIC:
        return coef * xj * xj * xj
    return 0.0


@nb.njit(**JIT_INLINE)
def gain_arg(state_coef, freq, phase, x1, t):
    """Argument of the gain fault's sine: ``state_coef·x_i1 + freq·t + phase``."""
    return state_coef * x1 + freq * t + phase


@nb.njit(**JIT_INLINE)
def gain_term(base, amp, rate, floor, onset, t, s):
    """ρ term = ``max(floor, base + rate·(t - onset) + amp·s)``, ``s`` = sin(:func:`gain_arg`)."""
    v = base + rate * (t - onset)
    v += amp * s
    return max(floor, v)


@nb.njit(**JIT_INLINE)
def bias_add(zeta, offset, amp, c, inside):
    """ζ + (offset + amp·c) inside the window, ``c`` = cos(freq·t + phase)."""
    zeta += offset if inside else 0.0
    zeta += amp * c if inside else 0.0
    return zeta


@nb.njit(**JIT_INLINE)
def injection_arg(freq, state_coef, phase, x1, t):
    """Argument of the channel injection's sine: ``freq·t + state_coef·x_i1 + phase``."""
    return freq * t + state_coef * x1 + phase


@nb.njit(**JIT_INLINE)
def applied(rho, zeta, d, om, u):
    """``u^app = ρ·(d·u + Ω) + ζ`` (eq. 2.3-2.4)."""
    return rho * (d * u + om) + zeta
