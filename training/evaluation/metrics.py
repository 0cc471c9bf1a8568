"""Tracking-performance metrics (docs/model.md §7), pure numpy and vectorised.

Signals are arrays shaped ``(..., N, T_steps)``: leading batch axes (e.g. seeds),
then followers, with the time axis LAST; ``t`` is the 1-D sample grid of length
``T_steps``.  Per-follower functions reduce only the time axis and return arrays
shaped ``(..., N)``.  Non-finite samples (an episode padded with NaN after it
diverged) count as infinitely bad: outside every band, so every per-follower
metric becomes ``inf`` instead of NaN or an exception.

Team aggregation over followers (``TEAM_REDUCTIONS``): settling time, steady-state
error and max |u| take the max; control effort, IAE, ITAE and RMSE take the mean.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

TEAM_REDUCTIONS: dict[str, str] = {
    "settling_time": "max",
    "steady_state_error": "max",
    "control_effort": "mean",
    "control_effort_applied": "mean",
    "iae": "mean",
    "itae": "mean",
    "rmse": "mean",
    "max_u": "max",
}

#: team metrics reported (docs/model.md §7): results key -> compute_all key
METRICS = {
    "settling_time": "team_settling_time",
    "steady_state_error": "team_steady_state_error",
    "control_effort": "team_control_effort",
    "control_effort_applied": "team_control_effort_applied",
    "iae": "team_iae",
    "itae": "team_itae",
    "rmse": "team_rmse",
    "max_u": "team_max_u",
    "disagreement": "disagreement",
    "diverged": "diverged",
}
#: per-episode columns of a sweep chunk, sweep.csv and a benchmark task: the reported
#: metrics, then success (docs/model.md §12)
COLUMNS = (*METRICS, "success")


def _time(t: npt.ArrayLike, name: str = "t", min_len: int = 1) -> FloatArray:
    arr = np.asarray(t, dtype=float)
    if arr.ndim != 1 or arr.size < min_len:
        raise ValueError(
            f"{name} must be a 1-D array with at least {min_len} sample(s); got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must contain only finite values")
    if np.any(np.diff(arr) <= 0):
        raise ValueError(f"{name} must be strictly increasing")
    return arr


#: time samples copied at once by :func:`time_last` (64-128 were fastest at E = 1024)
_COPY_BLOCK = 64


def time_last(arr: FloatArray) -> FloatArray:
    """``arr`` as a C-contiguous array, so that every reduction over time runs in numpy's
    pairwise order whatever the input's memory layout (a Recorder's arrays are time-last views
    of time-first memory, whose reductions numpy would sum step by step: other last bits).
    Copied a block of time samples at a time: numpy's one-pass copy of such a view is 2-3x
    slower (8.2 M samples at E = 1024: 0.08 s in blocks, 0.23 s in one pass)."""
    if arr.flags.c_contiguous:
        return arr
    out = np.empty(arr.shape)
    for t0 in range(0, arr.shape[-1], _COPY_BLOCK):
        out[..., t0 : t0 + _COPY_BLOCK] = arr[..., t0 : t0 + _COPY_BLOCK]
    return out


def _signal(
    x: npt.ArrayLike, t: FloatArray, name: str, tname: str = "t", min_ndim: int = 1,
    contiguous: bool = True,
) -> FloatArray:  # fmt: skip
    arr = np.asarray(x, dtype=float)
    arr = time_last(arr) if contiguous else arr
    if arr.ndim < min_ndim:
        raise ValueError(f"{name} must have at least {min_ndim} axes; got shape {arr.shape}")
    if arr.shape[-1] != t.size:
        raise ValueError(
            f"{name} has {arr.shape[-1]} samples on its last (time) axis but "
            f"{tname} has {t.size}; they must match"
        )
    return arr


def _abs_or_inf(x: FloatArray) -> FloatArray:
    return np.where(np.isfinite(x), np.abs(x), np.inf)


def check_horizon(duration: float, where: str, t_ss: float = 10.0) -> None:
    """A clear error unless an episode of ``duration`` reaches the steady-state window
    ``t >= t_ss`` the tables measure (SSE, RMSE, disagreement: §7)."""
    if duration < t_ss:
        raise ValueError(
            f"{where} lasts {duration:g} s, but the steady-state metrics are measured over "
            f"t >= {t_ss:g} s (docs/model.md §7): give a duration of at least {t_ss:g} s "
            "(e.g. --set duration=20)"
        )


def _window(t: FloatArray, t_ss: float) -> BoolArray:
    t_ss = float(t_ss)
    if not (np.isfinite(t_ss) and t_ss <= t[-1]):
        raise ValueError(f"t_ss must be a finite time <= t[-1] = {t[-1]}; got {t_ss}")
    return t >= t_ss


def _trapezoid(t: FloatArray, f: FloatArray) -> FloatArray:
    return np.asarray(np.sum(0.5 * (f[..., 1:] + f[..., :-1]) * np.diff(t), axis=-1))


def settling_time(t: npt.ArrayLike, e: npt.ArrayLike, delta: float = 0.1) -> FloatArray:
    """Settling time ``ST = min{t_k : |e(t_j)| <= delta for all j >= k}``.

    Parameters
    ----------
    t : (T_steps,) strictly increasing sample times.
    e : (..., T_steps) tracking error ``y_i - y_r``; NaN counts as outside the band.
    delta : band half-width, ``>= 0``.

    Returns
    -------
    (...,) array: ``t[0]`` if inside from the first sample, ``inf`` if the final
    sample is outside the band (never settles), else the last entry time.
    """
    t_arr = _time(t)
    e_arr = _signal(e, t_arr, "e")
    delta = float(delta)
    if not delta >= 0:
        raise ValueError(f"delta must be a non-negative band half-width; got {delta}")
    outside = ~(np.abs(e_arr) <= delta)  # NaN compares False -> outside
    n = t_arr.size
    last_out = n - 1 - np.argmax(outside[..., ::-1], axis=-1)
    st = np.where(last_out == n - 1, np.inf, t_arr[np.minimum(last_out + 1, n - 1)])
    return np.where(outside.any(axis=-1), st, t_arr[0])


def steady_state_error(t: npt.ArrayLike, e: npt.ArrayLike, t_ss: float = 10.0) -> FloatArray:
    """Steady-state error ``SSE = max_{t in [t_ss, T]} |e(t)|`` (NaN -> ``inf``).

    ``t_ss`` must be finite and ``<= t[-1]``; returns shape ``e.shape[:-1]``.
    """
    t_arr = _time(t)
    e_arr = _signal(e, t_arr, "e")
    return np.asarray(np.max(_abs_or_inf(e_arr[..., _window(t_arr, t_ss)]), axis=-1))


def control_effort(t: npt.ArrayLike, u: npt.ArrayLike, dt: float | None = None) -> FloatArray:
    """Control effort ``CE = sqrt(int u^2 dt)`` under a zero-order hold.

    Sample ``u_k`` is held over ``[t_k, t_{k+1})``, so
    ``int u^2 dt = sum_k u_k^2 * dt_k`` with ``dt_k = t_{k+1} - t_k``; the last
    sample is held for ``dt`` (the control step; inferred as ``t[-1] - t[-2]``
    when ``None``).  The integral thus spans ``[t[0], t[-1] + dt)``.

    Parameters
    ----------
    t : (T_steps,) times at which each held value starts.
    u : (..., T_steps) input (commanded or applied); non-finite -> ``inf``.
    dt : duration of the last hold, ``> 0``.
    """
    t_arr = _time(t, min_len=1 if dt is not None else 2)
    u_arr = _signal(u, t_arr, "u")
    if dt is None:
        dt = float(t_arr[-1] - t_arr[-2])
    elif not (np.isfinite(float(dt)) and float(dt) > 0):
        raise ValueError(f"dt must be a finite control step > 0; got {dt}")
    widths = np.append(np.diff(t_arr), float(dt))
    sq = np.where(np.isfinite(u_arr), np.square(u_arr), np.inf)
    return np.asarray(np.sqrt(np.sum(sq * widths, axis=-1)))


def iae(t: npt.ArrayLike, e: npt.ArrayLike) -> FloatArray:
    """Integral absolute error ``IAE = int_{t0}^T |e(t)| dt`` (trapezoidal; NaN -> inf)."""
    t_arr = _time(t, min_len=2)
    return _trapezoid(t_arr, _abs_or_inf(_signal(e, t_arr, "e")))


def itae(t: npt.ArrayLike, e: npt.ArrayLike) -> FloatArray:
    """Time-weighted IAE ``ITAE = int_{t0}^T t |e(t)| dt`` (trapezoidal; NaN -> inf)."""
    t_arr = _time(t, min_len=2)
    e_arr = _signal(e, t_arr, "e")
    fin = np.isfinite(e_arr)  # zero non-finite first so 0 * inf cannot make NaN
    f = np.where(fin, t_arr * np.abs(np.where(fin, e_arr, 0.0)), np.inf)
    return _trapezoid(t_arr, f)


def rmse(t: npt.ArrayLike, e: npt.ArrayLike, t_ss: float = 10.0) -> FloatArray:
    """Root-mean-square error over the samples with ``t_k in [t_ss, T]``.

    ``RMSE = sqrt(mean_k e(t_k)^2)`` (sample mean on the grid; NaN -> ``inf``).
    """
    t_arr = _time(t)
    e_arr = _signal(e, t_arr, "e")
    w = _abs_or_inf(e_arr[..., _window(t_arr, t_ss)])
    return np.asarray(np.sqrt(np.mean(np.square(w), axis=-1)))


def max_input(u: npt.ArrayLike) -> FloatArray:
    """Peak input ``max_t |u(t)|`` over the last (time) axis (non-finite -> ``inf``)."""
    u_arr = np.asarray(u, dtype=float)
    if u_arr.ndim < 1 or u_arr.shape[-1] == 0:
        raise ValueError(f"u must have a non-empty last (time) axis; got shape {u_arr.shape}")
    return np.asarray(np.max(_abs_or_inf(u_arr), axis=-1))


def disagreement(t: npt.ArrayLike, y: npt.ArrayLike, t_ss: float = 10.0) -> FloatArray:
    """Follower disagreement ``max_{i,j} max_{t in [t_ss, T]} |y_i(t) - y_j(t)|``.

    ``y`` is shaped (..., N, T_steps); returns (...,).  Non-finite -> ``inf``.
    """
    t_arr = _time(t)
    y_arr = _signal(y, t_arr, "y", min_ndim=2)
    w = y_arr[..., _window(t_arr, t_ss)]
    spread = np.max(w, axis=-2) - np.min(w, axis=-2)
    return np.asarray(np.max(np.where(np.isfinite(spread), spread, np.inf), axis=-1))


def detect_divergence(e: npt.ArrayLike, diverged: npt.ArrayLike | None = None) -> BoolArray:
    """Per-episode divergence flag: ``diverged | any(~isfinite(e))`` over (N, T).

    ``e`` is shaped (..., N, T_steps); ``diverged`` (optional) must broadcast to (...,).
    """
    e_arr = np.asarray(e, dtype=float)
    if e_arr.ndim < 2:
        raise ValueError(f"e must be shaped (..., N, T_steps); got shape {e_arr.shape}")
    return _with_flags(~np.all(np.isfinite(e_arr), axis=(-2, -1)), diverged)


def team_metrics(per_follower: Mapping[str, npt.ArrayLike]) -> dict[str, FloatArray]:
    """Add team figures ``team_<name>`` reduced over the follower axis (-1).

    Reductions follow ``TEAM_REDUCTIONS`` (ST, SSE, max_u: ``max_i``; CE, IAE,
    ITAE, RMSE: ``mean_i``).  Returns the per-follower arrays plus team keys.
    """
    reducers = {"max": np.max, "mean": np.mean}
    out: dict[str, FloatArray] = {}
    for name, values in per_follower.items():
        if name not in TEAM_REDUCTIONS:
            raise ValueError(
                f"per_follower has unknown metric {name!r}; allowed: {sorted(TEAM_REDUCTIONS)}"
            )
        arr = np.asarray(values, dtype=float)
        if arr.ndim < 1 or arr.shape[-1] == 0:
            raise ValueError(f"per_follower[{name!r}] needs a non-empty follower axis (last)")
        out[name] = arr
        out[f"team_{name}"] = np.asarray(reducers[TEAM_REDUCTIONS[name]](arr, axis=-1))
    return out


def compute_all(
    t: npt.ArrayLike,
    e: npt.ArrayLike,
    y: npt.ArrayLike,
    u_cmd: npt.ArrayLike,
    u_applied: npt.ArrayLike,
    diverged: npt.ArrayLike | None = None,
    delta: float = 0.1,
    t_ss: float = 10.0,
    *,
    t_u: npt.ArrayLike | None = None,
    dt: float | None = None,
) -> dict[str, np.ndarray]:
    """All §7 metrics: per-follower arrays (..., N) plus ``team_<name>`` (...,).

    ``e`` and ``y`` are (..., N, T_steps) on ``t``; ``u_cmd`` and ``u_applied``
    are (..., N, T_u) on ``t_u`` (default ``t``) with last hold ``dt`` (see
    :func:`control_effort`).  ``max_u`` is taken on the commanded input.  Also
    returns ``disagreement`` (from ``y``) and ``diverged`` (see
    :func:`detect_divergence`), both shaped (...,).
    """
    t_arr = _time(t)
    e_arr = _signal(e, t_arr, "e", min_ndim=2, contiguous=False)
    y_arr = _signal(y, t_arr, "y", min_ndim=2, contiguous=False)
    if y_arr.shape != e_arr.shape:
        raise ValueError(f"y must have the same shape as e {e_arr.shape}; got {y_arr.shape}")
    tu_arr = t_arr if t_u is None else _time(t_u, "t_u")
    tu_name = "t" if t_u is None else "t_u"
    u_c = _signal(u_cmd, tu_arr, "u_cmd", tu_name, contiguous=False)
    u_a = _signal(u_applied, tu_arr, "u_applied", tu_name, contiguous=False)
    for name, arr in (("u_cmd", u_c), ("u_applied", u_a)):
        if arr.shape[:-1] != e_arr.shape[:-1]:
            raise ValueError(
                f"{name} must have the leading (batch, follower) shape {e_arr.shape[:-1]} "
                f"of e; got {arr.shape[:-1]}"
            )
    return _compute_compiled(t_arr, e_arr, y_arr, tu_arr, u_c, u_a, diverged, delta, t_ss, dt)


def _compute_compiled(t_arr, e_arr, y_arr, tu_arr, u_c, u_a, diverged, delta, t_ss, dt):
    """:func:`compute_all` after its shape checks, in one compiled pass per series
    (:mod:`training.evaluation.metrics_kernel`: the same bits as the per-metric functions above, which
    stay the reference and the public API; the same errors, from the same checks)."""
    from training.evaluation.metrics_kernel import PER_FOLLOWER, series_metrics

    delta = float(delta)
    if not delta >= 0:
        raise ValueError(f"delta must be a non-negative band half-width; got {delta}")
    _time(t_arr, min_len=2)  # IAE and ITAE need an interval
    window = _window(t_arr, t_ss)
    _time(tu_arr, min_len=1 if dt is not None else 2)
    if dt is None:
        dt = float(tu_arr[-1] - tu_arr[-2])
    elif not (np.isfinite(float(dt)) and float(dt) > 0):
        raise ValueError(f"dt must be a finite control step > 0; got {dt}")
    batch, n_f = e_arr.shape[:-2], e_arr.shape[-2]
    flat = [a.reshape(-1, n_f, a.shape[-1]) for a in (e_arr, y_arr, u_c, u_a)]  # views, mostly
    n_b = flat[0].shape[0]
    per_arr = np.empty((n_b, n_f, len(PER_FOLLOWER)))
    dis, nonfinite = np.empty(n_b), np.empty(n_b, np.bool_)
    k_ss = int(np.argmax(window))  # t increases: the window is t[k_ss:]
    seq = n_b * n_f > 1  # numpy's order for the RMSE window (metrics_kernel.series_metrics)
    series_metrics(t_arr, *flat, tu_arr, float(dt), delta, k_ss, seq, per_arr, dis, nonfinite)
    # contiguous like the per-metric functions' results, so the team means below sum in the
    # same order
    per = {name: np.ascontiguousarray(per_arr[..., j]).reshape(*batch, n_f)
           for j, name in enumerate(PER_FOLLOWER)}  # fmt: skip
    out: dict[str, np.ndarray] = dict(team_metrics(per))
    out["disagreement"] = dis.reshape(batch)
    out["diverged"] = _with_flags(nonfinite.reshape(batch), diverged)
    return out


def _with_flags(flag: BoolArray, diverged: npt.ArrayLike | None) -> BoolArray:
    """``flag | diverged``, ``diverged`` broadcast to ``flag``'s (batch) shape."""
    if diverged is None:
        return np.asarray(flag)
    d = np.asarray(diverged, dtype=bool)
    try:
        return np.asarray(flag | np.broadcast_to(d, flag.shape))
    except ValueError:
        raise ValueError(
            f"diverged must broadcast to the batch shape {flag.shape}; got shape {d.shape}"
        ) from None
