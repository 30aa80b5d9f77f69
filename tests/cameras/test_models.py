import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import pfields as pf
from pfields import testing as pft

finite_rays = st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)).filter(
    lambda v: np.linalg.norm(v) > 1e-3
)


def grid(cam, n=9):
    xs = np.linspace(0, cam.width, n)
    ys = np.linspace(0, cam.height, n)
    return np.stack(np.meshgrid(xs, ys), axis=-1)


def random_warped(data, base):
    h = np.eye(3)
    h[:2, :2] += np.array(
        data.draw(st.lists(st.floats(-0.2, 0.2), min_size=4, max_size=4))
    ).reshape(2, 2)
    h[:2, 2] = data.draw(st.lists(st.floats(-5, 5), min_size=2, max_size=2))
    h[2, :2] = np.array(data.draw(st.lists(st.floats(-1e-3, 1e-3), min_size=2, max_size=2)))
    return pf.Warped(base, h, base.width, base.height)


@given(cam=pft.cameras(), data=st.data())
def test_project_unproject_round_trip_on_valid_pixels(cam, data):
    if data.draw(st.booleans()):
        cam = random_warped(data, cam)
    xy = grid(cam)
    if isinstance(cam, pf.Equirectangular):  # longitude wraps beyond ±π
        lon = (xy[..., 0] - cam.cx) / cam.fx
        xy = xy[np.abs(lon) < math.pi - 1e-9]
    rays, valid = cam.unproject(xy)
    np.testing.assert_allclose(np.linalg.norm(rays[valid], axis=-1), 1.0, atol=1e-14)
    back, valid_back = cam.project(rays)
    ok = valid & valid_back
    assert ok.sum() >= 0.5 * valid.sum()
    np.testing.assert_allclose(back[ok], xy[ok], atol=1e-8 * max(cam.width, cam.height))


@given(cam=pft.cameras(), ray=finite_rays)
def test_unproject_project_round_trip_on_valid_rays(cam, ray):
    s = np.array(ray) / np.linalg.norm(ray)
    xy, valid = cam.project(s)
    if not valid:
        assert np.isnan(xy).all()
        return
    if np.abs(xy).max() > 100 * max(cam.width, cam.height):
        return  # grazing rays: the round trip is ill-conditioned far outside the image
    back, valid_back = cam.unproject(xy)
    if isinstance(cam, pf.UnifiedSpherical) and cam.xi > 1:
        # Rays exactly on the fold map to the disc's boundary.
        valid_back = valid_back or abs(s[2] + 1 / cam.xi) < 1e-9
    assert valid_back
    np.testing.assert_allclose(back, s, atol=1e-9)


@given(cam=pft.cameras(models=("pinhole",)))
def test_unified_with_xi_zero_equals_pinhole(cam):
    uni = pf.UnifiedSpherical(
        cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy, 0.0, roll=cam.roll, pitch=cam.pitch
    )
    xy = grid(cam)
    np.testing.assert_allclose(uni.unproject(xy)[0], cam.unproject(xy)[0], atol=1e-15)
    pft.assert_fields_close(
        pf.perspective_field(uni), pf.perspective_field(cam), up_atol=1e-12, latitude_atol=1e-14
    )


def test_rays_behind_the_camera():
    pin = pf.Pinhole(10, 10, 5.0, 5.0, 5.0, 5.0)
    xy, valid = pin.project(np.array([[0.1, 0.0, -1.0], [0.0, 0.0, 0.0]]))
    assert not valid.any()
    assert np.isnan(xy).all()
    # A fisheye with xi = 1 sees almost everything, behind included, except straight back.
    fish = pf.UnifiedSpherical(10, 10, 5.0, 5.0, 5.0, 5.0, 1.0)
    xy, valid = fish.project(np.array([[0.5, 0.0, -0.8], [0.0, 0.0, -1.0]]))
    assert valid.tolist() == [True, False]
    assert xy[0, 0] > 5  # +x lands right of centre even behind the camera
    # xi < 1: the valid cone is sz > -xi.
    fish = pf.UnifiedSpherical(10, 10, 5.0, 5.0, 5.0, 5.0, 0.5)
    ray = np.array([[math.sin(2.0), 0.0, math.cos(2.0)]])  # 114.6° off axis: cos = -0.416 > -0.5
    assert fish.project(ray)[1].all()
    ray = np.array([[math.sin(2.2), 0.0, math.cos(2.2)]])  # cos = -0.589 < -0.5
    assert not fish.project(ray)[1].any()


