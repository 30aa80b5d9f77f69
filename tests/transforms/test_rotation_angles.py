"""Rotations by any finite angle: the camera turns by the rotation the matrix applies.

Issue 26: ``Rotate(1e20)`` gave a pinhole whose roll came from ``math.remainder`` by the
rounded ``2π`` (whole radians off for huge angles) while the matrix, image and field use
``cos θ`` and ``sin θ``. Checked here for angles of every magnitude: at pixels ``p`` of the
input and ``p' = M p`` of the output, the rotated camera's up vector is ``R`` times the
input's (``R = M[:2, :2]``) and the latitude is the same, to 1e-9 rad — an independent
route (the camera's own field at mapped points, no resampling).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import pfields as pf
from pfields.cameras import wrap_angle
from pfields.cameras.rotation import WRAP_EXACT_BELOW
from pfields.transforms import Rotate

torch = pytest.importorskip("torch")

HUGE = [1e3, -7.5e6, 1e12, 3.3e15, 1e20, -1e20, 1e300, -1.7976931348623157e308]

angles = st.one_of(
    st.sampled_from(HUGE),
    st.floats(-1e300, 1e300, allow_nan=False),
    st.floats(-1e7, 1e7, allow_nan=False),
)


def _angle(u, v):
    cross = u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]
    return np.abs(np.arctan2(cross, (u * v).sum(-1)))


def _check_rotation(cam, angle):
    t = Rotate(angle).bind(cam.width, cam.height)
    out = t.camera(cam)
    rng = np.random.default_rng(0)
    p = rng.uniform([0, 0], [cam.width, cam.height], (40, 2))
    before = pf.perspective_at(cam, p)
    after = pf.perspective_at(out, t.points(p))
    ok = before.valid & after.valid
    assert ok.sum() >= 30
    turned = before.up @ t.matrix[:2, :2].T
    assert _angle(turned[ok], after.up[ok]).max() <= 1e-9
    assert np.abs(before.latitude[ok] - after.latitude[ok]).max() <= 1e-9
    return t, out


@given(angle=angles, roll=st.floats(-math.pi, math.pi))
def test_a_rotated_pinhole_turns_by_the_angle_its_matrix_applies(angle, roll):
    cam = pf.Pinhole.from_fov(40, 30, 1.0, roll=roll, pitch=0.2)
    t, out = _check_rotation(cam, angle)
    assert isinstance(out, pf.Pinhole)
    applied = math.atan2(t.matrix[0, 1], t.matrix[0, 0])
    drift = 4e-17 * abs(angle) if abs(angle) <= WRAP_EXACT_BELOW else 0.0  # wrap_angle's bound
    assert abs(wrap_angle(out.roll - roll - applied)) <= 1e-14 + drift


@given(angle=angles)
def test_rotated_cameras_of_other_models_agree_with_the_matrix(angle):
    for cam in (
        pf.UnifiedSpherical.from_fov(40, 30, 1.5, xi=0.7, roll=0.4, pitch=-0.3),
        pf.Equirectangular.from_fov(40, 30, 1.2, roll=-0.2, pitch=0.4),
    ):
        _check_rotation(cam, angle)


@given(x=angles)
def test_wrap_angle_is_the_angle_of_cos_and_sin(x):
    w = wrap_angle(x)
    assert -math.pi <= w <= math.pi
    # Within |x| · 4e-17 of the true reduction below WRAP_EXACT_BELOW, to rounding beyond.
    tol = 1e-15 + (4e-17 * abs(x) if abs(x) <= WRAP_EXACT_BELOW else 0.0)
    assert abs(math.sin(w) - math.sin(x)) <= tol
    assert abs(math.cos(w) - math.cos(x)) <= tol
    if abs(x) <= math.pi:
        assert w == x


def test_wrap_angle_of_arrays_equals_the_numbers_and_has_derivative_one():
    x = np.array([0.3, -3.5, 7.0, 1e5, WRAP_EXACT_BELOW, 2e6, 1e20, -1e300])
    want = np.array([wrap_angle(float(v)) for v in x])
    np.testing.assert_allclose(wrap_angle(x), want, rtol=0, atol=1e-9)
    t = torch.tensor(x, dtype=torch.float64, requires_grad=True)
    got = wrap_angle(t)
    np.testing.assert_allclose(got.detach().numpy(), want, rtol=0, atol=1e-9)
    (grad,) = torch.autograd.grad(got.sum(), t)
    np.testing.assert_array_equal(grad[:5].numpy(), 1.0)
    assert torch.isfinite(grad).all()
