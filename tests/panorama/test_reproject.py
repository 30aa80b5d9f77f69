"""Tests of reprojection between cameras with the same centre (undistort, upright).

Reference routes: (1) OpenCV's ``initUndistortRectifyMap`` and
``fisheye.initUndistortRectifyMap`` (K, distCoeffs and R written by hand here, with
OpenCV's pixel centres at integers: ``cx_cv = cx − 0.5``), and the images of
``cv2.undistort`` / ``cv2.fisheye.undistortImage``; (2) world directions: a target pixel
and the source pixel it samples see the same world direction (``Rᵀ unproject``);
(3) ``render_maps``: an equirectangular source is a panorama; (4) the laws of
``pfields.testing.laws.check_reproject`` for every model (tests/cameras/test_laws.py).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given

import pfields as pf
from pfields._opencv import opencv
from pfields.cameras import camera_from_world
from pfields.errors import InvalidInputError, InvalidTypeError
from pfields.panorama import RenderMaps
from pfields.testing import cameras

cv2 = opencv()
DEG = math.pi / 180


def opencv_k(camera: pf.IntrinsicCamera) -> np.ndarray:
    """OpenCV's camera matrix of a pfields camera: principal point half a pixel up-left."""
    return np.array(
        [[camera.fx, 0.0, camera.cx - 0.5], [0.0, camera.fy, camera.cy - 0.5], [0.0, 0.0, 1.0]]
    )


def opencv_r(source: pf.Camera, target: pf.Camera) -> np.ndarray:
    """OpenCV's rectification ``R`` (source-frame rays to target-frame rays): ``R_T R_Sᵀ``."""
    return camera_from_world(target.roll, target.pitch, 0.0) @ (
        camera_from_world(source.roll, source.pitch, 0.0).T
    )


def centres(camera: pf.Camera) -> np.ndarray:
    xs, ys = np.meshgrid(np.arange(camera.width) + 0.5, np.arange(camera.height) + 0.5)
    return np.stack([xs, ys], axis=-1)


def smooth_image(height: int, width: int, dtype: type = np.uint8) -> np.ndarray:
    y, x = np.mgrid[0:height, 0:width]
    image = np.stack(
        [
            127 + 100 * np.sin(x / 7.0) * np.cos(y / 11.0),
            127 + 100 * np.cos((x + y) / 13.0),
            127 + 100 * np.sin(y / 5.0),
        ],
        axis=-1,
    )
    return image.astype(dtype)


BROWN_CONRADY = [
    # 5 coefficients, tangential, off-centre principal point, fx ≠ fy
    {"k1": -0.21, "k2": 0.04, "p1": 1.2e-3, "p2": -8e-4, "k3": -0.003},
    # rational (8 coefficients)
    {
        "k1": 0.1,
        "k2": -0.02,
        "p1": -5e-4,
        "p2": 3e-4,
        "k3": 0.001,
        "k4": 0.05,
        "k5": -0.01,
        "k6": 0.002,
    },
    # thin prism (12 coefficients)
    {"k1": -0.15, "k2": 0.02, "p1": 2e-4, "p2": 1e-4, "k3": 0.0, "k4": 0.0, "k5": 0.0, "k6": 0.0}
    | {"s1": 1e-3, "s2": -2e-4, "s3": -5e-4, "s4": 1e-4},
]


def brown_conrady(coefficients: dict[str, float], **orientation: float) -> pf.BrownConrady:
    return pf.BrownConrady(320, 240, 260.0, 255.0, 163.3, 118.9, **coefficients, **orientation)


def opencv_dist(camera: pf.BrownConrady) -> np.ndarray:
    names = ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6", "s1", "s2", "s3", "s4")
    return np.array([getattr(camera, n) for n in names])


# -- OpenCV: the same maps ---------------------------------------------------------------------