def test_unified_image_circle_for_xi_above_one():
    xi = 2.0
    cam = pf.UnifiedSpherical(200, 200, 50.0, 50.0, 100.0, 100.0, xi)
    radius = 50.0 / math.sqrt(xi * xi - 1)  # where 1 + (1 - xi²) r² = 0
    rays, valid = cam.unproject(
        np.array([[100 + radius * 0.99, 100.0], [100 + radius * 1.01, 100.0]])
    )
    assert valid.tolist() == [True, False]
    assert np.isnan(rays[1]).all()
    assert rays[0, 2] > -1 / xi  # before the fold


def test_from_fov_and_from_degrees():
    cam = pf.Pinhole.from_degrees(640, 480, vfov_deg=90, roll_deg=10, pitch_deg=-5)
    assert cam.fy == pytest.approx(240.0)
    assert cam.roll == pytest.approx(math.radians(10))
    assert cam.pitch == pytest.approx(math.radians(-5))
    same = pf.Pinhole.from_fov(640, 480, math.pi / 2, roll=math.radians(10), pitch=math.radians(-5))
    assert same == cam


@pytest.mark.parametrize("xi", [0.0, 0.5, 1.0, 1.7])
def test_unified_from_fov_spans_the_vertical_fov(xi):
    vfov = math.radians(100)
    cam = pf.UnifiedSpherical.from_fov(64, 48, vfov, xi=xi)
    rays, valid = cam.unproject(np.array([[32.0, 0.0], [32.0, 48.0]]))
    assert valid.all()
    assert math.acos(float(rays[0] @ rays[1])) == pytest.approx(vfov, abs=1e-12)


def test_equirectangular_panorama_parameters():
    cam = pf.Equirectangular.panorama(2048, 1024)
    assert (cam.fx, cam.fy, cam.cx, cam.cy) == (2048 / (2 * math.pi), 1024 / math.pi, 1024.0, 512.0)
    rays, _ = cam.unproject(np.array([[1024.0, 512.0], [1536.0, 512.0], [1024.0, 0.0]]))
    np.testing.assert_allclose(rays, [[0, 0, 1], [1, 0, 0], [0, -1, 0]], atol=1e-15)


def test_replace_validates_and_warped_forwards_orientation():
    cam = pf.Pinhole.from_degrees(64, 48, vfov_deg=60)
    assert cam.replace(roll=0.2).roll == 0.2
    with pytest.raises(ValueError, match="fx"):
        cam.replace(fx=-1.0)
    warped = pf.Warped(cam, np.eye(3), 64, 48)
    assert warped.replace(pitch=0.3).pitch == 0.3
    assert warped.replace(pitch=0.3).base == cam.replace(pitch=0.3)


@given(cam=pft.cameras(), data=st.data())
def test_camera_dict_round_trip(cam, data):
    if data.draw(st.booleans()):
        cam = random_warped(data, cam)
    assert pf.camera_from_dict(pf.dict_from_camera(cam)) == cam


