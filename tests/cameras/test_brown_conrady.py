"""Brown–Conrady: OpenCV's distortion, its special cases, its fold and its Newton inverse."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from scipy.optimize import brentq, fsolve

import pfields as pf
from pfields import testing as pft
from pfields.conventions import OPENCV_OFFSET

TWELVE = {
    "k1": -0.21,
    "k2": 0.035,
    "p1": 1.2e-3,
    "p2": -8e-4,
    "k3": -4e-3,
    "k4": 0.03,
    "k5": -2e-3,
    "k6": 5e-4,
    "s1": 9e-4,
    "s2": -1e-4,
    "s3": -6e-4,
    "s4": 2e-4,
}
ORDER = ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6", "s1", "s2", "s3", "s4")


def rays_in_front(n, max_angle, seed=0):
    rng = np.random.default_rng(seed)
    theta = rng.uniform(0, max_angle, n)
    phi = rng.uniform(0, 2 * math.pi, n)
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], -1)


def test_zero_distortion_is_the_pinhole():
    bc = pf.BrownConrady(64, 48, 50.0, 52.0, 30.5, 25.0, roll=0.2, pitch=-0.3)
    pin = pf.Pinhole(64, 48, 50.0, 52.0, 30.5, 25.0, roll=0.2, pitch=-0.3)
    xy = np.random.default_rng(1).uniform(-20, 80, (200, 2))
    np.testing.assert_allclose(bc.unproject(xy)[0], pin.unproject(xy)[0], atol=1e-15)
    rays = rays_in_front(200, 1.5)
    np.testing.assert_allclose(bc.project(rays)[0], pin.project(rays)[0], atol=1e-12)
    pft.assert_fields_close(
        pf.perspective_field(bc), pf.perspective_field(pin), up_atol=1e-12, latitude_atol=1e-12
    )
    assert bc.fold_radius == 1e6
    assert bc.special_cases == ("pinhole",)


def test_fields_follow_opencv_order():
    dist = [TWELVE[n] for n in ORDER]
    cam = pf.BrownConrady(640, 480, 400.0, 410.0, 320.0, 240.0, *dist)
    assert cam == pf.BrownConrady(640, 480, 400.0, 410.0, 320.0, 240.0, **TWELVE)
    assert tuple(p.name for p in cam.parameters) == ORDER


@pytest.mark.parametrize("count", [4, 5, 8, 12])
def test_projection_equals_cv2_project_points(count):
    names = ORDER[:count]
    own = {n: TWELVE[n] for n in names}
    cam = pf.BrownConrady(640, 480, 400.0, 410.0, 322.0, 236.0, **own)
    rays = rays_in_front(500, cam.max_angle * 0.9 if cam.max_angle < 1.4 else 1.2)
    xy, valid = cam.project(rays)
    assert valid.all()
    k = np.array([[400.0, 0, 322.0 - OPENCV_OFFSET], [0, 410.0, 236.0 - OPENCV_OFFSET], [0, 0, 1]])
    dist = np.array([TWELVE[n] for n in names])
    ref, _ = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), k, dist)
    np.testing.assert_allclose(xy, ref[:, 0] + OPENCV_OFFSET, atol=1e-9)


def test_unprojection_equals_converged_cv2_undistort_and_an_independent_solver():
    cam = pf.BrownConrady(640, 480, 500.0, 510.0, 322.0, 236.0, **TWELVE)
    xy = np.random.default_rng(2).uniform([0, 0], [640, 480], (300, 2))
    rays, valid = cam.unproject(xy)
    assert valid.all()
    k = cam.replace(cx=cam.cx - OPENCV_OFFSET, cy=cam.cy - OPENCV_OFFSET)
    kmat = np.array([[k.fx, 0, k.cx], [0, k.fy, k.cy], [0, 0, 1]])
    dist = np.array([TWELVE[n] for n in ORDER])
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 1000, 1e-13)
    ref = cv2.undistortPoints((xy - OPENCV_OFFSET)[:, None], kmat, dist, criteria=criteria)[:, 0]
    np.testing.assert_allclose(rays[:, :2] / rays[:, 2:], ref, atol=1e-9)
    # an independent 2-D root finder on the forward model
    for (x, y), ray in zip(xy[:20], rays[:20], strict=True):

        def residual(u, x=x, y=y):
            px, py, _ = cam._project_c(np.array([u[0]]), np.array([u[1]]), np.array([1.0]))
            return [px[0] - x, py[0] - y]

        u = fsolve(residual, [0.0, 0.0], xtol=1e-12)
        np.testing.assert_allclose(ray[:2] / ray[2], u, atol=1e-10)


@pytest.mark.parametrize("k1", [-0.5, -0.2, -0.05])
def test_fold_of_k1_alone_and_what_lies_beyond(k1):
    cam = pf.BrownConrady(800, 800, 200.0, 200.0, 400.0, 400.0, k1=k1)
    fold = 1 / math.sqrt(-3 * k1)  # d/dr [r (1 + k1 r²)] = 1 + 3 k1 r² = 0
    assert cam.fold_radius == pytest.approx(fold, rel=1e-14)
    assert cam.max_angle == pytest.approx(math.atan(fold), rel=1e-14)
    edge = fold * (1 + k1 * fold * fold)  # the largest distorted radius
    for r, inside in [(edge * (1 - 1e-6), True), (edge * (1 + 1e-9), False), (3 * edge, False)]:
        px = np.array([[400.0 + 200.0 * r, 400.0]])
        rays, valid = cam.unproject(px)
        assert bool(valid[0]) is inside
        if inside:  # the ray before the fold, never the one beyond it
            u = rays[0, 0] / rays[0, 2]
            assert u < fold
            assert u == pytest.approx(
                brentq(lambda v, r=r: v * (1 + k1 * v * v) - r, 0, fold), 1e-9
            )
            np.testing.assert_allclose(cam.project(rays)[0], px, atol=1e-9)
        else:
            assert np.isnan(rays).all()
    # rays beyond the fold do not project
    beyond = np.array([[math.sin(math.atan(fold) + 1e-6), 0.0, math.cos(math.atan(fold) + 1e-6)]])
    assert not cam.project(beyond)[1].any()


def test_fold_of_two_radial_terms_and_of_the_rational_pole():
    cam = pf.BrownConrady(10, 10, 5.0, 5.0, 5.0, 5.0, k1=-0.3, k2=0.02)
    t = (0.9 - math.sqrt(0.81 - 0.4)) / 0.2  # 1 + 3 k1 t + 5 k2 t² = 0
    assert cam.fold_radius == pytest.approx(math.sqrt(t), rel=1e-13)
    assert pf.BrownConrady(10, 10, 5, 5, 5, 5, k1=-0.3, k2=0.05).fold_radius == 1e6  # no root
    pole = pf.BrownConrady(10, 10, 5.0, 5.0, 5.0, 5.0, k1=0.1, k4=-0.25)
    assert pole.fold_radius <= 2.0  # 1 − 0.25 r² = 0 at r = 2, the image blows up there
    u = np.linspace(0.01, pole.fold_radius * (1 - 1e-9), 1000)
    r = u * (1 + 0.1 * u * u) / (1 - 0.25 * u * u)
    assert (np.diff(r) > 0).all()


def test_tangential_fold_is_tight_and_one_to_one():
    cam = pf.BrownConrady(400, 400, 200.0, 200.0, 200.0, 200.0, k1=-0.25, p1=0.02, s3=0.01)
    rc = cam.fold_radius
    radial = pf.BrownConrady(400, 400, 200.0, 200.0, 200.0, 200.0, k1=-0.25).fold_radius
    assert rc < radial
    phi = np.linspace(0, 2 * math.pi, 2000)
    terms = cam._terms
    inside = terms.determinant(rc * np.cos(phi) * (1 - 1e-6), rc * np.sin(phi) * (1 - 1e-6))
    assert (inside > 0).all()
    outside = terms.determinant(rc * np.cos(phi) * (1 + 1e-5), rc * np.sin(phi) * (1 + 1e-5))
    assert (outside <= 0).any()  # the disc touches the fold
    # every valid pixel's ray projects back; every ray inside the disc is found again
    xy = np.random.default_rng(3).uniform(0, 400, (2000, 2))
    rays, valid = cam.unproject(xy)
    assert 0.3 < valid.mean() < 1
    np.testing.assert_allclose(cam.project(rays[valid])[0], xy[valid], atol=1e-9)
    inner = rays_in_front(2000, math.atan(rc) * 0.999, seed=4)
    px, ok = cam.project(inner)
    assert ok.all()
    back, ok = cam.unproject(px)
    assert ok.all()
    np.testing.assert_allclose(back, inner, atol=1e-10)


def test_tiny_tangential_terms_are_continuous_with_the_radial_path():
    radial = pf.BrownConrady(64, 48, 40.0, 40.0, 32.0, 24.0, k1=-0.2, k2=0.03)
    planar = radial.replace(p1=1e-14)
    assert radial._terms.radial_only
    assert not planar._terms.radial_only
    xy = np.random.default_rng(5).uniform(0, [64, 48], (300, 2))
    np.testing.assert_allclose(planar.unproject(xy)[0], radial.unproject(xy)[0], atol=1e-12)
    pft.assert_fields_close(
        pf.perspective_field(planar),
        pf.perspective_field(radial),
        up_atol=1e-11,
        latitude_atol=1e-12,
    )


def test_sampled_cameras_keep_the_image_inside_the_fold():
    cam = pf.BrownConrady.sample(
        60, 20, vfov=1.5, roll=0.0, pitch=0.0, cx=30.0, cy=10.0, k1=-0.3, k2=0.0
    )
    assert cam.fy > pf.BrownConrady.from_fov(60, 20, 1.5, k1=-0.3).fy
    assert pf.perspective_field(cam).valid.all()
    wide = pf.BrownConrady.from_fov(60, 20, 1.5, k1=-0.3)
    assert not pf.perspective_field(wide).valid.all()
