"""Fields of every lens model: exact against differences of the model's own projection.

The laws (``pfields.testing.laws``) check the analytic route against pfields' own finite
differences to 1e-8 rad on small random cameras; here, on wide cameras with every
distortion term, the analytic up vectors match Richardson-extrapolated differences of
``_project_c`` to 1e-9 rad, the latitude ``asin(r·a)`` to 1e-12, the grid fast path the
pointwise route to 1e-12, float32 the float64 field to 1e-6, and the rays are the inverse
of the projection (1e-9 px).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import pfields as pf

W, H = 64, 48
ORIENTATION = {"roll": 0.3, "pitch": 0.4}

LENSES = {
    "brown_conrady radial": pf.BrownConrady.from_fov(W, H, 1.4, k1=-0.2, k2=0.03, **ORIENTATION),
    "brown_conrady 12": pf.BrownConrady.from_fov(
        W,
        H,
        1.3,
        k1=-0.2,
        k2=0.03,
        p1=1e-3,
        p2=-2e-3,
        k3=5e-3,
        k4=0.02,
        k5=-2e-3,
        k6=1e-3,
        s1=1e-3,
        s2=-2e-4,
        s3=-1e-3,
        s4=3e-4,
        **ORIENTATION,
    ),
    "kannala_brandt 200°": pf.KannalaBrandt.from_fov(
        W, H, math.radians(200), k1=0.05, k2=-0.01, k3=1e-3, k4=-2e-4, **ORIENTATION
    ),
    "kannala_brandt equidistant 300°": pf.KannalaBrandt.from_fov(
        W, H, math.radians(300), **ORIENTATION
    ),
    "thin_prism_fisheye": pf.ThinPrismFisheye.from_fov(
        W,
        H,
        math.radians(190),
        k1=0.05,
        k2=-0.01,
        k3=1e-3,
        k4=-2e-4,
        p1=1e-3,
        p2=-1e-3,
        s1=1e-3,
        s2=2e-4,
        s3=-1e-3,
        s4=-3e-4,
        **ORIENTATION,
    ),
    "rad_tan_thin_prism_fisheye": pf.RadTanThinPrismFisheye.from_fov(
        W,
        H,
        math.radians(190),
        k1=0.05,
        k2=-0.01,
        k3=1e-3,
        k4=-2e-4,
        k5=2e-5,
        k6=-1e-6,
        p1=1e-3,
        p2=-1e-3,
        s1=1e-3,
        s2=2e-4,
        s3=-1e-3,
        s4=-3e-4,
        **ORIENTATION,
    ),
    "fov 220°": pf.FieldOfView.from_fov(W, H, math.radians(220), omega=0.9, **ORIENTATION),
    "fov small omega": pf.FieldOfView.from_fov(W, H, 1.5, omega=1e-3, **ORIENTATION),
    "division barrel 220°": pf.Division.from_fov(W, H, math.radians(220), k1=-0.3, **ORIENTATION),
    "division pincushion": pf.Division.from_fov(W, H, 1.6, k1=0.1, **ORIENTATION),
    "eucm image circle": pf.EnhancedUnified.from_fov(
        W, H, math.radians(200), alpha=0.65, beta=1.2, **ORIENTATION
    ),
    "eucm": pf.EnhancedUnified.from_fov(W, H, 2.0, alpha=0.3, beta=0.8, **ORIENTATION),
    "double_sphere image circle": pf.DoubleSphere.from_fov(
        W, H, math.radians(200), xi=-0.2, alpha=0.6, **ORIENTATION
    ),
    "double_sphere": pf.DoubleSphere.from_fov(W, H, 2.0, xi=0.3, alpha=0.2, **ORIENTATION),
}
IDS = list(LENSES)


def pixel_centres(cam):
    xs, ys = np.meshgrid(np.arange(cam.width) + 0.5, np.arange(cam.height) + 0.5)
    return np.stack([xs, ys], axis=-1)


def inner_pixels(cam):
    """Valid pixel centres away from the model's limit and from the zenith (flat)."""
    xy = pixel_centres(cam).reshape(-1, 2)
    rays, valid = cam.unproject(xy)
    angle = np.arccos(np.clip(rays[:, 2], -1, 1))
    keep = valid & (angle < cam.max_angle - 0.02)
    keep &= np.linalg.norm(np.cross(rays, cam.up_direction), axis=1) > 1e-3
    return xy[keep], rays[keep]


@pytest.mark.parametrize("name", IDS)
def test_up_vectors_are_exact_against_richardson_differences(name, lens_checks):
    richardson_up, up_angle = lens_checks
    cam = LENSES[name]
    xy, rays = inner_pixels(cam)
    assert len(xy) > 0.5 * cam.width * cam.height * (0.5 if "circle" in name else 1.0)
    field = pf.perspective_at(cam, xy)
    assert field.valid.all()
    assert up_angle(field.up, richardson_up(cam, rays)).max() < 1e-9
    latitude = np.arcsin(np.clip(rays @ cam.up_direction, -1, 1))
    np.testing.assert_allclose(field.latitude, latitude, atol=1e-12)


@pytest.mark.parametrize("name", IDS)
def test_rays_project_back_to_their_pixels(name):
    cam = LENSES[name]
    xy = pixel_centres(cam).reshape(-1, 2)
    rays, valid = cam.unproject(xy)
    np.testing.assert_allclose(np.linalg.norm(rays[valid], axis=1), 1.0, atol=1e-14)
    back, ok = cam.project(rays[valid])
    assert ok.all()
    np.testing.assert_allclose(back, xy[valid], atol=1e-9)
    assert np.isnan(rays[~valid]).all()


@pytest.mark.parametrize("name", IDS)
def test_grid_field_equals_pointwise_field_and_float32(name, lens_checks):
    _, up_angle = lens_checks
    cam = LENSES[name]
    grid = pf.perspective_field(cam)
    points = pf.perspective_at(cam, pixel_centres(cam))
    np.testing.assert_array_equal(grid.valid, points.valid)
    v = grid.valid
    assert up_angle(grid.up[v], points.up[v]).max() < 1e-12
    np.testing.assert_allclose(grid.latitude[v], points.latitude[v], atol=1e-12)
    single = pf.perspective_field(cam, dtype=np.float32)
    assert single.up.dtype == np.float32
    np.testing.assert_array_equal(single.valid, grid.valid)
    assert up_angle(single.up[v].astype(np.float64), grid.up[v]).max() < 1e-6
    np.testing.assert_allclose(single.latitude[v], grid.latitude[v], atol=1e-6)
    assert np.isnan(grid.up[~v]).all()
    assert np.isnan(grid.latitude[~v]).all()


@pytest.mark.parametrize("name", IDS)
def test_single_points_and_any_shape(name):
    cam = LENSES[name]
    xy = np.array([cam.cx + 1.5, cam.cy - 2.0])
    ray, valid = cam.unproject(xy)
    assert ray.shape == (3,)
    assert bool(valid)
    back, ok = cam.project(ray)
    assert back.shape == (2,)
    assert bool(ok)
    np.testing.assert_allclose(back, xy, atol=1e-10)
    # the principal point itself: the optical axis (removable 0/0 of the radial kernels)
    axis, valid = cam.unproject(np.array([[cam.cx, cam.cy]]))
    np.testing.assert_allclose(axis[0], [0.0, 0.0, 1.0], atol=1e-15)
    field = pf.perspective_at(cam, np.array([[[cam.cx, cam.cy]]]))
    assert field.shape == (1, 1)
    assert field.valid.all()