def test_warped_normalises_sign_and_composes():
    base = pf.Pinhole(64, 48, 50.0, 50.0, 32.0, 24.0, roll=0.2, pitch=0.1)
    h = np.array([[1.1, 0.05, 3.0], [0.02, 0.9, -2.0], [1e-4, -2e-4, 1.0]])
    a = pf.Warped(base, h, 70, 50)
    b = pf.Warped(base, -2 * h, 70, 50)
    xy = grid(base)
    np.testing.assert_allclose(
        a.project(base.unproject(xy)[0])[0], b.project(base.unproject(xy)[0])[0], atol=1e-10
    )
    twice = pf.Warped(a, h, 70, 50)
    once = pf.Warped(base, h @ h, 70, 50)
    np.testing.assert_allclose(twice.unproject(xy)[0], once.unproject(xy)[0], atol=1e-12)


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: pf.Pinhole(0, 10, 1.0, 1.0, 0.0, 0.0), r"width must be a whole .* \[1, 32766\]"),
        (lambda: pf.Pinhole(10, 2.5, 1.0, 1.0, 0.0, 0.0), "height must be a whole number"),
        (lambda: pf.Pinhole(10, 10, -1.0, 1.0, 0.0, 0.0), r"fx must lie in \(0, 1e\+12\] pixels"),
        (lambda: pf.Pinhole(10, 10, 1.0, math.inf, 0.0, 0.0), "fy must be finite"),
        (lambda: pf.Pinhole(10, 10, 1.0, 1.0, math.nan, 0.0), "cx must be finite"),
        (
            lambda: pf.Pinhole(10, 10, 1.0, 1.0, 0.0, 0.0, pitch=30.0),
            "pitch must lie in .* degrees",
        ),
        (lambda: pf.Pinhole(10, 10, 1.0, 1.0, 0.0, 0.0, roll=math.nan), "roll must be finite"),
        (lambda: pf.Pinhole(10, 10, "1", 1.0, 0.0, 0.0), "fx must be a real number"),
        (lambda: pf.Pinhole.from_fov(64, 48, 60.0), r"from_degrees\(vfov_deg=60\)"),
        (lambda: pf.Pinhole.from_fov(64, 48, 0.0), r"vfov must lie in \(0, π\)"),
        (
            lambda: pf.Pinhole.from_degrees(64, 48, vfov_deg=200),
            r"vfov_deg must lie in \(0, 180\) degrees; got 200$",
        ),
        (
            lambda: pf.Pinhole.from_degrees(64, 48, vfov_deg=-5),
            r"vfov_deg must lie in \(0, 180\) degrees; got -5$",
        ),
        (
            lambda: pf.Pinhole.from_degrees(64, 48, vfov_deg=60, roll_deg=400),
            r"roll_deg must lie in \[-360, 360\] degrees; got 400$",
        ),
        (
            lambda: pf.Pinhole.from_degrees(64, 48, vfov_deg=60, pitch_deg=100),
            r"pitch_deg must lie in \[-90, 90\] degrees; got 100$",
        ),
        (lambda: pf.UnifiedSpherical(10, 10, 1, 1, 0, 0, -0.1), r"xi must lie in \[0, 1e\+06\]"),
        (lambda: pf.UnifiedSpherical.from_fov(10, 10, 3.2, xi=0.0), "vfov must lie in"),
        (lambda: pf.Equirectangular.panorama(-2, 1), "width"),
        (lambda: pf.Warped("cam", np.eye(3), 10, 10), "base must be a pfields camera"),
        (
            lambda: pf.Warped(pf.Pinhole(4, 4, 1.0, 1.0, 2.0, 2.0), np.zeros((3, 3)), 4, 4),
            "invertible",
        ),
        (
            lambda: pf.Warped(pf.Pinhole(4, 4, 1.0, 1.0, 2.0, 2.0), np.eye(2), 4, 4),
            r"shape \(3, 3\)",
        ),
        (lambda: pf.camera_from_dict({"model": "kannala"}), "unknown camera model"),
        (lambda: pf.camera_from_dict({"model": "pinhole", "width": 3}), "bad parameters"),
    ],
)
def test_bad_parameters_raise_clear_errors(make, match):
    with pytest.raises((ValueError, TypeError), match=match) as info:
        make()
    assert isinstance(info.value, pf.PFieldsError)


@pytest.mark.parametrize("bad", [np.zeros((5, 2)), np.float64(1.0), np.array(["a", "b", "c"])])
def test_project_rejects_bad_points(bad):
    cam = pf.Pinhole(4, 4, 1.0, 1.0, 2.0, 2.0)
    with pytest.raises(pf.PFieldsError, match="points_3d must"):
        cam.project(bad)


def test_unproject_rejects_bad_points():
    cam = pf.Pinhole(4, 4, 1.0, 1.0, 2.0, 2.0)
    with pytest.raises(ValueError, match=r"xy must have shape \(\.\.\., 2\)"):
        cam.unproject(np.zeros((4, 3)))


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_project_and_unproject_keep_the_float_dtype(dtype):
    cam = pf.UnifiedSpherical(64, 48, 30.0, 30.0, 32.0, 24.0, 0.8)
    rays, _ = cam.unproject(np.array([[1.0, 2.0]], dtype=dtype))
    assert rays.dtype == dtype
    assert cam.project(rays)[0].dtype == dtype
    assert cam.unproject(np.array([[1, 2]]))[0].dtype == np.float64
