"""EUCM and the double sphere: their unified and pinhole cases, their folds."""

from __future__ import annotations

import math

import numpy as np
import pytest

import pfields as pf
from pfields import testing as pft


def unit_rays(n, max_angle, seed=0):
    rng = np.random.default_rng(seed)
    theta = rng.uniform(0, max_angle, n)
    phi = rng.uniform(0, 2 * math.pi, n)
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], -1)


def assert_same_camera(a, b, max_angle):
    rays = unit_rays(500, max_angle)
    xa, va = a.project(rays)
    xb, vb = b.project(rays)
    if isinstance(a, pf.DoubleSphere):
        # The double sphere's image stops MAX_RADIUS focal lengths from the principal point.
        m = (xb - [b.cx, b.cy]) / [b.fx, b.fy]
        far = np.hypot(m[:, 0], m[:, 1]) >= a.MAX_RADIUS
        assert not va[far].any()
        vb = vb & ~far
    np.testing.assert_array_equal(va, vb)
    np.testing.assert_allclose(xa[va], xb[va], atol=1e-10)
    xy = np.random.default_rng(1).uniform(0, [a.width, a.height], (500, 2))
    ra, va = a.unproject(xy)
    rb, vb = b.unproject(xy)
    np.testing.assert_array_equal(va, vb)
    np.testing.assert_allclose(ra[va], rb[va], atol=1e-12)
    pft.assert_fields_close(
        pf.perspective_field(a), pf.perspective_field(b), up_atol=1e-11, latitude_atol=1e-12
    )


@pytest.mark.parametrize("alpha", [0.2, 0.5, 0.7])
def test_eucm_with_beta_one_is_the_unified_model(alpha):
    xi = alpha / (1 - alpha)
    f = 30.0
    eucm = pf.EnhancedUnified(80, 60, f, f * 1.02, 41.0, 29.0, alpha=alpha, beta=1.0, pitch=0.3)
    uni = pf.UnifiedSpherical(
        80, 60, f / (1 - alpha), f * 1.02 / (1 - alpha), 41.0, 29.0, xi=xi, pitch=0.3
    )
    assert_same_camera(eucm, uni, math.pi)
    assert eucm.max_vfov({"alpha": alpha}) == pytest.approx(uni.max_vfov({"xi": xi}), 1e-14)


@pytest.mark.parametrize("beta", [0.5, 1.0, 2.0])
def test_eucm_with_alpha_zero_is_the_pinhole(beta):
    eucm = pf.EnhancedUnified(80, 60, 30.0, 31.0, 40.0, 30.0, beta=beta, roll=0.4)
    pin = pf.Pinhole(80, 60, 30.0, 31.0, 40.0, 30.0, roll=0.4)
    assert_same_camera(eucm, pin, 1.5)


@pytest.mark.parametrize("xi", [-0.3, 0.0, 0.6])
def test_double_sphere_with_alpha_zero_is_the_unified_model(xi):
    ds = pf.DoubleSphere(80, 60, 30.0, 31.0, 40.0, 30.0, xi=xi, roll=-0.2, pitch=0.5)
    uni = pf.UnifiedSpherical(80, 60, 30.0, 31.0, 40.0, 30.0, xi=max(xi, 0.0), roll=-0.2, pitch=0.5)
    if xi >= 0:
        assert_same_camera(ds, uni, math.pi)
    assert ds.special_cases == ("pinhole", "unified")
    zero = pf.DoubleSphere(80, 60, 30.0, 31.0, 40.0, 30.0)
    assert_same_camera(zero, pf.Pinhole(80, 60, 30.0, 31.0, 40.0, 30.0), 1.5)