@pytest.mark.parametrize("coefficients", BROWN_CONRADY)
@pytest.mark.parametrize("orientation", [{}, {"roll": 0.2, "pitch": -0.15}])
def test_brown_conrady_maps_are_opencvs(coefficients, orientation):
    source = brown_conrady(coefficients, **orientation)
    targets = [
        (pf.undistorted(source), 0.8),
        (pf.upright(pf.undistorted(source, vfov=70 * DEG)), 0.4),
    ]
    for target, seen in targets:
        maps = pf.reproject_maps(source, target)
        size = (target.width, target.height)
        cv_x, cv_y = cv2.initUndistortRectifyMap(
            opencv_k(source),
            opencv_dist(source),
            opencv_r(source, target),
            opencv_k(target),
            size,
            cv2.CV_32FC1,
        )
        valid = maps.valid
        assert valid.mean() > seen
        np.testing.assert_allclose(maps.map_x[valid] - 0.5, cv_x[valid], atol=0.01)
        np.testing.assert_allclose(maps.map_y[valid] - 0.5, cv_y[valid], atol=0.01)
        # measured agreement: float32 rounding (3e-5 px); 0.01 px is the bound
        assert np.abs(maps.map_x[valid] - 0.5 - cv_x[valid]).max() < 1e-3
        # valid exactly where OpenCV's sample lies in the image (no fold in these views)
        margin = 1e-3
        inside = (cv_x > -0.5 + margin) & (cv_x < source.width - 0.5 - margin)
        inside &= (cv_y > -0.5 + margin) & (cv_y < source.height - 0.5 - margin)
        outside = (cv_x < -0.5 - margin) | (cv_x > source.width - 0.5 + margin)
        outside |= (cv_y < -0.5 - margin) | (cv_y > source.height - 0.5 + margin)
        assert valid[inside].all()
        assert not valid[outside].any()
        assert np.isnan(maps.map_x[~valid]).all()
        assert np.isnan(maps.map_y[~valid]).all()


def test_kannala_brandt_maps_are_opencv_fisheyes():
    source = pf.KannalaBrandt(
        320, 240, 120.0, 121.0, 158.7, 121.4, k1=0.03, k2=-0.01, k3=0.002, k4=-5e-4, roll=0.1
    )
    targets = (
        pf.undistorted(source),
        pf.upright(pf.undistorted(source, vfov=110 * DEG, width=400, height=300)),
    )
    dist = np.array([source.k1, source.k2, source.k3, source.k4])
    for target in targets:
        maps = pf.reproject_maps(source, target)
        cv_x, cv_y = cv2.fisheye.initUndistortRectifyMap(
            opencv_k(source),
            dist,
            opencv_r(source, target),
            opencv_k(target),
            (target.width, target.height),
            cv2.CV_32FC1,
        )
        valid = maps.valid
        assert valid.mean() > 0.9
        np.testing.assert_allclose(maps.map_x[valid] - 0.5, cv_x[valid], atol=0.01)
        np.testing.assert_allclose(maps.map_y[valid] - 0.5, cv_y[valid], atol=0.01)
        assert np.abs(maps.map_y[valid] - 0.5 - cv_y[valid]).max() < 1e-3


def test_images_are_cv2_undistorts():
    """The images too: interior pixels within one grey level of cv2's (fixed-point remap)."""
    source = brown_conrady(BROWN_CONRADY[0])
    image = smooth_image(source.height, source.width)
    ours = pf.reproject_maps(source, pf.undistorted(source), fixed_point=True).apply(image)
    theirs = cv2.undistort(image, opencv_k(source), opencv_dist(source))
    interior = ours.valid.copy()
    interior[:2], interior[-2:], interior[:, :2], interior[:, -2:] = False, False, False, False
    cv_x = pf.reproject_maps(source, pf.undistorted(source)).map_x
    interior &= np.isfinite(cv_x) & (cv_x > 2) & (cv_x < source.width - 2)
    diff = np.abs(ours.image.astype(int) - theirs.astype(int))[interior]
    assert interior.mean() > 0.8
    assert diff.max() <= 1

    fish = pf.KannalaBrandt(320, 240, 120.0, 121.0, 158.7, 121.4, k1=0.03, k2=-0.01)
    image = smooth_image(fish.height, fish.width)
    target = pf.undistorted(fish)
    ours = pf.reproject_maps(fish, target, fixed_point=True).apply(image)
    theirs = cv2.fisheye.undistortImage(
        image, opencv_k(fish), np.array([fish.k1, fish.k2, 0.0, 0.0]), Knew=opencv_k(target)
    )
    diff = np.abs(ours.image.astype(int) - theirs.astype(int))[ours.valid]
    assert ours.valid.mean() > 0.99
    assert diff.max() <= 1


