"""The fisheye distortion models: Kannala–Brandt, thin-prism and RadTan fisheyes."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from scipy.optimize import brentq

import pfields as pf
from pfields import testing as pft
from pfields.conventions import OPENCV_OFFSET

K4 = {"k1": 0.06, "k2": -0.012, "k3": 1.5e-3, "k4": -2e-4}
DIRECTIONAL = {"p1": 1e-3, "p2": -7e-4, "s1": 8e-4, "s2": -1e-4, "s3": -5e-4, "s4": 2e-4}


def unit_rays(n, max_angle, seed=0):
    rng = np.random.default_rng(seed)
    theta = rng.uniform(0, max_angle, n)
    phi = rng.uniform(0, 2 * math.pi, n)
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], -1)


def test_zero_coefficients_are_the_equidistant_fisheye():
    cam = pf.KannalaBrandt(320, 240, 80.0, 82.0, 161.0, 119.0, roll=0.1, pitch=0.2)
    rays = unit_rays(400, 3.1)
    xy, valid = cam.project(rays)
    assert valid.all()
    theta = np.arctan2(np.hypot(rays[:, 0], rays[:, 1]), rays[:, 2])
    planar = np.hypot(rays[:, 0], rays[:, 1])
    expected = np.stack(
        [80.0 * theta * rays[:, 0] / planar + 161.0, 82.0 * theta * rays[:, 1] / planar + 119.0],
        -1,
    )
    np.testing.assert_allclose(xy, expected, atol=1e-12)
    back, ok = cam.unproject(xy)
    assert ok.all()
    np.testing.assert_allclose(back, rays, atol=1e-12)
    assert cam.fold_radius == math.pi
    assert cam.max_vfov() == 2 * math.pi


def test_kannala_brandt_unprojection_against_brentq_and_beyond_90_degrees():
    cam = pf.KannalaBrandt(640, 480, 200.0, 200.0, 320.0, 240.0, **K4)
    xy = np.random.default_rng(1).uniform([0, 0], [640, 480], (200, 2))
    rays, valid = cam.unproject(xy)
    assert valid.all()
    r = np.hypot(xy[:, 0] - 320.0, xy[:, 1] - 240.0) / 200.0

    def theta_d(t):
        t2 = t * t
        return t * (1 + t2 * (K4["k1"] + t2 * (K4["k2"] + t2 * (K4["k3"] + t2 * K4["k4"]))))

    theta = np.array([brentq(lambda t, r=r: theta_d(t) - r, 0, cam.fold_radius) for r in r])
    np.testing.assert_allclose(np.arccos(rays[:, 2]), theta, atol=1e-12)
    assert (theta > math.pi / 2).any()  # rays behind the image plane (COLMAP stops at 90°)


def test_kannala_brandt_fold():
    cam = pf.KannalaBrandt(10, 10, 3.0, 3.0, 5.0, 5.0, k1=-0.1)
    fold = math.sqrt(1 / 0.3)  # 1 + 3 k1 θ² = 0
    assert cam.fold_radius == pytest.approx(fold, rel=1e-14)
    assert cam.max_vfov({"k1": -0.1}) == pytest.approx(2 * fold, rel=1e-14)
    edge = fold * (1 - 0.1 * fold * fold)
    near = np.array([[5 + 3 * edge * (1 - 1e-7), 5.0], [5 + 3 * edge * (1 + 1e-9), 5.0]])
    rays, valid = cam.unproject(near)
    assert valid.tolist() == [True, False]
    assert np.arccos(rays[0, 2]) < fold
    np.testing.assert_allclose(cam.project(rays[:1])[0], near[:1], atol=1e-9)


def test_kannala_brandt_equals_cv2_fisheye_in_front_of_the_camera():
    cam = pf.KannalaBrandt(640, 480, 250.0, 255.0, 322.0, 236.0, **K4)
    rays = unit_rays(500, math.radians(85))
    xy, valid = cam.project(rays)
    assert valid.all()
    k = np.array([[250.0, 0, 322.0 - OPENCV_OFFSET], [0, 255.0, 236.0 - OPENCV_OFFSET], [0, 0, 1]])
    d = np.array([K4["k1"], K4["k2"], K4["k3"], K4["k4"]])
    ref, _ = cv2.fisheye.projectPoints(rays[:, None], np.zeros(3), np.zeros(3), k, d)
    np.testing.assert_allclose(xy, ref[:, 0] + OPENCV_OFFSET, atol=1e-9)


@pytest.mark.parametrize("model", [pf.ThinPrismFisheye, pf.RadTanThinPrismFisheye])
def test_without_directional_terms_the_fisheyes_are_kannala_brandt(model):
    kb = pf.KannalaBrandt(64, 48, 20.0, 21.0, 30.0, 25.0, **K4, roll=0.2, pitch=0.5)
    other = model(64, 48, 20.0, 21.0, 30.0, 25.0, **K4, roll=0.2, pitch=0.5)
    assert "kannala_brandt" in model.special_cases
    rays = unit_rays(300, 2.5)
    np.testing.assert_array_equal(other.project(rays)[0], kb.project(rays)[0])
    xy = np.random.default_rng(2).uniform(0, [64, 48], (300, 2))
    np.testing.assert_array_equal(other.unproject(xy)[0], kb.unproject(xy)[0])
    pft.assert_fields_close(
        pf.perspective_field(other), pf.perspective_field(kb), up_atol=0, latitude_atol=0
    )


def test_rad_tan_applies_the_directional_terms_after_the_radial_distortion():
    kb = pf.KannalaBrandt(64, 48, 20.0, 20.0, 32.0, 24.0, **K4)
    rt = pf.RadTanThinPrismFisheye(64, 48, 20.0, 20.0, 32.0, 24.0, **K4, **DIRECTIONAL)
    tp = pf.ThinPrismFisheye(64, 48, 20.0, 20.0, 32.0, 24.0, **K4, **DIRECTIONAL)
    rays = unit_rays(200, 2.0)
    radial = (kb.project(rays)[0] - [32.0, 24.0]) / 20.0  # the radial image y
    x, y = radial[:, 0], radial[:, 1]
    t = x * x + y * y
    p1, p2 = DIRECTIONAL["p1"], DIRECTIONAL["p2"]
    s1, s2, s3, s4 = (DIRECTIONAL[n] for n in ("s1", "s2", "s3", "s4"))
    xd = x + 2 * p1 * x * y + p2 * (t + 2 * x * x) + s1 * t + s2 * t * t
    yd = y + p1 * (t + 2 * y * y) + 2 * p2 * x * y + s3 * t + s4 * t * t
    np.testing.assert_allclose(rt.project(rays)[0], np.stack([xd, yd], -1) * 20 + [32, 24], 1e-12)
    assert np.abs(tp.project(rays)[0] - rt.project(rays)[0]).max() > 1e-3  # not the same model


@pytest.mark.parametrize("model", [pf.ThinPrismFisheye, pf.RadTanThinPrismFisheye])
def test_directional_fisheyes_invert_to_their_rays_up_to_the_fold(model):
    cam = model(400, 400, 60.0, 60.0, 200.0, 200.0, **K4, **DIRECTIONAL)
    rc = cam.fold_radius
    assert 2.3 < rc <= math.pi
    rays = unit_rays(2000, min(rc, math.pi) * 0.999, seed=3)
    xy, valid = cam.project(rays)
    assert valid.all()
    back, ok = cam.unproject(xy)
    assert ok.all()
    np.testing.assert_allclose(back, rays, atol=1e-10)
    grid = np.random.default_rng(4).uniform(0, 400, (2000, 2))
    rays, valid = cam.unproject(grid)
    np.testing.assert_allclose(cam.project(rays[valid])[0], grid[valid], atol=1e-9)
