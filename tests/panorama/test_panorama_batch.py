"""Rendering and reprojection with batches of cameras: B views, each the scalar path's."""

from __future__ import annotations

import numpy as np
import pytest

import pfields as pf
from pfields.errors import InvalidInputError, InvalidTypeError

W, H = 40, 30


def pinholes(n: int = 3) -> list[pf.Camera]:
    return [
        pf.Pinhole.from_degrees(W, H, vfov_deg=45 + 10 * i, roll_deg=4 * i, pitch_deg=-20 + 15 * i)
        for i in range(n)
    ]


def fisheyes(n: int = 3) -> list[pf.Camera]:
    # Wide unified cameras: their fold leaves invalid pixels in the corners.
    return [
        pf.UnifiedSpherical.from_degrees(
            W, H, vfov_deg=160 + 4 * i, xi=2.0 + 0.3 * i, roll_deg=-6 * i, pitch_deg=5 * i
        )
        for i in range(n)
    ]


@pytest.fixture(scope="module")
def pano() -> np.ndarray:
    return pf.synthetic_panorama(256, 128)


def likes() -> list[object]:
    """``like`` of ``pf.stack``: NumPy, and torch float64 and float32 when installed."""
    out: list[object] = [pytest.param(None, id="numpy")]
    try:
        import torch
    except ImportError:  # pragma: no cover - torch is optional
        return out
    return [
        *out,
        pytest.param(torch.empty(0, dtype=torch.float64), id="torch64"),
        pytest.param(torch.empty(0, dtype=torch.float32), id="torch32"),
    ]


def same_view(a: pf.View, b: pf.View) -> None:
    np.testing.assert_array_equal(a.valid, b.valid)
    np.testing.assert_array_equal(a.image, b.image)  # NaN fill compares equal


@pytest.mark.parametrize("make", [pinholes, fisheyes])
@pytest.mark.parametrize("like", likes())
def test_render_of_a_batch_is_the_view_of_each_camera(pano, make, like):
    cams = make()
    if like is not None and "float32" in str(like.dtype):
        cams = list(pf.stack(cams, like=like))  # the float32 values are the cameras
    batch = pf.stack(cams, like=like)
    views = pf.render(pano, batch, yaw=0.7, interpolation="cubic")
    assert views.image.shape == (3, H, W, 3)
    assert views.valid.shape == (3, H, W)
    for i, cam in enumerate(cams):
        same_view(
            pf.View(views.image[i], views.valid[i]),
            pf.render(pano, cam, yaw=0.7, interpolation="cubic"),
        )
    if make is fisheyes:
        assert not views.valid.all()
    maps = pf.render_maps(batch, pano.shape[:2], yaw=0.7, fixed_point=True)
    assert maps.camera is batch
    assert len(maps.items) == 3
    assert maps.map_x.shape == (3, H, W)
    for i, cam in enumerate(cams):
        one = pf.render_maps(cam, pano.shape[:2], yaw=0.7, fixed_point=True)
        np.testing.assert_array_equal(maps.map_x[i], one.map_x)
        np.testing.assert_array_equal(maps.map_y[i], one.map_y)
        assert maps.items[i].camera == cam
    float_pano = pano.astype(np.float32) / 255
    same = maps.apply(float_pano)
    assert np.isnan(same.image[~same.valid]).all()
    for i, item in enumerate(maps.items):
        same_view(pf.View(same.image[i], same.valid[i]), item.apply(float_pano))


def test_a_camera_of_tensors_renders_as_its_values(pano):
    torch = pytest.importorskip("torch")
    cam = pinholes()[1]
    tensors = cam.replace(fx=torch.tensor(cam.fx, dtype=torch.float64, requires_grad=True))
    assert tensors.batch_shape == ()
    same_view(pf.render(pano, tensors), pf.render(pano, cam))
    maps = pf.render_maps(tensors, pano.shape[:2])
    assert maps.items == ()
    assert maps.camera == cam