def test_pixels_beyond_the_fold_are_invalid_not_garbage():
    """A strong barrel lens seen by a wide pinhole: beyond the fold OpenCV's maps fold back."""
    source = pf.BrownConrady(200, 150, 100.0, 100.0, 100.0, 75.0, k1=-0.3)
    target = pf.undistorted(source, vfov=150 * DEG)
    maps = pf.reproject_maps(source, target)
    xy = centres(target)
    rays, _ = target.unproject(xy)
    radius = np.hypot(rays[..., 0], rays[..., 1]) / rays[..., 2]
    beyond = radius >= source.fold_radius
    assert beyond.any()
    assert not maps.valid[beyond].any()
    assert np.isnan(maps.map_x[beyond]).all()
    # OpenCV maps those pixels back into the image (the wrong ray's pixel)
    cv_x, cv_y = cv2.initUndistortRectifyMap(
        opencv_k(source), opencv_dist(source), None, opencv_k(target), (200, 150), cv2.CV_32FC1
    )
    folded = beyond & (cv_x > 0) & (cv_x < 199) & (cv_y > 0) & (cv_y < 149)
    assert folded.any()
    # every valid sample is a pixel of the target's ray (round trip through the source)
    v = maps.valid
    back, ok = source.unproject(np.stack([maps.map_x[v], maps.map_y[v]], axis=-1).astype(float))
    assert ok.all()
    np.testing.assert_allclose(back, rays[v], atol=1e-5)  # float32 maps: ~1e-6 px / f


# -- independent routes -------------------------------------------------------------------------


@given(
    source=cameras(models=(*pf.testing.strategies.drawable_models(), "warped"), max_size=24),
    target=cameras(models=("pinhole", "kannala_brandt", "unified"), max_size=24),
)
def test_a_target_pixel_and_its_sample_see_one_world_direction(source, target):
    maps = pf.reproject_maps(source, target)
    assert maps.map_x.shape == (target.height, target.width)
    assert maps.panorama_shape == (source.height, source.width)
    assert maps.camera == target
    assert maps.source_camera == source
    xy = centres(target)
    points, ok = pf.reproject_points(xy, target, source)
    inside = ok & (points[..., 0] >= 0) & (points[..., 0] <= source.width)
    inside &= (points[..., 1] >= 0) & (points[..., 1] <= source.height)
    np.testing.assert_array_equal(maps.valid, inside)
    np.testing.assert_allclose(maps.map_x[inside], points[inside, 0], atol=1e-4, rtol=1e-6)
    np.testing.assert_allclose(maps.map_y[inside], points[inside, 1], atol=1e-4, rtol=1e-6)
    # world directions: R_Tᵀ r_T = R_Sᵀ r_S
    r_t, _ = target.unproject(xy[inside])
    r_s, ok_s = source.unproject(points[inside])
    assert ok_s.all()
    world_t = r_t @ camera_from_world(target.roll, target.pitch, 0.0)
    world_s = r_s @ camera_from_world(source.roll, source.pitch, 0.0)
    np.testing.assert_allclose(world_s, world_t, atol=1e-9)


def test_an_equirectangular_source_is_a_panorama():
    pano_camera = pf.Equirectangular.panorama(256, 128)
    view = pf.Pinhole.from_degrees(64, 48, vfov_deg=80, roll_deg=10, pitch_deg=30)
    ours = pf.reproject_maps(pano_camera, view)
    render = pf.render_maps(view, (128, 256))
    assert ours.valid.all()
    np.testing.assert_allclose(ours.map_x, render.map_x, atol=1e-4)
    np.testing.assert_allclose(ours.map_y, render.map_y, atol=1e-4)
    pano = pf.synthetic_panorama(256, 128)
    np.testing.assert_array_equal(ours.apply(pano).image, render.apply(pano).image)


def test_uprighting_a_rendered_view_is_rendering_the_upright_camera():
    pano = pf.synthetic_panorama(512, 256).astype(np.float32)
    tilted = pf.KannalaBrandt.from_degrees(96, 64, vfov_deg=120, roll_deg=15, pitch_deg=20, k1=0.02)
    level = pf.upright(tilted)
    straightened = pf.reproject(pf.render(pano, tilted).image, tilted, level)
    direct = pf.render(pano, level)
    both = straightened.valid & direct.valid
    assert both.mean() > 0.6
    # two interpolations vs one: within a few grey levels on the synthetic scene
    assert np.median(np.abs(straightened.image[both] - direct.image[both])) < 3.0


# -- maps, images, fill ---------------------------------------------------------------------------


def test_same_camera_is_the_identity_on_images():
    camera = pf.DoubleSphere.from_degrees(40, 30, vfov_deg=150, xi=-0.1, alpha=0.6, pitch_deg=5)
    image = smooth_image(30, 40, np.uint16)
    out = pf.reproject(image, camera, camera, interpolation="nearest")
    assert out.valid.any()
    np.testing.assert_array_equal(out.image[out.valid], image[out.valid])
    assert (out.image[~out.valid] == 0).all()


