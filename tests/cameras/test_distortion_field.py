"""The field of the distortion models with tangential or prism terms (``_distortion_field``).

Cameras whose focal is large enough for the coarse grid of first guesses (8 pixels at most
0.05 focal lengths apart), with the zenith or the fold in view: the float32 field (one
float32 Newton step from the guess, the tail in float32) against the float64 field to the
documented 1e-5 rad with the same validity, the float64 grid against the pointwise route
(which starts from the radial guess) to 1e-12, the float32 tail's derivative toward the
zenith against the lens' own ``_plane_differential``, and the guesses against the exact
inverse.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import pfields as pf
from pfields.cameras import _distortion_field as field_module
from pfields.cameras._distortion_field import coarse_guess, toward_zenith
from pfields.cameras._distortion_solve import undistort

from .conftest import up_angle

WIDE = math.radians(150)
CAMERAS = {
    "opencv": pf.BrownConrady.from_fov(
        320, 240, 1.2, k1=-0.1, k2=0.01, p1=1e-3, p2=-1e-3, roll=0.2, pitch=0.4
    ),
    "full_opencv_zenith": pf.BrownConrady.from_fov(
        320, 240, 1.2, k1=-0.1, k2=0.01, p1=2e-3, p2=-1e-3, k3=1e-3, k4=0.01, k5=-1e-3,
        k6=1e-4, s1=1e-3, s4=-1e-3, roll=-0.3, pitch=1.15,
    ),
    "opencv_aspect_off_centre": pf.BrownConrady(
        320, 240, 260.0, 230.0, 140.0, 131.0, k1=-0.12, k2=0.02, p1=-2e-3, p2=1.5e-3,
        roll=2.5, pitch=-0.7,
    ),
    "brown_fold": pf.BrownConrady.from_fov(
        480, 360, 1.4, k1=-0.25, p1=2e-3, p2=1e-3, roll=0.1, pitch=0.2
    ),
    "thin_prism_fisheye": pf.ThinPrismFisheye.from_fov(
        640, 480, WIDE, k1=0.03, k2=-0.015, p1=1e-3, s1=1e-3, roll=0.2, pitch=0.4
    ),
    "thin_prism_fisheye_zenith": pf.ThinPrismFisheye.from_fov(
        640, 480, WIDE, k1=0.02, p2=-2e-3, s2=1e-3, s3=-1e-3, roll=0.4, pitch=1.3
    ),
    "rad_tan_thin_prism_fisheye": pf.RadTanThinPrismFisheye.from_fov(
        640, 480, WIDE, k1=0.03, k2=-0.01, p1=1e-3, s1=1e-3, roll=-0.2, pitch=0.9
    ),
}  # fmt: skip
IDS = list(CAMERAS)


def pixel_centres(cam: pf.Camera) -> np.ndarray:
    xs, ys = np.meshgrid(np.arange(cam.width) + 0.5, np.arange(cam.height) + 0.5)
    return np.stack([xs, ys], axis=-1)


@pytest.fixture(scope="module")
def fields64() -> dict[str, pf.PerspectiveField]:
    return {name: pf.perspective_field(cam) for name, cam in CAMERAS.items()}


def test_cameras_exercise_the_guess_the_fold_and_the_zenith(fields64):
    for name, cam in CAMERAS.items():
        assert 8 / min(cam.fx, cam.fy) <= field_module.COARSE_SPAN, name
    # the fold's image (invalid pixels) and the zenith (|latitude| near π/2) are in view
    assert not fields64["brown_fold"].valid.all()
    assert not fields64["thin_prism_fisheye"].valid.all()
    for name in ("full_opencv_zenith", "thin_prism_fisheye_zenith", "rad_tan_thin_prism_fisheye"):
        latitude = fields64[name].latitude
        assert np.nanmax(np.abs(latitude)) > 1.5, name


@pytest.mark.parametrize("name", IDS)
def test_float32_field_within_the_bound_with_the_same_validity(name, fields64, monkeypatch):
    cam = CAMERAS[name]
    grid = fields64[name]
    # count the pixels the float32 path leaves to float64
    left = []
    field64 = field_module.field64

    def counted(lens, mx, my, start, a):
        left.append(np.size(mx))
        return field64(lens, mx, my, start, a)

    monkeypatch.setattr(field_module, "field64", counted)
    single = pf.perspective_field(cam, dtype=np.float32)
    assert single.up.dtype == single.latitude.dtype == np.float32
    np.testing.assert_array_equal(single.valid, grid.valid)
    v = grid.valid
    assert up_angle(single.up[v].astype(np.float64), grid.up[v]).max() < 1e-5
    np.testing.assert_allclose(single.latitude[v], grid.latitude[v], atol=1e-5, rtol=0)
    assert np.isnan(single.up[~v]).all()
    assert np.isnan(single.latitude[~v]).all()
    # most valid pixels are float32's own: those near a pole or the fold, and those
    # beyond the fold's image, are float64's
    assert sum(left) < (~v).sum() + 0.35 * v.sum()


@pytest.mark.parametrize("name", IDS)
def test_float64_grid_equals_the_pointwise_route(name, fields64):
    cam = CAMERAS[name]
    grid = fields64[name]
    points = pf.perspective_at(cam, pixel_centres(cam))
    np.testing.assert_array_equal(grid.valid, points.valid)
    v = grid.valid
    # the up vector turns by 1/(distance to the zenith's image) per unit of the ray
    turn = np.cos(grid.latitude[v])
    assert (up_angle(grid.up[v], points.up[v]) * turn).max() < 1e-12
    np.testing.assert_allclose(grid.latitude[v], points.latitude[v], atol=1e-12, rtol=0)


@pytest.mark.parametrize("name", ["opencv", "thin_prism_fisheye"])
def test_toward_zenith_is_the_plane_differential(name):
    """``d`` and ``du ∝ a_xy + k u`` against the lens' ray and ``_plane_differential``."""
    cam = CAMERAS[name]
    rng = np.random.default_rng(7)
    r = 0.95 * min(cam.fold_radius, 2.0) * np.sqrt(rng.uniform(0, 1, 2000))
    phi = rng.uniform(0, 2 * math.pi, r.size)
    ux, uy = np.append(r * np.cos(phi), [0.0, 1e-9]), np.append(r * np.sin(phi), [0.0, 0.0])
    for _ in range(3):
        a = rng.normal(size=3)
        a /= np.linalg.norm(a)
        d, k = toward_zenith(ux, uy, ux * ux + uy * uy, tuple(a), cam.equidistant)
        dx, dy = a[0] + k * ux, a[1] + k * uy
        rx, ry, rz, angle = cam._rays_and_angle(ux, uy)
        d_ref = a[0] * rx + a[1] * ry + a[2] * rz
        tx, ty, tz = a[0] - d_ref * rx, a[1] - d_ref * ry, a[2] - d_ref * rz
        ex, ey = cam._plane_differential(rx, ry, rz, tx, ty, tz, angle)
        np.testing.assert_allclose(d, d_ref, atol=1e-14, rtol=0)
        scale = np.hypot(dx, dy) * np.hypot(ex, ey)
        assert (np.abs(dx * ey - dy * ex) <= 1e-12 * scale).all()  # parallel ...
        assert (dx * ex + dy * ey > 0).all()  # ... and the same way


