"""The vectorisable sin/cos against libm over the plant's argument range, and the checked
versions' fallback beyond it."""

from __future__ import annotations

import math

import numba as nb
import numpy as np
import pytest

from mas_envs.core.fastmath import FAST_RANGE, cos_checked, fcos, fsin, sin_checked


@nb.njit
def _apply(f_id, x):
    out = np.empty_like(x)
    for i in range(x.shape[0]):
        v = x[i]
        if f_id == 0:
            out[i] = fsin(v)
        elif f_id == 1:
            out[i] = fcos(v)
        elif f_id == 2:
            out[i] = sin_checked(v)
        else:
            out[i] = cos_checked(v)
    return out


@pytest.mark.parametrize("scale", [1.0, 20.0, 60.0, 1e3, 1e5, FAST_RANGE])
def test_fast_sin_cos_within_two_ulp_of_libm(scale):
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.uniform(-scale, scale, 200_000), [0.0, -0.0, math.pi / 4, 1e-300]])
    for fid, ref in ((0, np.sin), (1, np.cos)):
        got, want = _apply(fid, x), ref(x)
        ulp = np.abs(got - want) / np.spacing(np.maximum(np.abs(want), 1e-300))
        assert np.max(np.abs(got - want)) <= 2.3e-16, scale
        assert np.max(ulp[np.abs(want) > 1e-6]) <= 2.0


def test_quadrant_boundaries_and_special_values():
    k = np.arange(-2000, 2000)
    x = np.concatenate([k * (math.pi / 2), np.nextafter(k * (math.pi / 2), np.inf)])
    np.testing.assert_allclose(_apply(0, x), np.sin(x), rtol=0, atol=2.3e-16)
    np.testing.assert_allclose(_apply(1, x), np.cos(x), rtol=0, atol=2.3e-16)
    special = np.array([np.nan, np.inf, -np.inf])  # the checked versions: libm's NaN
    assert np.isnan(_apply(2, special)).all() and np.isnan(_apply(3, special)).all()


def test_checked_versions_fall_back_to_libm_beyond_the_range():
    x = np.array([FAST_RANGE * 1.5, 1e12, -3e15, 7e20])
    np.testing.assert_array_equal(_apply(2, x), np.sin(x))
    np.testing.assert_array_equal(_apply(3, x), np.cos(x))
    inside = np.linspace(-FAST_RANGE, FAST_RANGE, 1001)
    np.testing.assert_array_equal(_apply(2, inside), _apply(0, inside))