def test_fill_valid_and_dtypes():
    source = pf.KannalaBrandt.from_degrees(60, 40, vfov_deg=100)
    target = pf.undistorted(source, vfov=140 * DEG)
    maps = pf.reproject_maps(source, target)
    assert not maps.valid.all()
    assert maps.valid.any()
    image = smooth_image(40, 60).astype(np.float32)
    out = maps.apply(image)
    assert np.isnan(out.image[~out.valid]).all()
    assert np.isfinite(out.image[out.valid]).all()
    out = maps.apply(image[..., 0].astype(np.float64), fill=-1.0)
    assert out.image.dtype == np.float64
    assert (out.image[~out.valid] == -1.0).all()
    out = maps.apply(smooth_image(40, 60), fill=255)
    assert out.image.dtype == np.uint8
    assert (out.image[~out.valid] == 255).all()
    five = np.dstack([image, image[..., :2]])  # more than four channels
    assert maps.apply(five).image.shape == (40, 60, 5)
    fixed = pf.reproject_maps(source, target, fixed_point=True).apply(image)
    np.testing.assert_array_equal(fixed.valid, out.valid)
    assert np.nanmax(np.abs(fixed.image - maps.apply(image).image)) < 8.0  # 1/32 px on ±100/7 px


def test_undistorted_and_upright():
    fish = pf.KannalaBrandt(640, 480, 300.0, 310.0, 322.0, 238.0, k1=0.01, roll=0.1, pitch=0.2)
    pinhole = pf.undistorted(fish)
    assert (pinhole.fx, pinhole.fy, pinhole.cx, pinhole.cy) == (300.0, 310.0, 322.0, 238.0)
    assert (pinhole.roll, pinhole.pitch) == (fish.roll, fish.pitch)
    half = pf.undistorted(fish, width=320, height=240)
    assert (half.fx, half.cx, half.height) == (150.0, 161.0, 240)
    wide = pf.undistorted(fish, vfov=100 * DEG)
    assert math.isclose(pf.centered_vfov(wide), 100 * DEG, rel_tol=1e-12)
    level = pf.upright(fish)
    assert level == fish.replace(roll=0.0, pitch=0.0)
    warped = pf.Warped(fish, np.diag([1.0, 1.0, 1.0]), 640, 480)
    assert pf.upright(warped).roll == 0.0
    assert pf.upright(warped).base.k1 == 0.01
    assert isinstance(pf.reproject_maps(fish, level), RenderMaps)


@pytest.mark.parametrize("vfov", [0.0, math.pi, -1.0, math.nan])
def test_undistorted_refuses_bad_fields_of_view(vfov):
    with pytest.raises(InvalidInputError, match="vfov"):
        pf.undistorted(pf.Pinhole.from_degrees(10, 10, vfov_deg=50), vfov=vfov)


def test_bad_input():
    camera = pf.Pinhole.from_degrees(20, 10, vfov_deg=50)
    warped = pf.Warped(camera, np.eye(3), 20, 10)
    with pytest.raises(InvalidTypeError, match="source_camera"):
        pf.reproject_maps("pinhole", camera)  # type: ignore[arg-type]
    with pytest.raises(InvalidTypeError, match="target_camera"):
        pf.reproject(np.zeros((10, 20)), camera, None)  # type: ignore[arg-type]
    with pytest.raises(InvalidTypeError, match="fixed_point"):
        pf.reproject_maps(camera, camera, fixed_point=1)  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match=r"image must have shape \(10, 20\)"):
        pf.reproject(np.zeros((20, 10)), camera, camera)
    with pytest.raises(InvalidTypeError, match="image must be uint8, uint16, float32 or float64"):
        pf.reproject(np.zeros((10, 20), dtype=np.int32), camera, camera)
    with pytest.raises(InvalidTypeError, match="image must be a numpy array"):
        pf.reproject([[0.0] * 20] * 10, camera, camera)  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="interpolation"):
        pf.reproject(np.zeros((10, 20)), camera, camera, interpolation="area")  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="fill"):
        pf.reproject(np.zeros((10, 20), np.uint8), camera, camera, fill=300)
    with pytest.raises(InvalidInputError, match=r"no focal lengths.*vfov"):
        pf.undistorted(warped)
    with pytest.raises(InvalidInputError, match="width"):
        pf.undistorted(camera, width=0)
    with pytest.raises(InvalidInputError, match="xy"):
        pf.reproject_points(np.zeros((3, 3)), camera, camera)
    big = pf.Pinhole.from_degrees(32766, 10, vfov_deg=50)  # pfields.limits.MAX_SIZE
    with pytest.raises(InvalidInputError, match="OpenCV remap"):
        pf.reproject_maps(big, camera)
