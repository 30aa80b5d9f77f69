"""Issue 26: the validity of projection and unprojection agree for the distortion models.

Over random lenses with tangential and thin-prism terms (and purely radial ones), rays
from the optical axis to beyond the fold: a ray projects as valid exactly when its pixel
unprojects as valid back to it; and a pixel that unprojects as valid (pixels from the
principal point to far beyond the image) has a ray that projects as valid back to it.
Formerly the lenses without a fold before the perspective limit projected rays at 89.99°
as valid to pixels that unprojection refuses (beyond ``COORDINATE_LIMIT``, or where the
round trip's absolute residual is below rounding of the distortion's value).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import pfields as pf
from pfields.cameras import MODELS

DIRECTIONAL = ("p1", "p2", "s1", "s2", "s3", "s4")
MODELS_WITH_TERMS = ("brown_conrady", "thin_prism_fisheye", "rad_tan_thin_prism_fisheye")


@st.composite
def lenses(draw: st.DrawFn) -> pf.Camera:
    """A lens of a distortion model: coefficients up to 3× their typical range."""
    cls = MODELS[draw(st.sampled_from(MODELS_WITH_TERMS))]
    tangential = draw(st.booleans())
    values = {}
    for p in cls.parameters:
        if p.name in DIRECTIONAL and not tangential:
            continue
        low, high = p.typical
        span = 3.0 * max(abs(low), abs(high))
        values[p.name] = draw(st.floats(-span, span, allow_nan=False))
    f = draw(st.floats(100.0, 2000.0))
    return cls(640, 480, f, f * draw(st.floats(0.9, 1.1)), 320.0, 240.0, **values)


def _rays(cam: pf.Camera, seed: int) -> np.ndarray:
    """Rays from the axis to 1.5× the fold radius (log-uniform), every azimuth."""
    rng = np.random.default_rng(seed)
    n = 600
    top = 1.5 * cam.fold_radius
    u = np.exp(rng.uniform(math.log(1e-4), math.log(top), n))
    phi = rng.uniform(0, 2 * math.pi, n)
    if cam.equidistant:
        theta = np.minimum(u, math.pi * (1 - 1e-9))
        s = np.sin(theta)
        return np.stack([s * np.cos(phi), s * np.sin(phi), np.cos(theta)], -1)
    return np.stack([u * np.cos(phi), u * np.sin(phi), np.ones(n)], -1)


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), (a * b).sum(-1))


@given(lenses(), st.integers(0, 2**16))
def test_a_valid_ray_unprojects_back_from_its_pixel(cam, seed):
    s = _rays(cam, seed)
    xy, valid = cam.project(s)
    assert valid.any()
    rays, back = cam.unproject(np.where(valid[:, None], xy, 0.0))
    assert back[valid].all(), (cam, s[valid & ~back][:3], xy[valid & ~back][:3])
    assert _angle(rays[valid], s[valid]).max() <= 1e-7


@given(lenses(), st.integers(0, 2**16))
def test_a_valid_pixel_projects_back_from_its_ray(cam, seed):
    rng = np.random.default_rng(seed)
    n = 600
    distance = np.exp(rng.uniform(math.log(1e-3), math.log(1e9), n))
    phi = rng.uniform(0, 2 * math.pi, n)
    xy = np.stack([cam.cx + distance * np.cos(phi), cam.cy + distance * np.sin(phi)], -1)
    rays, valid = cam.unproject(xy)
    assert valid.any()
    back, ok = cam.project(np.where(valid[:, None], rays, 1.0))
    assert ok[valid].all(), (cam, xy[valid & ~ok][:3])
    error = np.linalg.norm(back[valid] - xy[valid], axis=-1)
    assert (error <= 1e-6 * np.maximum(1.0, distance[valid])).all()


def test_the_issue_26_lens_refuses_rays_whose_pixels_unprojection_refuses():
    # k3 > 0: no fold before the perspective limit; rays near 90° land beyond 1e12 px.
    k1, k2, p1, k3 = -0.1, 0.01, 5e-3, 2e-3
    cam = pf.BrownConrady(640, 480, 500, 500, 320, 240, k1=k1, k2=k2, p1=p1, k3=k3)
    assert cam.fold_radius > 1e5
    m = np.array([[1e5, 0.0], [0.0, 3e4], [5.0, 5.0]])
    t = (m * m).sum(-1)
    radial = 1 + k1 * t + k2 * t**2 + k3 * t**3  # OpenCV's formula, by hand
    x = m[:, 0] * radial + 2 * p1 * m[:, 0] * m[:, 1]
    y = m[:, 1] * radial + p1 * (t + 2 * m[:, 1] ** 2)
    pixels = np.stack([500 * x + 320, 500 * y + 240], -1)
    assert (np.abs(pixels[:2]).max(axis=-1) > 1e12).all()
    s = np.concatenate([m, np.ones((3, 1))], -1)
    xy, valid = cam.project(s)
    assert valid.tolist() == [False, False, True]
    np.testing.assert_allclose(xy[2], pixels[2], rtol=1e-12)
    rays, back = cam.unproject(xy[2])
    assert back
    assert _angle(rays, s[2]) <= 1e-9


@pytest.mark.parametrize("p1", [0.0, 1e-3])
def test_next_to_a_pole_a_ray_is_valid_only_where_its_pixel_unprojects(p1):
    # P(t) = 1 / (1 + k6 t³) has its pole at u = 2; u D'(u)/D(u) = 1 + 6 s/(1 − s) with
    # s = u⁶/64 reaches CONDITION_LIMIT = 1e4 at s = 9999/10005, where unprojection stops
    # accepting (formerly the ray at u = 1.99995 projected as valid to 1.3e6 px).
    cam = pf.BrownConrady(640, 480, 100, 100, 320, 240, k6=-(0.5**6), p1=p1)
    steep = 2.0 * (9999.0 / 10005.0) ** (1.0 / 6.0)
    if p1 == 0.0:
        assert cam.fold_radius == pytest.approx(steep, rel=1e-12)
    assert cam.fold_radius <= steep * (1 + 1e-12)
    u = np.concatenate([np.linspace(1.9, 2.0, 2001), steep * (1 + np.linspace(-1e-6, 1e-6, 21))])
    phi = np.linspace(0.0, 2 * math.pi, u.size)
    s = np.stack([u * np.cos(phi), u * np.sin(phi), np.ones(u.size)], -1)
    xy, valid = cam.project(s)
    assert valid.any()
    assert not valid.all()
    rays, back = cam.unproject(np.where(valid[:, None], xy, 0.0))
    assert back[valid].all()
    assert _angle(rays[valid], s[valid]).max() <= 1e-9
    # and the pixels out there that unproject as valid project back from their rays
    distance = np.geomspace(1e4, 1e8, 4000)
    phi = np.linspace(0.0, 2 * math.pi, distance.size)
    xy = np.stack([320 + distance * np.cos(phi), 240 + distance * np.sin(phi)], -1)
    rays, valid = cam.unproject(xy)
    assert valid.any()
    assert not valid.all()
    pixels, ok = cam.project(np.where(valid[:, None], rays, 1.0))
    assert ok[valid].all()
    error = np.linalg.norm(pixels[valid] - xy[valid], axis=-1)
    assert (error <= 1e-6 * distance[valid]).all()


@pytest.mark.parametrize("k1", [-0.2, -0.05, -1e-3])
@pytest.mark.parametrize("tiny", [0.0, 1.9e-19, -1e-19, 1e-30, 1e-16])
@pytest.mark.parametrize("fisheye", [False, True])
def test_coefficients_at_rounding_level_do_not_hide_the_fold(k1, tiny, fisheye):
    # u(1 + k1 u²) folds at u = 1/√(−3 k1); a k2 at rounding level moves that by ~k2 only.
    # Formerly the roots were found at the scale of the plane's limit alone (t ≤ 1e12),
    # where the companion matrix loses t = 1/(−3 k1) in the noise of the huge other root:
    # the fold came out at the perspective limit and batches marked most pixels invalid.
    fold = 1 / math.sqrt(-3 * k1)
    if fisheye:
        cam = pf.KannalaBrandt(64, 48, 30.0, 30.0, 32.0, 24.0, k1=k1, k2=tiny)
        fold = min(fold, math.pi)
    else:
        cam = pf.BrownConrady(64, 48, 50.0, 50.0, 32.0, 24.0, k1=k1, k2=tiny, k3=tiny)
    assert cam.fold_radius == pytest.approx(fold, rel=1e-6)
    # and the same with tangential terms at rounding level (the planar search, capped by it)
    if not fisheye:
        bent = pf.BrownConrady(64, 48, 50.0, 50.0, 32.0, 24.0, k1=k1, k2=tiny, p1=tiny, p2=tiny)
        assert bent.fold_radius <= fold * (1 + 1e-6)
        assert bent.fold_radius >= fold * (1 - 1e-4)
