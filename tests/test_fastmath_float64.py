"""The float64 ``atan2`` of the metrics (``pfields/_fastmath.py``) against NumPy's ``arctan2``.

The stated bound: within 1e-15 relative + 1e-16 absolute of ``np.arctan2`` for every
finite pair; the up angle of two fields within the same bound of the real formula's
``arctan2(|a × b|, a · b)``.
"""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import pfields as pf
from pfields._fastmath import _ATAN_P64, _BLOCK64, _TAN_PI_8, atan2_float64
from pfields.metrics import per_pixel

RTOL, ATOL = 1e-15, 1e-16


def fast(y: np.ndarray, x: np.ndarray, **options: bool) -> np.ndarray:
    out = np.empty(np.shape(y))
    atan2_float64(np.asarray(y, np.float64), np.asarray(x, np.float64), out, **options)
    return out


def assert_within(out: np.ndarray, expected: np.ndarray) -> None:
    excess = np.abs(out - expected) - (RTOL * np.abs(expected) + ATOL)
    assert excess.max(initial=-1.0) <= 0, (out[excess > 0][:5], expected[excess > 0][:5])


def test_every_quadrant_and_magnitude():
    rng = np.random.default_rng(0)
    n = 300_000
    y = rng.standard_normal(n) * 10.0 ** rng.uniform(-300, 300, n)
    x = rng.standard_normal(n) * 10.0 ** rng.uniform(-300, 300, n)
    t = rng.uniform(-math.pi, math.pi, n)
    near = rng.uniform(-1, 1, (2, n))
    edge = rng.uniform(0.5, 2, n)  # ratios at the reduction's and the octants' edges
    cases = [
        (y, x),
        (np.sin(t), np.cos(t)),
        (near[0], near[1]),
        (edge * _TAN_PI_8 * (1 + rng.uniform(-1e-12, 1e-12, n)), edge),
        (edge, edge * (1 + rng.uniform(-1e-12, 1e-12, n))),
        (-edge, -edge * (1 + rng.uniform(-1e-12, 1e-12, n))),
    ]
    for a, b in cases:
        assert_within(fast(a, b), np.arctan2(a, b))


def test_zero_pi_antipodal_and_subnormal_angles():
    rng = np.random.default_rng(1)
    n = 100_000
    small = 10.0 ** rng.uniform(-320, -1, n)  # down to subnormal angles
    one = 1 + rng.uniform(-1e-15, 1e-15, n)
    for a, b in ((small, one), (small, -one), (-small, -one), (one, small), (one, -small)):
        assert_within(fast(a, b), np.arctan2(a, b))
    # unit vectors at nearly 0 and nearly π of each other, the way up errors are made
    t = rng.uniform(-math.pi, math.pi, n)
    d = 10.0 ** rng.uniform(-17, -3, n)
    for offset in (0.0, math.pi):
        u = np.stack([np.cos(t), np.sin(t)], -1)
        v = np.stack([np.cos(t + offset + d), np.sin(t + offset + d)], -1)
        cross = np.abs(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0])
        dot = u[:, 0] * v[:, 0] + u[:, 1] * v[:, 1]
        assert_within(fast(cross, dot, y_nonnegative=True), np.arctan2(cross, dot))


finite = st.floats(allow_nan=False, allow_infinity=False)


@given(y=finite, x=finite)
def test_any_finite_pair(y, x):
    a, b = np.array([y]), np.array([x])
    assert_within(fast(a, b), np.arctan2(a, b))
    if not math.copysign(1.0, y) < 0:
        assert_within(fast(a, b, y_nonnegative=True), np.arctan2(a, b))


@given(
    t=st.floats(-math.pi, math.pi),
    d=st.one_of(st.just(0.0), st.floats(1e-300, 1e-3), st.floats(-1e-3, -1e-300)),
    antipodal=st.booleans(),
)
def test_any_pair_of_unit_vectors(t, d, antipodal):
    s = t + d + (math.pi if antipodal else 0.0)
    u, v = np.array([math.cos(t), math.sin(t)]), np.array([math.cos(s), math.sin(s)])
    cross = np.array([abs(u[0] * v[1] - u[1] * v[0])])
    dot = np.array([u[0] * v[0] + u[1] * v[1]])
    assert_within(fast(cross, dot, y_nonnegative=True), np.arctan2(cross, dot))


