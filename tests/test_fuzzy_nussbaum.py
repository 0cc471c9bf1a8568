"""Tests for the fuzzy basis (docs/model.md §6.1) and the Nussbaum functions (eq. 3.35)."""

from __future__ import annotations

import dataclasses
import itertools
import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy.integrate import cumulative_trapezoid, quad

from controllers.fuzzy import FuzzyBasis, gaussian_membership
from controllers.nussbaum import (
    DEFAULT_KAPPA_BOUND,
    NUSSBAUM_FUNCTIONS,
    NussbaumFunction,
    clip_kappa,
    exp_cos,
    get_nussbaum,
    square_cos,
)

PAPER_CENTRES = tuple(range(-5, 6))


def naive_phi(v, centres, sigma, rules):
    """Eq. (2.27) literally: product of memberships per rule, then divide by the sum."""
    c = np.asarray(centres, dtype=float)
    weights = np.array(
        [
            math.prod(math.exp(-((vk - c[j]) ** 2) / (2 * sigma**2)) for vk, j in zip(v, rule))
            for rule in rules
        ]
    )
    return weights / weights.sum()


# --- membership functions ---------------------------------------------------------------


@pytest.mark.parametrize("sigma", [0.3, 1.0, 2.5])
def test_membership_is_one_at_centre_and_exp_minus_half_one_sigma_away(sigma):
    centres = np.array([-2.0, 0.0, 1.5])
    assert np.allclose(np.diag(gaussian_membership(centres, centres, sigma)), 1.0, atol=0)
    for offset in (sigma, -sigma):
        mu = np.diag(gaussian_membership(centres + offset, centres, sigma))
        np.testing.assert_allclose(mu, math.exp(-0.5), rtol=1e-14)


def test_membership_far_away_is_zero_without_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mu = gaussian_membership([1e200, -1e308, np.inf, -np.inf], PAPER_CENTRES, 1.0)
    assert mu.shape == (4, 11)
    assert np.array_equal(mu, np.zeros((4, 11)))


def test_basis_membership_is_per_input_and_shaped_for_plots():
    basis = FuzzyBasis(n_inputs=2)
    v = np.array([[[0.0, 1.0]], [[-5.0, 2.5]]])
    mu = basis.membership(v)
    assert mu.shape == (2, 1, 2, 11)
    np.testing.assert_array_equal(mu, gaussian_membership(v, PAPER_CENTRES, 1.0))
    assert mu[0, 0, 0, 5] == 1.0 and mu[1, 0, 0, 0] == 1.0


# --- the normalised basis -----------------------------------------------------------------

BASES = [
    FuzzyBasis(),
    FuzzyBasis(n_inputs=2),
    FuzzyBasis(n_inputs=2, layout="diagonal"),
    FuzzyBasis(n_inputs=3, layout="diagonal"),
    FuzzyBasis(centres=(-1.0, 0.0, 0.5, 3.0), sigma=0.2, n_inputs=3),
]

HUGE = [0.0, 1e6, -1e6, 1e8, -1e8, 1e154, -1e154, 1e308, -1e308, np.finfo(float).max]
any_finite = st.one_of(st.floats(allow_nan=False, allow_infinity=False), st.sampled_from(HUGE))


@pytest.mark.parametrize("basis", BASES, ids=repr)
@settings(deadline=None, max_examples=60)
@given(data=st.data())
def test_phi_is_a_finite_partition_of_unity_for_any_finite_input(basis, data):
    shape = data.draw(hnp.array_shapes(min_dims=0, max_dims=2, max_side=4), label="batch")
    v = data.draw(hnp.arrays(np.float64, (*shape, basis.n_inputs), elements=any_finite))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        phi = basis(v)
    assert phi.shape == (*shape, basis.n_rules)
    assert np.all(np.isfinite(phi))
    assert np.all(phi >= 0.0)
    np.testing.assert_allclose(phi.sum(axis=-1), 1.0, rtol=0, atol=1e-12)


