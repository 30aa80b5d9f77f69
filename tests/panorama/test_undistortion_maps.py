"""The undistortion maps' fast path (a distortion lens to a pinhole of its orientation).

``reproject_maps(lens, pinhole)`` takes the lens' ``_pinhole_pixels``: the compiled
kernel where numba is installed (Brown–Conrady, Kannala–Brandt), else OpenCV's own table
where the model has one (Brown–Conrady), else the NumPy float32 projection of the
pinhole's plane (Kannala–Brandt's by one radial factor per pixel, faster than OpenCV's).
Reference routes: (1) the generic float64 route of every other reprojection (the
pinhole's world directions through ``_project_c``), computed here directly; (2) OpenCV's
``initUndistortRectifyMap`` / ``fisheye.initUndistortRectifyMap``, K and distCoeffs
written by hand (pixel centres at integers). Every route of the fast path is checked: the
compiled kernel (numba installed) on one thread and in bands on two, OpenCV's table
(``PFIELDS_COMPILED=0``) and the NumPy one with OpenCV's table switched off as well, as on
a machine without OpenCV.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import pfields as pf
from pfields import _compiled as compiled
from pfields._opencv import opencv
from pfields.cameras import _distortion_grid

cv2 = opencv()
DEG = math.pi / 180
#: The maps' bound (issue 24): the same maps to 1e-3 px where both are valid.
PIXELS = 1e-3

LENSES = {
    "opencv": pf.BrownConrady(
        640, 480, 500.0, 505.0, 322.3, 238.1, k1=-0.2, k2=0.05, p1=1e-3, p2=-5e-4
    ),
    "full_opencv": pf.BrownConrady(
        640,
        480,
        500.0,
        505.0,
        322.3,
        238.1,
        k1=-0.25,
        k2=0.06,
        p1=1e-3,
        p2=-5e-4,
        k3=-0.01,
        k4=0.02,
        k5=-0.01,
        k6=3e-3,
    ),
    "twelve": pf.BrownConrady(
        640,
        480,
        500.0,
        505.0,
        322.3,
        238.1,
        k1=-0.1,
        k2=0.01,
        p1=1e-3,
        p2=-1e-3,
        k3=1e-3,
        k4=0.01,
        s1=1e-3,
        s2=-2e-4,
        s3=-1e-3,
        s4=3e-4,
        roll=0.2,
        pitch=-0.3,
    ),
    "strong_barrel": pf.BrownConrady(200, 150, 100.0, 100.0, 100.0, 75.0, k1=-0.3, p1=2e-3),
    "radial": pf.BrownConrady(640, 480, 500.0, 500.0, 320.0, 240.0, k1=0.15, k2=-0.02),
    "opencv_fisheye": pf.KannalaBrandt(
        640, 480, 250.0, 251.0, 318.7, 241.4, k1=0.03, k2=-0.01, k3=2e-3, k4=-5e-4, roll=0.1
    ),
    "thin_prism_fisheye": pf.ThinPrismFisheye.from_fov(
        640, 480, 150 * DEG, k1=0.03, k2=-0.005, p1=1e-3, s1=1e-3
    ),
    "rad_tan_thin_prism_fisheye": pf.RadTanThinPrismFisheye.from_fov(
        640, 480, 150 * DEG, k1=0.03, k2=-0.005, p1=1e-3, s1=1e-3, pitch=0.2
    ),
}
TARGETS = {
    "same K": lambda lens: pf.undistorted(lens),
    "wide": lambda lens: pf.undistorted(lens, vfov=90 * DEG, width=500, height=400),
}


@pytest.fixture(params=["compiled", "compiled on 2 threads", "opencv", "numpy"])
def route(request, monkeypatch):
    """The fast path: compiled (numba, when installed; for Brown–Conrady and Kannala–Brandt)
    on one thread and in bands of rows on two, with OpenCV's tables, and without either
    (the NumPy projection)."""
    if request.param.startswith("compiled"):
        pytest.importorskip("numba")
        monkeypatch.setattr(compiled, "MIN_PIXELS", 0)  # these images are small
        monkeypatch.setattr(compiled, "MIN_BAND_VALUES", 0)  # and so are their bands
        monkeypatch.setattr(compiled, "_threads", None)  # undone after the test
        compiled.set_num_threads(2 if request.param.endswith("2 threads") else 1)
    else:
        monkeypatch.setenv(compiled.ENV, "0")
    if request.param == "numpy":
        monkeypatch.setattr(_distortion_grid, "_cv2", lambda: None)
    return request.param


def generic(source: pf.Camera, target: pf.Camera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The float64 route: the pinhole's world directions through the source's projection."""
    sx, sy, sz, _ = target._world_directions(np.eye(3), 0, target.height)
    with np.errstate(all="ignore"):
        x, y, ok = source._project_c(sx, sy, sz)
    ok = ok & (x >= 0) & (x <= source.width) & (y >= 0) & (y <= source.height)
    return x, y, ok