@pytest.mark.parametrize("name", ["opencv", "full_opencv_zenith", "thin_prism_fisheye"])
def test_coarse_guess_against_the_exact_inverse(name):
    cam = CAMERAS[name]
    mx = (np.arange(cam.width) + 0.5 - cam.cx) / cam.fx
    my = (np.arange(cam.height) + 0.5 - cam.cy) / cam.fy
    bx, by = np.meshgrid(mx, my)
    ux, uy, ok, _ = undistort(cam, bx, by)
    # (COARSE/f)⁴·|u⁗|: f = 175 and 181 here, near the largest node spacing COARSE_SPAN,
    # and the fisheye's fold near the rim (a larger step goes to float64)
    for dtype, bound in ((np.float64, 5e-5), (np.float32, 5e-5)):
        gx, gy = coarse_guess(cam, dtype)(0, cam.height)
        assert gx.dtype == gy.dtype == dtype
        has = np.isfinite(gx) & np.isfinite(gy)
        assert has.mean() > 0.6
        assert ok[has].all()  # a guess only where the inverse exists
        rim = field_module.COARSE_INSIDE * cam.fold_radius
        assert (np.hypot(ux[has], uy[has]) < rim * 1.01).all()
        error = np.maximum(np.abs(gx[has] - ux[has]), np.abs(gy[has] - uy[has]))
        assert error.max() < bound
    # rows of a block are the same as rows of the whole
    rows = coarse_guess(cam, np.float64)
    whole, part = rows(0, cam.height)[0], rows(37, 90)[0]
    np.testing.assert_array_equal(part, whole[37:90])