@pytest.mark.parametrize(("xi", "alpha"), [(-0.25, 0.5), (0.0, 0.0), (0.6, 0.3), (0.99, 0.5)])
def test_double_sphere_pixels_beyond_max_radius_are_invalid(xi, alpha):
    """Pixels at r = |m| ≥ MAX_RADIUS are invalid on every route, and their rays too."""
    r = np.array([10.0, 999.0, 1000.0, 1e4])
    cam = pf.DoubleSphere(4, 4, 1.0, 1.0, 0.0, 0.0, xi=xi, alpha=alpha)
    rays, valid = cam.unproject(np.stack([r, np.zeros_like(r)], -1))
    assert valid.tolist() == [True, True, False, False]
    back, ok = cam.project(rays[:2])
    assert ok.all()
    np.testing.assert_allclose(back[:, 0], r[:2], rtol=1e-9)
    # max_angle is the ray imaged at MAX_RADIUS; beyond it rays are invalid.
    theta = cam.max_angle
    edge, ok = cam.project(np.array([[math.sin(theta), 0.0, math.cos(theta)]]))
    assert ok[0]
    assert edge[0, 0] == pytest.approx(1000.0, rel=1e-6)
    out = theta + 1e-6
    assert not cam.project(np.array([[math.sin(out), 0.0, math.cos(out)]]))[1][0]
    field = pf.perspective_at(cam, np.stack([r, np.zeros_like(r)], -1))
    assert field.valid.tolist() == [True, True, False, False]
    assert np.isnan(field.latitude[2:]).all()


def numeric_max_angle(cam):
    """The angle where ρ(θ) stops growing, from the projection of a fine fan of rays."""
    theta = np.linspace(0, math.pi, 400001)[1:-1]
    rays = np.stack([np.sin(theta), np.zeros_like(theta), np.cos(theta)], -1)
    x, _, valid = cam._project_c(rays[:, 0], rays[:, 1], rays[:, 2])
    rho = np.where(valid, x, np.nan)
    grows = np.diff(rho) > 0
    first = np.argmin(grows) if not grows.all() else len(grows)
    return theta[first]


@pytest.mark.parametrize(
    "cam",
    [
        pf.EnhancedUnified(2, 2, 1.0, 1.0, 0.0, 0.0, alpha=0.7, beta=1.3),
        pf.EnhancedUnified(2, 2, 1.0, 1.0, 0.0, 0.0, alpha=0.4, beta=0.6),
        pf.DoubleSphere(2, 2, 1.0, 1.0, 0.0, 0.0, xi=-0.2, alpha=0.6),
        pf.DoubleSphere(2, 2, 1.0, 1.0, 0.0, 0.0, xi=0.4, alpha=0.3),
        pf.DoubleSphere(2, 2, 1.0, 1.0, 0.0, 0.0, xi=-0.5, alpha=0.9),
    ],
    ids=["eucm a>1/2", "eucm a<1/2", "ds", "ds xi>0", "ds strong"],
)
def test_validity_ends_where_the_radius_stops_growing(cam):
    found = numeric_max_angle(cam)
    assert cam.max_angle == pytest.approx(found, abs=2e-5)
    inside = unit_rays(500, cam.max_angle * (1 - 1e-9), seed=2)
    xy, valid = cam.project(inside)
    assert valid.all()
    back, ok = cam.unproject(xy)
    assert ok.all()
    np.testing.assert_allclose(back, inside, atol=1e-9)
    beyond = np.array([[math.sin(cam.max_angle + 1e-6), 0.0, math.cos(cam.max_angle + 1e-6)]])
    assert not cam.project(beyond)[1].any()


def test_image_circles_of_alpha_above_one_half():
    eucm = pf.EnhancedUnified(2, 2, 1.0, 1.0, 0.0, 0.0, alpha=0.7, beta=1.3)
    ds = pf.DoubleSphere(2, 2, 1.0, 1.0, 0.0, 0.0, xi=-0.2, alpha=0.7)
    for cam, r2 in ((eucm, 1 / (0.4 * 1.3)), (ds, 1 / 0.4)):
        r = math.sqrt(r2)
        _, valid = cam.unproject(np.array([[r * (1 - 1e-9), 0.0], [r * (1 + 1e-9), 0.0]]))
        assert valid.tolist() == [True, False]