def one_hot(n, i):
    out = np.zeros(n)
    out[i] = 1.0
    return out


@pytest.mark.parametrize("far", [1e6, 1e8, 1e300, np.finfo(float).max])
def test_far_input_puts_all_weight_on_the_nearest_rule(far):
    one_d = FuzzyBasis()
    assert np.array_equal(one_d([far]), one_hot(11, 10))
    assert np.array_equal(one_d([-far]), one_hot(11, 0))
    grid = FuzzyBasis(n_inputs=2)
    assert np.array_equal(grid([far, -far]), one_hot(121, 10 * 11 + 0))
    rows = grid([-far, 0.2]).reshape(11, 11)  # input 1 far left: only the first row
    assert np.array_equal(rows[0], one_d([0.2])) and not rows[1:].any()
    diagonal = FuzzyBasis(n_inputs=2, layout="diagonal")
    # the diagonal basis sees mean(v): here strongly negative, so the first rule
    assert np.array_equal(diagonal([far / 10, -far]), one_hot(11, 0))


def test_duplicate_centres_share_the_weight_far_away():
    basis = FuzzyBasis(centres=(0.0, 0.0, 1.0))
    np.testing.assert_array_equal(basis([[1e9], [-1e9]]), [[0, 0, 1], [0.5, 0.5, 0]])


def test_rule_counts():
    assert FuzzyBasis().n_rules == 11
    assert FuzzyBasis(layout="diagonal").n_rules == 11
    assert FuzzyBasis(n_inputs=2).n_rules == 121
    assert FuzzyBasis(n_inputs=2, layout="diagonal").n_rules == 11
    assert FuzzyBasis(centres=(0, 1, 2), n_inputs=4).n_rules == 81
    assert FuzzyBasis(centres=tuple(range(10)), n_inputs=6).n_rules == 1_000_000


POINTS_2D = [(0.0, 0.0), (0.3, -1.7), (-4.9, 4.2), (6.5, -6.5), (2.5, 2.5)]


@pytest.mark.parametrize("v", POINTS_2D)
def test_grid_equals_naive_double_loop_in_c_order(v):
    basis = FuzzyBasis(n_inputs=2)
    rules = [(i, j) for i in range(11) for j in range(11)]  # input 1 slowest
    np.testing.assert_allclose(basis(v), naive_phi(v, PAPER_CENTRES, 1.0, rules), atol=1e-12)
    i, j = np.unravel_index(np.argmax(basis(v)), (11, 11))
    assert (PAPER_CENTRES[i], PAPER_CENTRES[j]) == tuple(np.clip(np.round(v), -5, 5))


def test_three_input_grid_equals_naive_product_in_c_order():
    centres, sigma = (-1.0, 0.0, 0.5, 3.0), 0.7
    basis = FuzzyBasis(centres=centres, sigma=sigma, n_inputs=3)
    rules = list(itertools.product(range(4), repeat=3))
    v = np.random.default_rng(0).uniform(-2, 4, size=(6, 3))
    expected = np.array([naive_phi(row, centres, sigma, rules) for row in v])
    np.testing.assert_allclose(basis(v), expected, atol=1e-12)


@pytest.mark.parametrize("n_inputs", [2, 3])
def test_diagonal_equals_naive_rule_list(n_inputs):
    basis = FuzzyBasis(n_inputs=n_inputs, layout="diagonal")
    rules = [(j,) * n_inputs for j in range(11)]
    v = np.random.default_rng(1).uniform(-6, 6, size=(8, n_inputs))
    expected = np.array([naive_phi(row, PAPER_CENTRES, 1.0, rules) for row in v])
    np.testing.assert_allclose(basis(v), expected, atol=1e-12)


def test_diagonal_is_the_one_input_basis_at_the_mean():
    v = np.random.default_rng(2).normal(scale=3, size=(50, 3))
    diagonal = FuzzyBasis(n_inputs=3, layout="diagonal", sigma=1.2)
    one_d = FuzzyBasis(sigma=1.2 / math.sqrt(3))
    np.testing.assert_allclose(diagonal(v), one_d(v.mean(axis=-1, keepdims=True)), atol=1e-14)


