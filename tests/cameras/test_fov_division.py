"""The FOV (Devernay–Faugeras) and division (Fitzgibbon) models: closed forms both ways."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

import pfields as pf
from pfields import testing as pft


def unit_rays(n, max_angle, seed=0):
    rng = np.random.default_rng(seed)
    theta = rng.uniform(0, max_angle, n)
    phi = rng.uniform(0, 2 * math.pi, n)
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], -1)


def radii_and_angles(cam, rays):
    xy, valid = cam.project(rays)
    m = (xy - [cam.cx, cam.cy]) / [cam.fx, cam.fy]
    return np.hypot(m[:, 0], m[:, 1]), np.arccos(np.clip(rays[:, 2], -1, 1)), valid


@pytest.mark.parametrize(
    "cam",
    [
        pf.FieldOfView(64, 48, 30.0, 31.0, 32.0, 24.0, roll=0.2, pitch=0.1),
        pf.Division(64, 48, 30.0, 31.0, 32.0, 24.0, roll=0.2, pitch=0.1),
    ],
    ids=["fov omega=0", "division k1=0"],
)
def test_the_default_parameter_is_the_pinhole(cam):
    pin = pf.Pinhole(64, 48, 30.0, 31.0, 32.0, 24.0, roll=0.2, pitch=0.1)
    rays = unit_rays(300, 1.5)
    np.testing.assert_allclose(cam.project(rays)[0], pin.project(rays)[0], atol=1e-12)
    xy = np.random.default_rng(1).uniform(-10, 70, (300, 2))
    np.testing.assert_allclose(cam.unproject(xy)[0], pin.unproject(xy)[0], atol=1e-15)
    pft.assert_fields_close(
        pf.perspective_field(cam), pf.perspective_field(pin), up_atol=1e-12, latitude_atol=1e-12
    )
    assert not cam.project(np.array([0.1, 0.0, -1.0]))[1]
    assert cam.special_cases == ("pinhole",)
    assert cam.max_vfov() == math.pi


@pytest.mark.parametrize("omega", [0.3, 0.9, 1.5])
def test_fov_is_devernay_faugeras_in_front_and_monotonic_behind(omega):
    cam = pf.FieldOfView(100, 100, 40.0, 40.0, 50.0, 50.0, omega=omega)
    front = unit_rays(500, 1.5)
    r, theta, valid = radii_and_angles(cam, front)
    assert valid.all()
    ru = np.tan(theta)
    np.testing.assert_allclose(r, np.arctan(2 * ru * math.tan(omega / 2)) / omega, atol=1e-13)
    every = unit_rays(2000, math.pi * (1 - 1e-6), seed=2)
    r, theta, valid = radii_and_angles(cam, every)
    assert valid.all()
    order = np.argsort(theta)
    assert (np.diff(r[order]) > 0).all()  # ρ increases up to the backward axis
    assert r.max() < math.pi / omega
    # pixels beyond r = π/ω see nothing
    xy = np.array([[50 + 40 * math.pi / omega * (1 + 1e-9), 50.0]])
    assert not cam.unproject(xy)[1].any()
    assert cam.max_vfov({"omega": omega}) == 2 * math.pi


def test_fov_unprojection_is_the_inverse_closed_form():
    omega = 0.8
    cam = pf.FieldOfView(200, 200, 50.0, 50.0, 100.0, 100.0, omega=omega)
    xy = np.random.default_rng(3).uniform(0, 200, (300, 2))
    rays, valid = cam.unproject(xy)
    assert valid.all()
    rd = np.hypot(xy[:, 0] - 100, xy[:, 1] - 100) / 50
    expected = np.arctan2(np.sin(omega * rd), 2 * math.tan(omega / 2) * np.cos(omega * rd))
    np.testing.assert_allclose(np.arccos(rays[:, 2]), expected, atol=1e-13)
    assert (expected > math.pi / 2).any()  # COLMAP's cam_from_img flips these rays


def test_fov_small_omega_tends_to_the_pinhole():
    pin = pf.Pinhole(64, 48, 30.0, 30.0, 32.0, 24.0)
    fov = pf.FieldOfView(64, 48, 30.0, 30.0, 32.0, 24.0, omega=1e-6)
    xy = np.random.default_rng(4).uniform(0, [64, 48], (200, 2))
    np.testing.assert_allclose(fov.unproject(xy)[0], pin.unproject(xy)[0], atol=1e-11)


@pytest.mark.parametrize("k1", [-0.4, -0.1, 0.05, 0.2])
def test_division_unprojection_is_the_undistorted_point(k1):
    cam = pf.Division(200, 150, 60.0, 62.0, 100.0, 75.0, k1=k1)
    xy = np.random.default_rng(5).uniform(0, [200, 150], (400, 2))
    rays, valid = cam.unproject(xy)
    m = (xy - [100.0, 75.0]) / [60.0, 62.0]
    r2 = (m * m).sum(axis=1)
    np.testing.assert_array_equal(valid, 1 - k1 * r2 > 0)
    q = 1 + k1 * r2
    expected = np.concatenate([m, q[:, None]], axis=1)
    expected /= np.linalg.norm(expected, axis=1, keepdims=True)  # (m, 1 + k1 r²), any sign
    np.testing.assert_allclose(rays[valid], expected[valid], atol=1e-15)
    back, ok = cam.project(rays[valid])
    assert ok.all()
    np.testing.assert_allclose(back, xy[valid], atol=1e-10)


def test_division_domain_for_positive_k1():
    k1 = 0.1
    cam = pf.Division(100, 100, 20.0, 20.0, 50.0, 50.0, k1=k1)
    top = math.atan(1 / (2 * math.sqrt(k1)))
    assert cam.max_angle == pytest.approx(top, rel=1e-14)
    rays = unit_rays(1000, top * (1 - 1e-9), seed=6)
    r, theta, valid = radii_and_angles(cam, rays)
    assert valid.all()
    assert r.max() < 1 / math.sqrt(k1)
    tilted = np.array([[math.sin(top + 1e-6), 0.0, math.cos(top + 1e-6)]])
    assert not cam.project(tilted)[1].any()
    # an independent inverse: the angle of (r, 1 + k1 r²) solved by bisection
    for ri, ti in zip(r[:20], theta[:20], strict=True):
        found = brentq(lambda s, ti=ti: math.atan2(s, 1 + k1 * s * s) - ti, 0, 1 / math.sqrt(k1))
        assert found == pytest.approx(ri, rel=1e-10)


def test_division_with_barrel_distortion_sees_behind_the_camera():
    cam = pf.Division.from_fov(100, 100, math.radians(240), k1=-0.3)
    assert cam.max_vfov({"k1": -0.3}) == 2 * math.pi
    rays = unit_rays(1000, math.radians(170), seed=7)
    xy, valid = cam.project(rays)
    assert valid.all()
    back, ok = cam.unproject(xy)
    assert ok.all()
    np.testing.assert_allclose(back, rays, atol=1e-12)