def near_an_edge(source: pf.Camera, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Pixels within the bound of the image's border (float32 may round across it)."""
    out: np.ndarray = (np.abs(x) < PIXELS) | (np.abs(x - source.width) < PIXELS)
    out |= (np.abs(y) < PIXELS) | (np.abs(y - source.height) < PIXELS)
    return out


@pytest.mark.parametrize("target", TARGETS)
@pytest.mark.parametrize("lens", LENSES)
def test_the_fast_path_is_the_generic_route(lens, target, route):
    source = LENSES[lens]
    pinhole = TARGETS[target](source)
    maps = pf.reproject_maps(source, pinhole)
    x, y, ok = generic(source, pinhole)
    assert ok.mean() > 0.2
    differ = maps.valid != ok
    assert not (differ & ~near_an_edge(source, x, y)).any()
    both = maps.valid & ok
    assert np.abs(maps.map_x[both] - x[both]).max() < PIXELS
    assert np.abs(maps.map_y[both] - y[both]).max() < PIXELS
    assert np.isnan(maps.map_x[~maps.valid]).all()
    assert np.isnan(maps.map_y[~maps.valid]).all()


def test_the_fold_is_a_disc_of_the_pinholes_plane(route):
    """A wide pinhole behind a strong barrel lens: its rim pixels lie beyond the fold."""
    source = LENSES["strong_barrel"]
    pinhole = pf.undistorted(source, vfov=150 * DEG)
    maps = pf.reproject_maps(source, pinhole)
    rays, _ = pinhole.unproject(
        np.stack(np.meshgrid(np.arange(200) + 0.5, np.arange(150) + 0.5), axis=-1)
    )
    beyond = np.hypot(rays[..., 0], rays[..., 1]) / rays[..., 2] >= source.fold_radius
    assert beyond.any()
    assert (~beyond).any()
    assert not maps.valid[beyond].any()
    _, _, ok = generic(source, pinhole)
    np.testing.assert_array_equal(maps.valid, ok)


def opencv_k(camera: pf.IntrinsicCamera) -> np.ndarray:
    return np.array(
        [[camera.fx, 0.0, camera.cx - 0.5], [0.0, camera.fy, camera.cy - 0.5], [0.0, 0.0, 1.0]]
    )


@pytest.mark.parametrize("target", TARGETS)
@pytest.mark.parametrize("lens", ["opencv", "full_opencv", "twelve", "radial", "opencv_fisheye"])
def test_the_maps_are_opencvs(lens, target, route):
    """OpenCV's tables to 1e-3 px wherever pfields' maps are valid (both routes)."""
    source = LENSES[lens]
    pinhole = TARGETS[target](source)
    maps = pf.reproject_maps(source, pinhole)
    size = (pinhole.width, pinhole.height)
    if isinstance(source, pf.KannalaBrandt):
        dist = np.array([source.k1, source.k2, source.k3, source.k4])
        cv_x, cv_y = cv2.fisheye.initUndistortRectifyMap(
            opencv_k(source), dist, np.eye(3), opencv_k(pinhole), size, cv2.CV_32FC1
        )
    else:
        names = ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6", "s1", "s2", "s3", "s4")
        dist = np.array([getattr(source, n) for n in names])
        cv_x, cv_y = cv2.initUndistortRectifyMap(
            opencv_k(source), dist, None, opencv_k(pinhole), size, cv2.CV_32FC1
        )
    valid = maps.valid
    assert valid.mean() > 0.2
    assert np.abs(maps.map_x[valid] - 0.5 - cv_x[valid]).max() < PIXELS
    assert np.abs(maps.map_y[valid] - 0.5 - cv_y[valid]).max() < PIXELS
    # the tables ``apply`` remaps with are OpenCV's, and map_x, map_y derive from them
    assert np.abs(maps._cv_x[valid] - cv_x[valid]).max() < PIXELS
    assert np.abs(maps._cv_y[valid] - cv_y[valid]).max() < PIXELS
    np.testing.assert_array_equal(maps.map_x[valid], maps._cv_x[valid] + np.float32(0.5))
    np.testing.assert_array_equal(maps.map_y[valid], maps._cv_y[valid] + np.float32(0.5))


def test_other_targets_take_the_generic_route():
    """A pinhole of another orientation, and a fisheye target: no fast path."""
    source = LENSES["opencv"]
    turned = pf.undistorted(source).replace(roll=0.1)
    assert source._pinhole_pixels(turned, 0, 4, *np.empty((2, 4, 640), np.float32)) is None
    fish = pf.KannalaBrandt(640, 480, 250.0, 250.0, 320.0, 240.0)
    assert source._pinhole_pixels(fish, 0, 4, *np.empty((2, 4, 640), np.float32)) is None


def random_lens(rng: np.random.Generator) -> pf.DistortionLens:
    """A lens of 160×120 with a random distortion and principal point."""
    f, cx, cy = rng.uniform(60, 140), rng.uniform(70, 90), rng.uniform(50, 70)
    if rng.random() < 0.5:
        k1, k2, p1, p2 = rng.uniform(-0.3, 0.2), rng.uniform(-0.05, 0.05), *rng.normal(0, 3e-3, 2)
        return pf.BrownConrady(160, 120, f, f, cx, cy, k1=k1, k2=k2, p1=p1, p2=p2)
    k1, k2 = rng.uniform(-0.05, 0.1), rng.uniform(-0.02, 0.02)
    return pf.KannalaBrandt(160, 120, f, f, cx, cy, k1=k1, k2=k2)


def test_the_border_decides_the_bounds_as_each_pixel_does(route):
    """Where the block lies inside the fold, its border's extent decides the image's bounds.

    Random lenses, and pinholes scaled so that the maps' extent falls around the image's
    edges: the validity is the fold's disc and each pixel's own bounds test on the same
    tables, and both the shortcut and the per-pixel test are taken.
    """
    rng = np.random.default_rng(24)
    taken = []
    for _ in range(60):
        lens = random_lens(rng)
        scale = rng.uniform(0.6, 1.3)
        pinhole = pf.undistorted(lens).replace(fx=lens.fx * scale, fy=lens.fy * scale)
        px, py = np.empty((2, 120, 160), np.float32)
        valid = lens._pinhole_pixels(pinhole, 0, 120, px, py)
        xn = (np.arange(160) + 0.5 - pinhole.cx) / pinhole.fx
        yn = (np.arange(120) + 0.5 - pinhole.cy) / pinhole.fy
        r = np.hypot(xn[None, :], yn[:, None])
        rc = lens.fold_radius
        inside_fold = r < (rc if not lens.equidistant else np.tan(min(rc, np.pi / 2)))
        with np.errstate(invalid="ignore"):
            inside = (px >= -0.5) & (px <= 159.5) & (py >= -0.5) & (py <= 119.5)
        np.testing.assert_array_equal(valid, inside_fold & inside)
        if inside_fold.all():
            taken.append(_distortion_grid._inside_by_border(px, py, -0.5, 159.5, 119.5))
    assert sum(taken) >= 10
    assert len(taken) - sum(taken) >= 10


def test_the_border_shortcut_refuses_nan_and_thin_blocks():
    table = np.tile(np.arange(10, dtype=np.float32), (5, 1))
    rows = np.tile(np.arange(5, dtype=np.float32)[:, None], (1, 10))
    # steps of 1 px: a margin of 1 px on every side
    assert _distortion_grid._inside_by_border(table, rows, -1.0, 10.0, 5.0)
    assert not _distortion_grid._inside_by_border(table, rows, -0.9, 10.0, 5.0)
    assert not _distortion_grid._inside_by_border(table, rows, -1.0, 9.9, 5.0)
    assert not _distortion_grid._inside_by_border(table, rows, -1.0, 10.0, 4.9)
    table[2, 0] = np.nan
    assert not _distortion_grid._inside_by_border(table, rows, -9.0, 99.0, 99.0)
    assert not _distortion_grid._inside_by_border(table[:1], rows[:1], -9.0, 99.0, 99.0)


@pytest.mark.parametrize("lens", ["opencv_fisheye", "radial"])
def test_the_principal_points_pixel_maps_to_it(lens, route):
    """A pixel centre on the optical axis (r = 0: the radial factor's 0/0 avoided)."""
    source = LENSES[lens].replace(cx=320.5, cy=240.5)
    maps = pf.reproject_maps(source, pf.undistorted(source))
    assert maps.valid[240, 320]
    assert maps.map_x[240, 320] == np.float32(320.5)
    assert maps.map_y[240, 320] == np.float32(240.5)
    assert np.isfinite(maps.map_x[maps.valid]).all()


def test_map_x_and_map_y_are_built_when_first_read():
    """Maps that are only applied never build pfields' tables; read, they are cached."""
    source = LENSES["strong_barrel"]
    maps = pf.reproject_maps(source, pf.undistorted(source, vfov=150 * DEG))
    assert not maps.valid.all()
    view = maps.apply(np.full((150, 200), 7, np.uint8))
    assert (view.image[maps.valid] == 7).all()
    assert "map_x" not in vars(maps)
    assert "map_y" not in vars(maps)
    assert maps.map_x is maps.map_x
    assert not maps.map_x.flags.writeable
    np.testing.assert_array_equal(np.isnan(maps.map_y), ~maps.valid)