@pytest.mark.parametrize(
    ("sources", "targets"), [("batch", "batch"), ("batch", "one"), ("one", "batch")]
)
def test_reproject_of_batches_is_each_pairs(pano, sources, targets):
    src = fisheyes()
    tgt = [
        pf.undistorted(c, vfov=np.radians(80 + 5 * i), width=32, height=24)
        for i, c in enumerate(src)
    ]
    tgt = [t.replace(roll=0.1 * i) for i, t in enumerate(tgt)]
    images = np.stack([pf.render(pano, c).image for c in src])
    source = pf.stack(src) if sources == "batch" else src[0]
    target = pf.stack(tgt) if targets == "batch" else tgt[0]
    image = images if sources == "batch" else images[0]
    out = pf.reproject(image, source, target, interpolation="nearest", fill=7)
    assert out.image.shape == (3, 24, 32, 3)
    for i in range(3):
        s = src[i] if sources == "batch" else src[0]
        t = tgt[i] if targets == "batch" else tgt[0]
        one = pf.reproject(
            images[i] if sources == "batch" else images[0], s, t, interpolation="nearest", fill=7
        )
        same_view(pf.View(out.image[i], out.valid[i]), one)
    maps = pf.reproject_maps(source, target)
    assert maps.source_camera is source
    assert maps.camera is target
    assert maps.valid.shape == (3, 24, 32)


def test_reprojection_of_batches_refuses_what_does_not_pair(pano):
    src = pf.stack(fisheyes())
    with pytest.raises(InvalidInputError, match="batches of one size"):
        pf.reproject_maps(src, pf.stack(pinholes(2)))
    maps = pf.reproject_maps(src, pf.upright(src))
    image = pf.render(pano, fisheyes()[0]).image
    with pytest.raises(InvalidInputError, match=r"one image per source camera, shape \(3, 30, 40"):
        maps.apply(image)
    with pytest.raises(InvalidTypeError, match="numpy array"):
        maps.apply([image] * 3)
    with pytest.raises(InvalidInputError, match="must have shape"):
        maps.apply(np.zeros((3, 20, 40, 3), np.uint8))


def test_upright_and_undistorted_of_a_batch_are_each_cameras():
    src = fisheyes()
    batch = pf.stack(src)
    assert list(pf.upright(batch)) == [pf.upright(c) for c in src]
    assert list(pf.undistorted(batch)) == [pf.undistorted(c) for c in src]


def test_reproject_points_of_batches_is_each_pairs():
    src = fisheyes()
    tgt = [pf.upright(c).replace(roll=0.05 * i) for i, c in enumerate(src)]
    rng = np.random.default_rng(0)
    xy = rng.uniform(-5, [W + 5, H + 5], size=(3, 8, 2))
    for source, target in ((pf.stack(src), pf.stack(tgt)), (pf.stack(src), tgt[0])):
        out, valid = pf.reproject_points(xy, source, target)
        assert out.shape == (3, 8, 2)
        assert valid.shape == (3, 8)
        assert not valid.all()  # beyond the fold
        for i in range(3):
            t = target[i] if target.batch_shape else target
            one, ok = pf.reproject_points(xy[i], src[i], t)
            np.testing.assert_array_equal(out[i], one)
            np.testing.assert_array_equal(valid[i], ok)
    shared, _ = pf.reproject_points(xy[:1], src[0], pf.stack(tgt))
    point, _ = pf.reproject_points(xy[0, 0], src[0], pf.stack(tgt))
    for i in range(3):
        np.testing.assert_array_equal(shared[i], pf.reproject_points(xy[0], src[0], tgt[i])[0])
        np.testing.assert_array_equal(point[i], pf.reproject_points(xy[0, 0], src[0], tgt[i])[0])
    with pytest.raises(InvalidInputError, match="first axis"):
        pf.reproject_points(xy[:2], pf.stack(src), tgt[0])


def test_cameras_of_tensors_reproject_as_their_values(pano):
    torch = pytest.importorskip("torch")
    src = fisheyes()[1]
    tensors = src.replace(xi=torch.tensor(src.xi, dtype=torch.float64))
    image = pf.render(pano, src).image
    target = pf.undistorted(src, vfov=np.radians(90))
    same_view(pf.reproject(image, tensors, target), pf.reproject(image, src, target))
    xy = np.array([[3.0, 4.0], [20.0, 15.0]])
    np.testing.assert_array_equal(
        pf.reproject_points(xy, tensors, target)[0], pf.reproject_points(xy, src, target)[0]
    )
