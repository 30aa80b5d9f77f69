"""The lens models against COLMAP's own (``pycolmap``, the ``reference`` extra).

COLMAP's pixel convention is pfields' (first pixel centre at 0.5), so ``cx, cy`` are the
same. Projections agree to 1e-9 px; pfields' rays project through COLMAP's
``img_from_cam`` back to their pixels to 1e-9 px, and equal COLMAP's
``cam_ray_from_img`` to 1e-10 rad wherever COLMAP's iterative inverse has converged (its
Newton stops at a step of 1e-5, so its own rays reproject only to ~1e-10 of the focal
near folds). COLMAP images rays in front of the camera only (``z > 0``); so do these
comparisons. Its FOV model uses second-order series within ``r < 0.01`` of the centre
and for ``ω < 0.01`` (errors ~1e-8): those points are left out.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import pfields as pf

pycolmap = pytest.importorskip("pycolmap")

W, H = 640, 480
F, FY, CX, CY = 300.0, 304.0, 322.0, 236.5
KB = (0.05, -0.012, 2e-3, -4e-4)
CASES = {
    "SIMPLE_RADIAL": (pf.BrownConrady(W, H, F, F, CX, CY, k1=-0.2), [F, CX, CY, -0.2]),
    "RADIAL": (pf.BrownConrady(W, H, F, F, CX, CY, k1=-0.2, k2=0.05), [F, CX, CY, -0.2, 0.05]),
    "OPENCV": (
        pf.BrownConrady(W, H, F, FY, CX, CY, k1=-0.2, k2=0.05, p1=1e-3, p2=-2e-3),
        [F, FY, CX, CY, -0.2, 0.05, 1e-3, -2e-3],
    ),
    "FULL_OPENCV": (
        pf.BrownConrady(
            W,
            H,
            F,
            FY,
            CX,
            CY,
            k1=-0.2,
            k2=0.05,
            p1=1e-3,
            p2=-2e-3,
            k3=0.01,
            k4=0.05,
            k5=0.01,
            k6=-2e-3,
        ),
        [F, FY, CX, CY, -0.2, 0.05, 1e-3, -2e-3, 0.01, 0.05, 0.01, -2e-3],
    ),
    "OPENCV_FISHEYE": (pf.KannalaBrandt(W, H, F, FY, CX, CY, *KB), [F, FY, CX, CY, *KB]),
    "SIMPLE_RADIAL_FISHEYE": (pf.KannalaBrandt(W, H, F, F, CX, CY, 0.05), [F, CX, CY, 0.05]),
    "RADIAL_FISHEYE": (
        pf.KannalaBrandt(W, H, F, F, CX, CY, 0.05, -0.012),
        [F, CX, CY, 0.05, -0.012],
    ),
    "SIMPLE_FISHEYE": (pf.KannalaBrandt(W, H, F, F, CX, CY), [F, CX, CY]),
    "FISHEYE": (pf.KannalaBrandt(W, H, F, FY, CX, CY), [F, FY, CX, CY]),
    "THIN_PRISM_FISHEYE": (
        pf.ThinPrismFisheye(
            W, H, F, FY, CX, CY, *KB, p1=1e-3, p2=-2e-3, s1=1e-3, s3=-7e-4
        ),  # COLMAP: k1, k2, p1, p2, k3, k4, sx1, sy1
        [F, FY, CX, CY, KB[0], KB[1], 1e-3, -2e-3, KB[2], KB[3], 1e-3, -7e-4],
    ),
    "RAD_TAN_THIN_PRISM_FISHEYE": (
        pf.RadTanThinPrismFisheye(
            W,
            H,
            F,
            FY,
            CX,
            CY,
            *KB,
            k5=1e-4,
            k6=-2e-5,
            p1=1e-3,
            p2=-2e-3,
            s1=1e-3,
            s2=2e-4,
            s3=-7e-4,
            s4=3e-4,
        ),  # COLMAP: k0…k5, p0 (our p2), p1, s0…s3
        [F, FY, CX, CY, *KB, 1e-4, -2e-5, -2e-3, 1e-3, 1e-3, 2e-4, -7e-4, 3e-4],
    ),
    "FOV": (pf.FieldOfView(W, H, F, FY, CX, CY, omega=0.9), [F, FY, CX, CY, 0.9]),
    "SIMPLE_DIVISION": (pf.Division(W, H, F, F, CX, CY, k1=-0.2), [F, CX, CY, -0.2]),
    "DIVISION": (pf.Division(W, H, F, FY, CX, CY, k1=0.1), [F, FY, CX, CY, 0.1]),
    "EUCM": (
        pf.EnhancedUnified(W, H, F, FY, CX, CY, alpha=0.6, beta=1.1),
        [F, FY, CX, CY, 0.6, 1.1],
    ),
}


def colmap_camera(name):
    return pycolmap.Camera(model=name, width=W, height=H, params=CASES[name][1])


def rays_in_front(cam, n=3000, seed=0):
    rng = np.random.default_rng(seed)
    top = min(cam.max_angle, math.radians(89))
    theta = rng.uniform(0, top, n)
    phi = rng.uniform(0, 2 * math.pi, n)
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], -1)


def away_from_colmap_series(name, cam, xy):
    if name != "FOV":
        return np.ones(len(xy), dtype=bool)
    return np.hypot((xy[:, 0] - cam.cx) / cam.fx, (xy[:, 1] - cam.cy) / cam.fy) > 0.011


@pytest.mark.parametrize("name", list(CASES))
def test_projection_equals_colmap(name):
    cam, _ = CASES[name]
    rays = rays_in_front(cam)
    xy, valid = cam.project(rays)
    near = valid & (np.abs(xy - [W / 2, H / 2]).max(axis=1) < 2 * W)
    near &= away_from_colmap_series(name, cam, np.nan_to_num(xy))
    assert near.mean() > 0.3
    ref = colmap_camera(name).img_from_cam(rays[near])
    np.testing.assert_allclose(xy[near], ref, atol=1e-9)


@pytest.mark.parametrize("name", list(CASES))
def test_unprojection_equals_colmap(name):
    cam, _ = CASES[name]
    colmap = colmap_camera(name)
    xy = np.random.default_rng(1).uniform([0, 0], [W, H], (3000, 2))
    xy = xy[away_from_colmap_series(name, cam, xy)]
    rays, valid = cam.unproject(xy)
    front = valid & (rays[:, 2] > 1e-3)
    assert front.mean() > 0.3
    np.testing.assert_allclose(colmap.img_from_cam(rays[front]), xy[front], atol=1e-9)
    ref = colmap.cam_ray_from_img(xy[front])
    converged = np.abs(colmap.img_from_cam(ref) - xy[front]).max(axis=1) < 1e-9
    assert converged.mean() > 0.5
    angle = np.arctan2(
        np.linalg.norm(np.cross(rays[front], ref), axis=1), (rays[front] * ref).sum(axis=1)
    )
    assert angle[converged].max() < 1e-10
