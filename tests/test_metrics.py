"""Known-answer and property tests for training.evaluation.metrics (docs/model.md §7)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from training.evaluation.metrics import (
    TEAM_REDUCTIONS,
    compute_all,
    control_effort,
    detect_divergence,
    disagreement,
    iae,
    itae,
    max_input,
    rmse,
    settling_time,
    steady_state_error,
    team_metrics,
)

DT = 1e-3
T_FINE = np.arange(0.0, 20.0 + DT / 2, DT)  # [0, 20] inclusive, step 1e-3


# --- settling time ---------------------------------------------------------------


def test_settling_time_exponential_within_one_grid_step() -> None:
    st_ = settling_time(T_FINE, np.exp(-T_FINE), delta=0.1)
    assert st_.shape == ()
    assert math.log(10.0) <= st_ <= math.log(10.0) + DT


def test_settling_time_never_settles_is_inf() -> None:
    assert settling_time(T_FINE, np.sin(T_FINE)) == np.inf


def test_settling_time_final_sample_outside_is_inf() -> None:
    e = np.zeros_like(T_FINE)
    e[-1] = 1.0
    assert settling_time(T_FINE, e) == np.inf


def test_settling_time_inside_from_start_is_t0() -> None:
    t = np.linspace(2.0, 5.0, 31)
    assert settling_time(t, 0.01 * np.ones_like(t)) == 2.0


def test_settling_time_picks_last_entry() -> None:
    t = np.arange(10.0)
    e = np.array([1.0, 0.05, 0.05, 0.5, 0.05, 0.05, 0.2, 0.0, 0.0, 0.0])
    assert settling_time(t, e, delta=0.1) == 7.0


def test_settling_time_band_is_inclusive() -> None:
    t = np.arange(3.0)
    assert settling_time(t, np.array([1.0, 0.1, 0.1]), delta=0.1) == 1.0


# --- steady-state error, RMSE ------------------------------------------------------


def test_sse_of_small_sine() -> None:
    sse = steady_state_error(T_FINE, 0.05 * np.sin(T_FINE), t_ss=10.0)
    assert sse == pytest.approx(0.05, abs=1e-6)  # sin reaches 1 at 5π/2·k in [10, 20]


def test_sse_ignores_transient_before_t_ss() -> None:
    e = np.where(T_FINE < 10.0, 100.0, -0.02)
    assert steady_state_error(T_FINE, e) == pytest.approx(0.02, abs=1e-15)


def test_rmse_of_constant() -> None:
    assert rmse(T_FINE, np.full_like(T_FINE, -0.3)) == pytest.approx(0.3, rel=1e-12)


def test_rmse_of_sine_over_whole_periods() -> None:
    t = np.arange(0.0, 40 * np.pi, 1e-3)
    assert rmse(t, np.sin(t), t_ss=0.0) == pytest.approx(1 / math.sqrt(2), rel=1e-4)


# --- control effort, max |u| -------------------------------------------------------


def test_control_effort_constant_exact() -> None:
    c, dt, n = 3.0, 0.25, 80  # dyadic step: exact in floating point
    t_u = np.arange(n) * dt
    assert control_effort(t_u, np.full(n, c), dt=dt) == c * math.sqrt(n * dt)


def test_control_effort_constant_inferred_dt() -> None:
    dt, n, c = 0.01, 2000, -1.5
    t_u = np.arange(n) * dt
    ce = control_effort(t_u, np.full(n, c))
    assert ce == pytest.approx(abs(c) * math.sqrt(n * dt), rel=1e-12)


def test_control_effort_zoh_uses_left_samples() -> None:
    t_u = np.array([0.0, 1.0, 3.0])  # holds of 1, 2 and (dt=) 0.5
    ce = control_effort(t_u, np.array([1.0, 2.0, 4.0]), dt=0.5)
    assert ce == pytest.approx(math.sqrt(1 * 1 + 4 * 2 + 16 * 0.5), rel=1e-15)


def test_control_effort_sine_full_period() -> None:
    dt = 1e-3
    t_u = np.arange(0.0, 2 * np.pi, dt)
    ce = control_effort(t_u, np.sin(t_u), dt=dt)
    assert ce == pytest.approx(math.sqrt(math.pi), rel=1e-3)


def test_max_input() -> None:
    u = np.array([[0.5, -2.0, 1.0], [0.1, 0.2, 0.3]])
    np.testing.assert_array_equal(max_input(u), [2.0, 0.3])


# --- IAE / ITAE --------------------------------------------------------------------


def test_iae_itae_of_exponential() -> None:
    e = np.exp(-T_FINE)
    assert iae(T_FINE, e) == pytest.approx(1 - math.exp(-20), rel=1e-6)
    assert itae(T_FINE, e) == pytest.approx(1 - 21 * math.exp(-20), rel=1e-6)
    assert iae(T_FINE, -e) == pytest.approx(1.0, rel=1e-6)


# --- disagreement, divergence ------------------------------------------------------


def test_disagreement_of_known_outputs() -> None:
    y = np.stack([np.sin(T_FINE), np.sin(T_FINE) + 0.2, np.sin(T_FINE) - 0.1])
    assert disagreement(T_FINE, y) == pytest.approx(0.3, abs=1e-12)


def test_disagreement_only_in_window() -> None:
    y = np.zeros((2, T_FINE.size))
    y[1] = np.where(T_FINE < 10.0, 5.0, 0.25 * np.cos(T_FINE))
    assert disagreement(T_FINE, y, t_ss=10.0) == pytest.approx(0.25, abs=1e-6)


def test_detect_divergence_passthrough_and_nan() -> None:
    e = np.zeros((3, 2, 5))
    e[1, 0, 3:] = np.nan
    np.testing.assert_array_equal(detect_divergence(e), [False, True, False])
    flags = np.array([False, False, True])
    np.testing.assert_array_equal(detect_divergence(e, flags), [False, True, True])


# --- NaN handling ------------------------------------------------------------------


def test_nan_padded_episode_is_inf_not_crash() -> None:
    e = np.exp(-T_FINE)
    e[T_FINE > 12.0] = np.nan
    for value in (
        settling_time(T_FINE, e),
        steady_state_error(T_FINE, e),
        iae(T_FINE, e),
        itae(T_FINE, e),
        rmse(T_FINE, e),
        control_effort(T_FINE, e),
        max_input(e),
        disagreement(T_FINE, np.stack([e, np.zeros_like(e)])),
    ):
        assert value == np.inf


def test_nan_at_t0_itae_is_inf() -> None:
    t = np.arange(4.0)
    assert itae(t, np.array([np.nan, 0.0, 0.0, 0.0])) == np.inf


# --- batching, aggregation, compute_all --------------------------------------------


def _batch(seeds: int = 3, n: int = 4) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.arange(0.0, 15.0, 0.01)
    rates = np.arange(1, seeds * n + 1, dtype=float).reshape(seeds, n, 1) / 4
    e = np.exp(-rates * t)
    return t, e, rates[..., 0]


def test_batched_shapes_match_per_trajectory() -> None:
    t, e, rates = _batch()
    st_ = settling_time(t, e)
    assert st_.shape == (3, 4)
    for s in range(3):
        for i in range(4):
            assert st_[s, i] == settling_time(t, e[s, i])
    np.testing.assert_allclose(st_, np.log(10) / rates, atol=0.011)
    for f in (steady_state_error, rmse):
        assert f(t, e).shape == (3, 4)
    for g in (iae, itae, control_effort):
        assert g(t, e).shape == (3, 4)
    assert max_input(e).shape == (3, 4)
    assert disagreement(t, e).shape == (3,)


def test_compute_all_keys_shapes_and_team_rules() -> None:
    t, e, _ = _batch()
    u_cmd = 2.0 * e
    u_applied = np.clip(u_cmd, -1.0, 1.0)
    out = compute_all(t, e, e + 1.0, u_cmd, u_applied, diverged=np.array([0, 1, 0]))
    per = sorted(TEAM_REDUCTIONS)
    expected = per + [f"team_{k}" for k in per] + ["disagreement", "diverged"]
    assert sorted(out) == sorted(expected)
    for k in per:
        assert out[k].shape == (3, 4)
        assert out[f"team_{k}"].shape == (3,)
    np.testing.assert_array_equal(out["team_settling_time"], out["settling_time"].max(-1))
    np.testing.assert_array_equal(out["team_steady_state_error"], out["steady_state_error"].max(-1))
    np.testing.assert_array_equal(out["team_max_u"], out["max_u"].max(-1))
    np.testing.assert_allclose(out["team_control_effort"], out["control_effort"].mean(-1))
    np.testing.assert_allclose(out["team_iae"], out["iae"].mean(-1))
    np.testing.assert_array_equal(out["max_u"], 2.0)
    assert np.all(out["control_effort_applied"] <= out["control_effort"])
    np.testing.assert_array_equal(out["diverged"], [False, True, False])
    assert out["diverged"].dtype == np.bool_


def test_team_metrics_reduce_every_metric_over_the_followers() -> None:
    res = team_metrics({"settling_time": [[1.0, np.inf], [2.0, 3.0]], "iae": [[1.0, 3.0]]})
    np.testing.assert_array_equal(res["team_settling_time"], [np.inf, 3.0])
    np.testing.assert_array_equal(res["team_iae"], [2.0])
    # every metric with its stated reduction, over the last (follower) axis only
    per_follower = np.array([[1.0, 4.0, 2.0], [6.0, 0.5, 0.5]])  # 2 seeds x 3 followers
    res = team_metrics({name: per_follower for name in TEAM_REDUCTIONS})
    expected = {"max": [4.0, 6.0], "mean": [7.0 / 3.0, 7.0 / 3.0]}
    for name, how in TEAM_REDUCTIONS.items():
        np.testing.assert_allclose(res[f"team_{name}"], expected[how], err_msg=name)
        np.testing.assert_array_equal(res[name], per_follower)
    assert set(TEAM_REDUCTIONS.values()) == {"max", "mean"}
    with pytest.raises(ValueError, match="per_follower.*unknown metric 'bogus'"):
        team_metrics({"bogus": [1.0]})


# --- input validation --------------------------------------------------------------


@pytest.mark.parametrize(
    ("call", "pattern"),
    [
        (
            lambda: settling_time(np.arange(5.0), np.zeros(4)),
            r"^e has 4 samples .* t has 5",
        ),
        (
            lambda: settling_time(np.array([0.0, 2.0, 1.0]), np.zeros(3)),
            r"^t must be strictly",
        ),
        (
            lambda: settling_time(np.array([0.0, 0.0, 1.0]), np.zeros(3)),
            r"^t must be strictly",
        ),
        (
            lambda: settling_time(np.arange(3.0), np.zeros(3), delta=-0.1),
            r"^delta must be a non-negative",
        ),
        (
            lambda: settling_time(np.arange(3.0), np.zeros(3), delta=np.nan),
            r"^delta must be",
        ),
        (
            lambda: steady_state_error(np.arange(5.0), np.zeros(5), t_ss=9.0),
            r"^t_ss must be",
        ),
        (lambda: rmse(np.arange(5.0), np.zeros((2, 6))), r"^e has 6 samples"),
        (lambda: control_effort(np.arange(3.0), np.zeros(3), dt=0.0), r"^dt must be"),
        (lambda: control_effort(np.zeros(1), np.zeros(1)), r"^t must be a 1-D array"),
        (lambda: control_effort(np.arange(3.0), np.zeros(2)), r"^u has 2 samples"),
        (lambda: iae(np.zeros((2, 2)), np.zeros(2)), r"^t must be a 1-D array"),
        (
            lambda: itae(np.array([0.0, np.nan]), np.zeros(2)),
            r"^t must contain only finite",
        ),
        (
            lambda: disagreement(np.arange(3.0), np.zeros(3)),
            r"^y must have at least 2 axes",
        ),
        (lambda: max_input(np.zeros((2, 0))), r"^u must have a non-empty"),
        (
            lambda: detect_divergence(np.zeros((2, 2, 3)), np.zeros(3)),
            r"^diverged must",
        ),
    ],
)
def test_bad_inputs_raise_value_error_naming_argument(call, pattern: str) -> None:
    with pytest.raises(ValueError, match=pattern):
        call()


def test_compute_all_validation_names_arguments() -> None:
    t, e, _ = _batch()
    with pytest.raises(ValueError, match=r"^y must have the same shape"):
        compute_all(t, e, e[:, :2], e, e)
    with pytest.raises(ValueError, match=r"^u_applied has 3 samples .* t has 1500"):
        compute_all(t, e, e, e, e[..., :3])
    with pytest.raises(ValueError, match=r"^u_cmd must have the leading"):
        compute_all(t, e, e, e[:, :2], e)
    with pytest.raises(ValueError, match=r"^t_u must be strictly"):
        compute_all(t, e, e, e[..., :3], e[..., :3], t_u=[0.0, 2.0, 1.0])
    with pytest.raises(ValueError, match=r"^u_cmd has 3 samples .* t_u has 4"):
        compute_all(t, e, e, e[..., :3], e[..., :3], t_u=[0.0, 1.0, 2.0, 3.0])
    out = compute_all(t, e, e, e[..., :3], e[..., :3], t_u=[0.0, 1.0, 2.0], dt=1.0)
    np.testing.assert_allclose(out["control_effort"], np.sqrt(np.sum(e[..., :3] ** 2, -1)))


# --- properties --------------------------------------------------------------------

_errors = hnp.arrays(
    np.float64,
    hnp.array_shapes(min_dims=1, max_dims=3, min_side=1, max_side=12),
    elements=st.floats(-2.0, 2.0, allow_nan=False) | st.just(np.nan),
)


@settings(max_examples=200, deadline=None)
@given(e=_errors, d1=st.floats(0.0, 3.0), d2=st.floats(0.0, 3.0))
def test_settling_time_monotone_non_increasing_in_delta(
    e: np.ndarray, d1: float, d2: float
) -> None:
    t = np.linspace(0.0, 1.0, e.shape[-1])
    if e.shape[-1] == 1:
        t = np.array([0.0])
    lo, hi = sorted((d1, d2))
    assert np.all(settling_time(t, e, hi) <= settling_time(t, e, lo))


@settings(max_examples=200, deadline=None)
@given(e=_errors, frac=st.floats(0.0, 1.0))
def test_sse_at_least_final_abs_error(e: np.ndarray, frac: float) -> None:
    t = np.arange(float(e.shape[-1]))
    sse = steady_state_error(t, e, t_ss=frac * t[-1])
    final = np.where(np.isnan(e[..., -1]), np.inf, np.abs(e[..., -1]))
    assert sse.shape == e.shape[:-1]
    assert np.all(sse >= final)
    assert not np.any(np.isnan(sse))


@settings(max_examples=100, deadline=None)
@given(
    u=hnp.arrays(np.float64, st.integers(2, 30), elements=st.floats(-1e3, 1e3)),
    a=st.floats(-10.0, 10.0),
)
def test_control_effort_is_absolutely_homogeneous(u: np.ndarray, a: float) -> None:
    t = np.arange(u.size) * 0.1
    assert control_effort(t, a * u) == pytest.approx(
        abs(a) * control_effort(t, u), rel=1e-9, abs=1e-9
    )


def test_a_time_last_view_of_time_first_memory_gives_the_same_bits():
    """A Recorder's arrays are time-last views of time-first memory; numpy would sum their
    strided time axis step by step instead of pairwise. The metrics copy them time-last first
    (``time_last``, in blocks of samples), so every metric has the bits of a C-contiguous input."""
    from training.evaluation.metrics import compute_all, time_last

    rng = np.random.default_rng(3)
    T = 1001
    t = np.arange(T) * 0.02
    e_first = rng.normal(size=(T, 5, 3))  # time-first memory
    u_first = rng.normal(size=(T - 1, 5, 3)) * 10
    e, u = np.moveaxis(e_first, 0, -1), np.moveaxis(u_first, 0, -1)
    assert not e.flags.c_contiguous
    copy = time_last(e)
    assert copy.flags.c_contiguous and np.array_equal(copy, e)
    assert time_last(copy) is copy  # a C-contiguous array is not copied again
    got = compute_all(t, e, e, u, u, t_u=t[:-1], dt=0.02)
    ec, uc = np.ascontiguousarray(e), np.ascontiguousarray(u)
    want = compute_all(t, ec, ec, uc, uc, t_u=t[:-1], dt=0.02)
    for k in want:
        np.testing.assert_array_equal(got[k], want[k], err_msg=k)
    # what the copy prevents: the step-by-step sum of the strided axis differs in its last bits
    assert not np.array_equal(np.sum(np.abs(e), axis=-1), np.sum(np.abs(ec), axis=-1))


# --- the compiled pass of compute_all ------------------------------------------------------
def _numpy_compute_all(t, e, y, u_c, u_a, diverged, tu, dt):
    """compute_all written with the per-metric numpy functions (the reference)."""
    import training.evaluation.metrics as m

    per = {
        "settling_time": m.settling_time(t, e, 0.1),
        "steady_state_error": m.steady_state_error(t, e, 10.0),
        "control_effort": m.control_effort(tu, u_c, dt),
        "control_effort_applied": m.control_effort(tu, u_a, dt),
        "iae": m.iae(t, e),
        "itae": m.itae(t, e),
        "rmse": m.rmse(t, e, 10.0),
        "max_u": m.max_input(u_c),
    }
    out = dict(m.team_metrics(per))
    out["disagreement"] = m.disagreement(t, y, 10.0)
    out["diverged"] = m.detect_divergence(e, diverged)
    return out


@pytest.mark.parametrize("batch", [(37,), (1,), (), (3, 2)])
@pytest.mark.parametrize("n_followers", [4, 1, 9])  # 9: the team means sum pairwise
def test_compiled_compute_all_gives_the_bits_of_the_numpy_functions(batch, n_followers):
    """compute_all's one compiled pass per series (training/evaluation/metrics_kernel.py) against the
    per-metric numpy functions: every key, bit for bit, on time-last views of time-first
    memory (as a Recorder gives them), with NaN-padded, inf and settled series and both of
    numpy's summation orders of the RMSE window (one series: pairwise; more: in order)."""
    rng = np.random.default_rng(len(batch) * 10 + n_followers)
    T = 2001
    t = np.arange(T) * 0.01
    shape = (*batch, n_followers)
    e = np.moveaxis(rng.normal(0.0, 0.3, (T, *shape)), 0, -1)
    flat = e.reshape(-1, T)  # a view: the edits below land in e
    if flat.shape[0] > 3:
        flat[0, 1500:] = np.nan  # diverged and padded
        flat[1, 700] = np.inf
        flat[2, 1999:] = -np.inf
        flat[3] *= 0.01  # settles
    y = e + 0.5 * np.cos(0.5 * t)
    u_c = np.moveaxis(rng.normal(0.0, 5.0, (T - 1, *shape)), 0, -1)
    u_a = 1.1 * u_c
    u_a.reshape(-1, T - 1)[0, 3] = np.inf
    diverged = (rng.random(batch) < 0.2) if batch else None
    got = compute_all(t, e, y, u_c, u_a, diverged=diverged, t_u=t[:-1], dt=0.01)
    ref = _numpy_compute_all(t, e, y, u_c, u_a, diverged, t[:-1], 0.01)
    assert got.keys() == ref.keys()
    for key in ref:
        assert np.shape(got[key]) == np.shape(ref[key]), key
        np.testing.assert_array_equal(got[key], ref[key], err_msg=key)
