"""The float32 ``atan2`` of the grid paths (``pfields/_fastmath.py``) against float64 NumPy."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from pfields._fastmath import atan2

#: The stated bound (rad): about 2.5 float32 ulps of π.
ATOL = 3e-7


def reference(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.arctan2(y.astype(np.float64), x.astype(np.float64))


def fast(y: np.ndarray, x: np.ndarray, **options: bool) -> np.ndarray:
    out = np.empty_like(y)
    atan2(y, x, out, **options)
    return out


def test_every_quadrant_and_magnitude_within_the_bound():
    rng = np.random.default_rng(0)
    n = 400_000
    y = (rng.standard_normal(n) * 10.0 ** rng.uniform(-30, 30, n)).astype(np.float32)
    x = (rng.standard_normal(n) * 10.0 ** rng.uniform(-30, 30, n)).astype(np.float32)
    near = rng.uniform(-1, 1, (2, n)).astype(np.float32)  # ratios near every octant edge
    for a, b in ((y, x), (near[0], near[1]), (near[0], near[0] * np.float32(1.0001))):
        out = fast(a, b)
        assert out.dtype == np.float32
        assert np.abs(out - reference(a, b)).max() <= ATOL


def test_right_half_plane_option():
    rng = np.random.default_rng(1)
    y = rng.uniform(-5, 5, 100_000).astype(np.float32)
    x = np.abs(rng.uniform(-5, 5, 100_000)).astype(np.float32)
    out = fast(y, x, x_nonnegative=True)
    assert np.abs(out - reference(y, x)).max() <= ATOL
    assert np.abs(out).max() <= np.float32(math.pi / 2)


@given(
    y=st.floats(width=32, allow_nan=False, allow_infinity=False),
    x=st.floats(width=32, allow_nan=False, allow_infinity=False),
)
def test_any_finite_pair(y, x):
    a, b = np.array([y], np.float32), np.array([x], np.float32)
    assert abs(float(fast(a, b)[0]) - float(reference(a, b)[0])) <= ATOL


def test_zeros_signs_and_nan_as_c():
    z = np.float32(0.0)
    y = np.array([0.0, -0.0, 0.0, -0.0, 1.0, -1.0, 0.0, 1e-45, np.nan, 1.0], np.float32)
    x = np.array([0.0, 0.0, -0.0, -0.0, 0.0, -0.0, -1.0, 1e-45, 1.0, np.nan], np.float32)
    out = fast(y, x)
    expected = np.arctan2(y, x)
    assert np.array_equal(np.signbit(out), np.signbit(expected))
    np.testing.assert_allclose(out, expected, atol=ATOL, rtol=0)
    assert np.isnan(out[-2:]).all()
    assert fast(np.array([z]), np.array([np.float32(1)]))[0] == 0


def test_out_may_be_an_argument():
    rng = np.random.default_rng(2)
    y, x = rng.uniform(-1, 1, (2, 1000)).astype(np.float32)
    expected = reference(y, x)
    for which in ("y", "x"):
        a, b = y.copy(), x.copy()
        atan2(a, b, a if which == "y" else b)
        assert np.abs((a if which == "y" else b) - expected).max() <= ATOL


@pytest.mark.parametrize("dtype", [np.float64])
def test_float64_is_numpys(dtype):
    rng = np.random.default_rng(3)
    y, x = rng.uniform(-1, 1, (2, 1000)).astype(dtype)
    out = np.empty_like(y)
    atan2(y, x, out)
    assert np.array_equal(out, np.arctan2(y, x))


def test_the_fitted_polynomial_is_within_its_fit_error():
    # The coefficients evaluated in float64: the approximation error alone (2.5e-8 rad).
    from pfields._fastmath import _ATAN_Q

    t = np.linspace(0.0, 1.0, 1_000_001)
    z = t * t
    q = np.polynomial.polynomial.polyval(z, _ATAN_Q)
    assert np.abs(t + t * z * q - np.arctan(t)).max() <= 3e-8