def test_one_input_layouts_coincide_and_batch_axes_are_kept():
    v = np.random.default_rng(3).normal(scale=4, size=(2, 3, 4, 1))
    grid, diagonal = FuzzyBasis(layout="grid")(v), FuzzyBasis(layout="diagonal")(v)
    assert grid.shape == (2, 3, 4, 11) and grid.flags.c_contiguous
    np.testing.assert_array_equal(grid, diagonal)
    assert FuzzyBasis(n_inputs=2)(np.zeros(2)).shape == (121,)
    assert FuzzyBasis(n_inputs=2)(np.zeros((0, 2))).shape == (0, 121)


def test_approximate_is_weights_dot_phi():
    basis = FuzzyBasis(n_inputs=2)
    rng = np.random.default_rng(4)
    v, shared, per_row = (
        rng.normal(size=(5, 2)),
        rng.normal(size=121),
        rng.normal(size=(5, 121)),
    )
    np.testing.assert_allclose(basis.approximate(v, shared), basis(v) @ shared, rtol=1e-13)
    np.testing.assert_allclose(
        basis.approximate(v, per_row), np.sum(basis(v) * per_row, axis=-1), rtol=1e-13
    )
    with pytest.raises(ValueError, match="weights.*n_rules=121"):
        basis.approximate(v, np.zeros(11))


def fit_error(basis):
    """Max error of the least-squares H_hat for f(x) = x sin(3x) on [-2, 2]."""
    x_fit = np.linspace(-2.0, 2.0, 401)[:, None]
    x_test = np.linspace(-2.0, 2.0, 1000)[:, None]  # mostly between fit points
    weights = np.linalg.lstsq(basis(x_fit), x_fit[:, 0] * np.sin(3 * x_fit[:, 0]), rcond=None)
    return np.max(
        np.abs(basis.approximate(x_test, weights[0]) - x_test[:, 0] * np.sin(3 * x_test[:, 0]))
    )


HALF_STEP_CENTRES = tuple(np.arange(-5.0, 5.01, 0.5))


def test_least_squares_fit_approximates_x_sin_3x():
    # measured 2.1e-5; the spec's bound is 0.05, the stated margin here 1e-3 (about 50x slack)
    assert fit_error(FuzzyBasis(centres=HALF_STEP_CENTRES, sigma=0.5)) < 1e-3


@pytest.mark.parametrize(
    ("sigma", "bound"),
    [
        (0.25, 0.05),  # too narrow for the 0.5 spacing: measured 0.095
        (
            0.5 / math.sqrt(2),
            1e-3,
        ),  # what exp(-(v-c)^2 / sigma^2), a lost 2, gives: 8.7e-3
    ],
)
def test_fit_margins_reject_a_wrong_basis(sigma, bound):
    assert fit_error(FuzzyBasis(centres=HALF_STEP_CENTRES, sigma=sigma)) > bound


# --- configuration and input errors ---------------------------------------------------------