def test_zeros_signs_and_nan_as_c():
    y = np.array([0.0, -0.0, 0.0, -0.0, 1.0, -1.0, 0.0, -0.0, 5e-324, np.nan, 1.0])
    x = np.array([0.0, 0.0, -0.0, -0.0, 0.0, -0.0, -1.0, -1.0, 5e-324, 1.0, np.nan])
    out = fast(y, x)
    expected = np.arctan2(y, x)
    assert np.array_equal(np.signbit(out[:9]), np.signbit(expected[:9]))
    assert_within(out[:9], expected[:9])
    assert np.isnan(out[9:]).all()
    assert np.array_equal(fast(y[[0, 2, 4]], x[[0, 2, 4]], y_nonnegative=True), expected[[0, 2, 4]])


@pytest.mark.parametrize("n", [0, 1, 7, _BLOCK64 - 1, _BLOCK64, _BLOCK64 + 1, 3 * _BLOCK64 + 5])
def test_sizes_around_the_block(n):
    rng = np.random.default_rng(n)
    y, x = rng.uniform(-1, 1, (2, n))
    assert_within(fast(y, x), np.arctan2(y, x))


def test_out_may_be_an_argument_and_any_layout():
    rng = np.random.default_rng(2)
    y, x = rng.uniform(-1, 1, (2, 60, 50))
    expected = np.arctan2(y, x)
    for which in ("y", "x"):
        a, b = y.copy(), x.copy()
        atan2_float64(a, b, a if which == "y" else b)
        assert_within(a if which == "y" else b, expected)
    out = np.empty((50, 60)).T  # not C-contiguous
    atan2_float64(y[:, ::1], x.T.copy().T, out)
    assert_within(out, expected)
    strided = np.empty((60, 100))[:, ::2]
    atan2_float64(y.T.copy().T, x, strided)
    assert_within(strided, expected)


def test_the_fitted_polynomial_is_within_its_fit_error():
    # In long double: the approximation error alone (relative 3.4e-17 by the fit).
    u = np.linspace(0.0, _TAN_PI_8, 200_001, dtype=np.longdouble)[1:]
    z = u * u
    q = np.polynomial.polynomial.polyval(z, np.array(_ATAN_P64, dtype=np.longdouble))
    exact = np.arctan(u)
    if np.finfo(np.longdouble).eps < 1e-18:  # x86's 80-bit long double
        assert (np.abs(u + u * z * q - exact) / exact).max() <= 4e-17


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_up_angle_of_two_fields_is_the_real_formula(dtype):
    rng = np.random.default_rng(3)
    t = rng.uniform(-math.pi, math.pi, (90, 130))
    d = np.where(rng.random(t.shape) < 0.5, 10.0 ** rng.uniform(-12, 0, t.shape), math.pi)
    d[0, :5] = (0.0, math.pi, 1e-300, math.pi - 1e-9, 3.0)
    a = np.stack([np.cos(t), np.sin(t)], -1).astype(dtype)
    b = np.stack([np.cos(t + d), np.sin(t + d)], -1).astype(dtype)
    wa, wb = a.astype(np.float64), b.astype(np.float64)
    cross = wa[..., 0] * wb[..., 1] - wa[..., 1] * wb[..., 0]
    dot = wa[..., 0] * wb[..., 0] + wa[..., 1] * wb[..., 1]
    expected = np.arctan2(np.abs(cross), dot)
    route = per_pixel._up_angle_of_float32 if dtype == np.float32 else per_pixel._up_angle
    out = route(a, b)
    assert out.shape == t.shape
    assert out.dtype == np.float64
    assert_within(out, expected)
    fa = pf.PerspectiveField(a, np.zeros(t.shape, dtype))
    fb = pf.PerspectiveField(b, np.zeros(t.shape, dtype))
    errors = pf.field_errors(fa, fb)
    assert_within(errors.up_errors, expected.reshape(-1))
    assert errors.up_mean_deg == pytest.approx(math.degrees(expected.mean()), rel=1e-14)
    assert errors.up_median_deg == pytest.approx(math.degrees(np.median(expected)), rel=1e-14)
