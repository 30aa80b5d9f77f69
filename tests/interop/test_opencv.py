"""pfields.interop.opencv with distortion: against cv2 itself, round trips, bad input.

Every camera is built *through* ``camera_from_opencv`` from the same ``K`` and ``dist`` that
are passed to OpenCV: projections equal ``cv2.projectPoints`` / ``cv2.fisheye.projectPoints``
(0.5 px apart: OpenCV's pixel centres are integers) to 1e-9 px, rays equal the converged
``cv2.undistortPoints`` / ``cv2.fisheye.undistortPoints`` to 1e-9 (normalised coordinates)
inside the model's valid domain; beyond the fold pfields says invalid where OpenCV returns a
point that does not project back.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import pfields as pf
from pfields.conventions import OPENCV_OFFSET
from pfields.interop import opencv
from pfields.interop.opencv import camera_from_opencv, opencv_from_camera
from pfields.testing import assert_cameras_close, cameras

W, H = 640, 480
K = np.array([[400.0, 0, 321.5], [0, 410.0, 235.5], [0, 0, 1]])
TWELVE = [-0.21, 0.04, 1e-3, -2e-3, -3e-3, 0.05, 0.01, 2e-3, 1e-3, -2e-4, -1e-3, 3e-4]
D = [0.05, -0.012, 2e-3, -4e-4]
CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 1000, 1e-14)


def _rays(n, top, seed=0):
    rng = np.random.default_rng(seed)
    theta = rng.uniform(0, top, n)
    phi = rng.uniform(0, 2 * math.pi, n)
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], -1)


@pytest.mark.parametrize("count", [4, 5, 8, 12, 14])
def test_projection_equals_cv2_project_points(count):
    dist = np.array([*TWELVE, 0.0, 0.0][:count])
    cam = camera_from_opencv(K, dist.reshape(1, -1), W, H)  # OpenCV's (1, n) shape
    assert type(cam) is pf.BrownConrady
    assert (cam.cx, cam.cy) == (K[0, 2] + 0.5, K[1, 2] + 0.5)
    rays = _rays(500, min(cam.max_angle * 0.95, 1.2))
    xy, valid = cam.project(rays)
    assert valid.all()
    ref, _ = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), K, dist)
    np.testing.assert_allclose(xy, ref[:, 0] + OPENCV_OFFSET, rtol=0, atol=1e-9)


def test_a_pinhole_projects_as_cv2_without_distortion():
    cam = camera_from_opencv(K, None, W, H)
    assert type(cam) is pf.Pinhole
    k, dist, fisheye = opencv_from_camera(cam)
    assert dist.shape == (0,)
    assert not fisheye
    rays = _rays(200, 1.0)
    ref, _ = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), k, dist)
    np.testing.assert_allclose(cam.project(rays)[0], ref[:, 0] + OPENCV_OFFSET, atol=1e-9)


def test_fisheye_projection_equals_cv2_fisheye():
    cam = camera_from_opencv(K, D, W, H, fisheye=True)
    assert type(cam) is pf.KannalaBrandt
    rays = _rays(500, math.radians(88))  # cv2.fisheye takes θ = atan(r): rays in front only
    xy, valid = cam.project(rays)
    assert valid.all()
    ref, _ = cv2.fisheye.projectPoints(rays[:, None], np.zeros(3), np.zeros(3), K, np.array(D))
    np.testing.assert_allclose(xy, ref[:, 0] + OPENCV_OFFSET, rtol=0, atol=1e-9)


def test_unprojection_equals_converged_cv2_undistort_points():
    cam = camera_from_opencv(K, TWELVE, W, H)
    xy = np.random.default_rng(2).uniform([0, 0], [W, H], (500, 2))
    rays, valid = cam.unproject(xy)
    assert valid.mean() > 0.8  # the corners lie beyond this lens's fold
    ref = cv2.undistortPoints((xy - OPENCV_OFFSET)[:, None], K, np.array(TWELVE), criteria=CRITERIA)
    ray = rays[valid]
    np.testing.assert_allclose(ray[:, :2] / ray[:, 2:], ref[valid, 0], rtol=0, atol=1e-9)
    # where pfields says invalid, OpenCV's point does not project back to the pixel
    lifted = np.c_[ref[~valid, 0], np.ones((~valid).sum())]
    back, _ = cv2.projectPoints(lifted, np.zeros(3), np.zeros(3), K, np.array(TWELVE))
    assert (np.abs(back[:, 0] + OPENCV_OFFSET - xy[~valid]).max(axis=1) > 1.0).all()


def test_fisheye_unprojection_equals_cv2_fisheye_undistort_points():
    cam = camera_from_opencv(K, D, W, H, fisheye=True)
    xy = np.random.default_rng(3).uniform([0, 0], [W, H], (500, 2))
    rays, valid = cam.unproject(xy)
    assert valid.all()
    ref = cv2.fisheye.undistortPoints(
        (xy - OPENCV_OFFSET)[:, None], K, np.array(D), criteria=CRITERIA
    )
    np.testing.assert_allclose(rays[:, :2] / rays[:, 2:], ref[:, 0], rtol=0, atol=1e-9)


def test_beyond_the_fold_pfields_says_invalid_where_opencv_returns_a_wrong_point():
    # k1 = -0.4 folds at r = 1/√1.2 (distorted radius 0.609): pixels past it see no ray.
    cam = camera_from_opencv(K, [-0.4, 0, 0, 0], W, H)
    fold_px = 400.0 / math.sqrt(1.2) * (1 - 0.4 / 1.2)
    xy = np.array(
        [
            [cam.cx + 0.5 * fold_px, cam.cy],
            [cam.cx + 0.75 * fold_px, cam.cy],
            [cam.cx + 1.05 * fold_px, cam.cy],
            [cam.cx, cam.cy - 1.05 * fold_px * 1.025],
        ]
    )
    rays, valid = cam.unproject(xy)
    assert valid.tolist() == [True, True, False, False]
    assert np.isnan(rays[2:]).all()
    dist = np.array([-0.4, 0, 0, 0.0])
    ref = cv2.undistortPoints((xy - OPENCV_OFFSET)[:, None], K, dist, criteria=CRITERIA)[:, 0]
    back, _ = cv2.projectPoints(np.c_[ref, np.ones(4)], np.zeros(3), np.zeros(3), K, dist)
    miss = np.abs(back[:, 0] + OPENCV_OFFSET - xy).max(axis=1)
    assert (miss[:2] < 1e-9).all()
    assert (miss[2:] > 1.0).all()  # OpenCV's answer beyond the fold is not the pixel's ray


# -- round trips -------------------------------------------------------------------------

_LENS = cameras(models=("pinhole", "brown_conrady", "kannala_brandt"), max_size=64)


@given(_LENS)
def test_camera_round_trip(cam):
    k, dist, fisheye = opencv_from_camera(cam)
    assert fisheye == isinstance(cam, pf.KannalaBrandt)
    assert dist.size in ((0,) if isinstance(cam, pf.Pinhole) else (4, 5, 8, 12))
    back = camera_from_opencv(
        k, dist, cam.width, cam.height, fisheye=fisheye, roll=cam.roll, pitch=cam.pitch
    )
    assert type(back) is type(cam)
    assert_cameras_close(back, cam, rtol=1e-15, pixel_atol=1e-12, angle_atol=0)


@given(
    st.sampled_from([4, 5, 8, 12]),
    st.lists(
        st.floats(1e-6, 0.05).flatmap(lambda v: st.sampled_from([v, -v])), min_size=12, max_size=12
    ),
)
def test_dist_round_trip_keeps_the_length(count, coefficients):
    dist = np.array(coefficients[:count])
    k, back, fisheye = opencv_from_camera(camera_from_opencv(K, dist, W, H))
    assert not fisheye
    np.testing.assert_array_equal(back, dist)
    np.testing.assert_allclose(k, K, rtol=0, atol=1e-13)


def test_trailing_zeros_give_the_shortest_dist():
    cam = camera_from_opencv(K, [0.1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0], W, H)
    assert opencv_from_camera(cam)[1].tolist() == [0.1, 0, 0, 0]
    cam = camera_from_opencv(K, [0.1, 0, 0, 0, 0, 0, 0.2, 0], W, H)
    assert opencv_from_camera(cam)[1].size == 8
    cam = camera_from_opencv(K, [0.0] * 11 + [1e-4], W, H)
    assert opencv_from_camera(cam)[1].size == 12


# -- bad input ---------------------------------------------------------------------------


def test_bad_input_names_the_argument():
    with pytest.raises(pf.InvalidInputError, match="dist must have 4, 5, 8, 12 or 14"):
        camera_from_opencv(K, [0.1] * 6, W, H)
    with pytest.raises(pf.InvalidInputError, match="dist of a fisheye"):
        camera_from_opencv(K, [0.1] * 5, W, H, fisheye=True)
    with pytest.raises(pf.InvalidInputError, match="dist must be finite"):
        camera_from_opencv(K, [math.inf, 0, 0, 0], W, H)
    with pytest.raises(pf.InvalidInputError, match="tilted-sensor"):
        camera_from_opencv(K, [0.0] * 12 + [1e-3, 0.0], W, H)
    with pytest.raises(pf.InvalidInputError, match="K has skew"):
        camera_from_opencv([[400, 1, 320], [0, 400, 240], [0, 0, 1]], [0.0] * 4, W, H)
    with pytest.raises(pf.InvalidInputError, match="K must have shape"):
        camera_from_opencv(np.eye(4), None, W, H)
    with pytest.raises(pf.InvalidInputError, match="width"):
        camera_from_opencv(K, None, 0, H)
    with pytest.raises(pf.InvalidTypeError, match="no model of a FieldOfView"):
        opencv_from_camera(pf.FieldOfView(W, H, 300.0, 300.0, 320.0, 240.0, omega=0.5))
    with pytest.raises(pf.InvalidTypeError, match="camera must be a pfields camera"):
        opencv_from_camera(K)


def test_no_dist_is_no_distortion():
    assert camera_from_opencv(K, None, W, H, fisheye=True) == pf.KannalaBrandt(
        W, H, 400.0, 410.0, 322.0, 236.0
    )
    assert camera_from_opencv(K, np.zeros((1, 0)), W, H) == opencv.camera_from_matrix(K, W, H)