def test_basis_is_a_frozen_hashable_value():
    basis = FuzzyBasis(centres=range(-5, 6))
    assert basis == FuzzyBasis() and hash(basis) == hash(FuzzyBasis())
    assert basis.centres == tuple(float(c) for c in range(-5, 6))
    with pytest.raises(dataclasses.FrozenInstanceError):
        basis.sigma = 2.0  # type: ignore[misc]
    wider = dataclasses.replace(basis, n_inputs=2)
    assert wider.n_rules == 121 and wider([0.0, 0.0]).shape == (121,)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"sigma": 0.0}, r"sigma must be a positive finite number; got 0\.0"),
        ({"sigma": -1.0}, r"sigma.*-1\.0"),
        ({"sigma": float("nan")}, r"sigma.*nan"),
        ({"sigma": float("inf")}, r"sigma.*inf"),
        ({"sigma": "wide"}, r"sigma.*'wide'"),
        ({"sigma": 1e-200}, r"sigma=1e-200 is too extreme"),
        ({"centres": ()}, r"centres must be a non-empty 1-D"),
        (
            {"centres": ((0.0, 1.0),)},
            r"centres must be a non-empty 1-D.*shape \(1, 2\)",
        ),
        ({"centres": (0.0, float("nan"))}, r"centres must all be finite"),
        ({"centres": ("a", "b")}, r"centres must be real numbers"),
        ({"n_inputs": 0}, r"n_inputs must be an integer >= 1; got 0"),
        ({"n_inputs": 1.5}, r"n_inputs.*1\.5"),
        ({"n_inputs": "2"}, r"n_inputs.*'2'"),
        ({"layout": "gird"}, r"unknown layout 'gird'; allowed.*did you mean 'grid'"),
        (
            {"layout": "full"},
            r"unknown layout 'full'; allowed: \('grid', 'diagonal'\)$",
        ),
        ({"n_inputs": 6}, r"layout='grid' with 11 centres and n_inputs=6.*'diagonal'"),
    ],
)
def test_bad_configuration_raises_value_error_naming_the_field(kwargs, match):
    with pytest.raises(ValueError, match=match):
        FuzzyBasis(**kwargs)


def test_large_input_counts_are_fine_on_the_diagonal():
    assert FuzzyBasis(n_inputs=6, layout="diagonal").n_rules == 11
    assert FuzzyBasis(centres=(0.0,), n_inputs=50).n_rules == 1


@pytest.mark.parametrize(
    ("n_inputs", "v", "match"),
    [
        (
            2,
            np.zeros(3),
            r"shape \(\.\.\., n_inputs\) with n_inputs=2; got shape \(3,\)",
        ),
        (2, 0.0, r"n_inputs=2; got shape \(\)"),
        (1, np.zeros(5), r"n_inputs=1; got shape \(5,\).*v\[\.\.\., None\]"),
        (2, [[0.0, np.nan]], r"v must be finite"),
        (2, [[np.inf, 0.0]], r"v must be finite"),
        (1, ["x"], r"v must be real numbers"),
    ],
)
def test_bad_input_raises_value_error_naming_v(n_inputs, v, match):
    basis = FuzzyBasis(n_inputs=n_inputs)
    with pytest.raises(ValueError, match=match):
        basis(v)
    with pytest.raises(ValueError, match=match):
        basis.membership(v)


def test_gaussian_membership_validates_its_arguments():
    with pytest.raises(ValueError, match="sigma"):
        gaussian_membership(0.0, PAPER_CENTRES, 0.0)
    with pytest.raises(ValueError, match="centres"):
        gaussian_membership(0.0, [], 1.0)


# --- Nussbaum functions ---------------------------------------------------------------------


def running_mean_of_integral(function, bound, n=400_001):
    k = np.linspace(0.0, bound, n)
    integral = cumulative_trapezoid(function(k), k, initial=0.0)
    return k[1:], integral[1:] / k[1:]


def test_exp_cos_values_and_sign_changes():
    assert exp_cos(0.0) == 1.0 and get_nussbaum()(0.0) == 1.0
    j = np.arange(0, 3)
    np.testing.assert_allclose(exp_cos(2 * j), np.exp(2.0 * j**2) * (-1.0) ** j, rtol=1e-14)
    # zeros at the odd integers, sign alternating between them; N is even
    odd = np.array([1.0, 3.0, 5.0])
    assert np.all(np.abs(exp_cos(odd)) < 1e-10 * np.exp(odd**2 / 2))
    k = np.linspace(0.01, 5.2, 2000)
    assert np.count_nonzero(np.diff(np.sign(exp_cos(k)))) == 3
    np.testing.assert_array_equal(exp_cos(-k), exp_cos(k))


def test_square_cos_values_and_sign_changes():
    assert square_cos(0.0) == 0.0
    k = np.array([np.pi, 2 * np.pi, 3 * np.pi])
    np.testing.assert_allclose(square_cos(k), -(k**2) * (-1.0) ** np.arange(3), rtol=1e-14)


def test_exp_cos_running_mean_goes_past_plus_and_minus_ten_within_the_bound():
    k, mean = running_mean_of_integral(exp_cos, DEFAULT_KAPPA_BOUND)
    assert mean.max() > 10 and mean.min() < -10  # measured about 3414 and -3253
    for point in (3.0, 4.5, DEFAULT_KAPPA_BOUND):  # the trapezoid rule against quad
        reference = quad(exp_cos, 0.0, point, limit=200)[0] / point
        np.testing.assert_allclose(np.interp(point, k, mean), reference, rtol=1e-6)


def test_round_bound_five_would_park_the_gain_at_zero():
    # why DEFAULT_KAPPA_BOUND is sqrt(2 ln 1e6) and not 5.0 (see the module docstring)
    assert abs(exp_cos(5.0)) < 1e-9
    k, mean = running_mean_of_integral(exp_cos, 5.0)
    assert exp_cos(k).min() > -20 and mean.min() > -10


def test_square_cos_running_mean_matches_closed_form_and_diverges_both_ways():
    k, mean = running_mean_of_integral(square_cos, 60.0, n=600_001)
    exact = k * np.sin(k) + 2 * np.cos(k) - 2 * np.sin(k) / k
    np.testing.assert_allclose(mean, exact, atol=1e-4)
    assert mean.max() > 50 and mean.min() < -50


@pytest.mark.parametrize("name", sorted(NUSSBAUM_FUNCTIONS))
def test_every_registered_function_is_finite_and_two_signed_within_its_bound(name):
    nussbaum = get_nussbaum(name)
    assert isinstance(nussbaum, NussbaumFunction) and nussbaum.name == name
    k = np.linspace(-nussbaum.kappa_bound, nussbaum.kappa_bound, 200_001)
    values = nussbaum(k)
    assert np.all(np.isfinite(values)) and np.max(np.abs(values)) <= 1.0000001e6
    assert values.max() > 1e4 and values.min() < -1e4
    np.testing.assert_array_equal(values, nussbaum(-k))
    huge = np.array([[1e300, -1e300], [np.inf, -np.inf]])
    clipped = clip_kappa(huge, nussbaum.kappa_bound)
    assert clipped.shape == (2, 2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert np.all(np.isfinite(nussbaum(clipped)))


def test_clip_kappa():
    assert clip_kappa(1e300) == DEFAULT_KAPPA_BOUND == math.sqrt(2 * math.log(1e6))
    assert math.exp(DEFAULT_KAPPA_BOUND**2 / 2) == pytest.approx(1e6)
    assert clip_kappa(-np.inf) == -DEFAULT_KAPPA_BOUND
    assert clip_kappa(0.3) == 0.3
    np.testing.assert_array_equal(clip_kappa([-9.0, 2.0, 9.0], 4.0), [-4.0, 2.0, 4.0])
    assert np.isnan(clip_kappa(np.nan))
    assert np.isfinite(exp_cos(clip_kappa(1e300)))


@pytest.mark.parametrize("bound", [0.0, -1.0, float("nan"), float("inf"), "big"])
def test_clip_kappa_rejects_a_bad_bound(bound):
    with pytest.raises(ValueError, match=r"bound must be a positive finite number; got"):
        clip_kappa(1.0, bound)


def test_unknown_nussbaum_name_lists_allowed_and_suggests():
    with pytest.raises(ValueError, match=r"'exp_cos'; allowed: \['exp-cos', 'square-cos'\]; did"):
        get_nussbaum("exp_cos")
    with pytest.raises(ValueError, match=r"unknown Nussbaum function 3"):
        get_nussbaum(3)  # type: ignore[arg-type]


@pytest.mark.parametrize("function", [exp_cos, square_cos, clip_kappa])
def test_non_numeric_kappa_raises_value_error_naming_kappa(function):
    with pytest.raises(ValueError, match="kappa must be real numbers"):
        function("large")
