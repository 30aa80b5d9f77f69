"""pfields.interop.geocalib with distortion, against a transcription of GeoCalib's formulas.

GeoCalib's ``camera.py`` (``cvg/GeoCalib``): a camera vector ``[w, h, fx, fy, cx, cy, k1,
k2]`` with integer pixel centres; ``world2image`` = ``denormalize(distort(p/z))`` and
``image2world`` = ``undistort(normalize(xy))``, with

- ``simple_radial``: distort ``p (1 + k1 r²)``, undistort ``p (1 − k1 r²)`` (a series);
- ``radial``: distort ``p (1 + k1 r² + k2 r⁴)``, undistort ``p (1 − k1 r² + (3k1² − k2) r⁴)``;
- ``simple_divisional``: distort ``p (1 − √(1 − 4k1 r²)) / (2k1 r²)``, undistort
  ``p / (1 + k1 r²)`` (both exact).

Projections must equal GeoCalib's to 1e-9 px, the divisional rays its rays to 1e-12, and the
radial rays (pfields inverts exactly) must be distorted back to their pixels to 1e-9 px.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import pfields as pf
from pfields.interop import geocalib

W, H = 640, 480
VECTORS = {
    "simple_radial": [W, H, 420.0, 425.0, 319.0, 241.5, -0.15, 0.0],
    "radial": [W, H, 420.0, 425.0, 319.0, 241.5, -0.15, 0.03],
    "simple_divisional": [W, H, 420.0, 425.0, 319.0, 241.5, -0.3, 0.0],
}


def _distort(model, k1, k2, p):
    r2 = (p * p).sum(-1, keepdims=True)
    if model == "simple_radial":
        return p * (1 + k1 * r2)
    if model == "radial":
        return p * (1 + k1 * r2 + k2 * r2 * r2)
    return p * (1 - np.sqrt(1 - 4 * k1 * r2)) / (2 * k1 * r2)


def _world2image(v, model, p3d):
    p = _distort(model, v[6], v[7], p3d[:, :2] / p3d[:, 2:])
    return p * [v[2], v[3]] + [v[4], v[5]]


def _rays(n, top, seed=0):
    rng = np.random.default_rng(seed)
    theta = rng.uniform(1e-3, top, n)
    phi = rng.uniform(0, 2 * math.pi, n)
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], -1)


@pytest.mark.parametrize("model", list(VECTORS))
def test_projection_equals_geocalibs(model):
    v = VECTORS[model]
    cam = geocalib.camera_from_vector(v, model=model)
    assert type(cam) is (pf.Division if model == "simple_divisional" else pf.BrownConrady)
    rays = _rays(1000, min(cam.max_angle * 0.95, 1.2))
    xy, valid = cam.project(rays)
    assert valid.all()
    theirs = _world2image(v, model, rays) + geocalib.GEOCALIB_OFFSET
    np.testing.assert_allclose(xy, theirs, rtol=0, atol=1e-9)


@pytest.mark.parametrize("model", list(VECTORS))
def test_unprojection_inverts_geocalibs_projection(model):
    v = VECTORS[model]
    cam = geocalib.camera_from_vector(v, model=model)
    xy = np.random.default_rng(1).uniform([0, 0], [W, H], (1000, 2))
    rays, valid = cam.unproject(xy)
    assert valid.mean() > 0.9
    np.testing.assert_allclose(
        _world2image(v, model, rays[valid]) + geocalib.GEOCALIB_OFFSET, xy[valid], atol=1e-9
    )
    if model == "simple_divisional":  # GeoCalib's undistortion is exact here: the same rays
        p = (xy - geocalib.GEOCALIB_OFFSET - [v[4], v[5]]) / [v[2], v[3]]
        theirs = p / (1 + v[6] * (p * p).sum(-1, keepdims=True))
        np.testing.assert_allclose(rays[:, :2] / rays[:, 2:], theirs, rtol=0, atol=1e-12)


_REAL = {"allow_nan": False, "allow_infinity": False}


@given(
    st.sampled_from(sorted(geocalib.GEOCALIB_MODELS)),
    st.integers(2, 4000),
    st.integers(2, 4000),
    st.floats(20, 4000),
    st.floats(0.8, 1.25),
    st.floats(-100, 4000),
    st.floats(-100, 4000),
    st.floats(1e-4, 0.5).flatmap(lambda k: st.sampled_from([k, -k])),
    st.floats(1e-4, 0.2).flatmap(lambda k: st.sampled_from([k, -k])),
    st.floats(-3, 3),
    st.floats(-1.5, 1.5),
)
def test_vector_round_trip_every_model(model, w, h, fx, aspect, cx, cy, k1, k2, roll, pitch):
    uses = geocalib.GEOCALIB_MODELS[model]
    k = [k1 if "k1" in uses else 0.0, k2 if "k2" in uses else 0.0]
    vector = np.array([w, h, fx, fx * aspect, cx, cy, *k])
    cam = geocalib.camera_from_vector(vector, model=model, roll=roll, pitch=pitch)
    assert (cam.roll, cam.pitch) == (roll, pitch)
    assert geocalib.model_from_camera(cam) == model
    back = geocalib.vector_from_camera(cam)
    np.testing.assert_array_equal(back[[0, 1, 2, 3, 6, 7]], vector[[0, 1, 2, 3, 6, 7]])
    np.testing.assert_allclose(back[4:6], vector[4:6], rtol=0, atol=1e-12)


def test_short_vectors_are_padded_as_geocalib_pads_them():
    seven = geocalib.camera_from_vector([W, H, 400, 400, 320, 240, -0.1], model="simple_radial")
    assert seven == geocalib.camera_from_vector(
        [W, H, 400, 400, 320, 240, -0.1, 0], model="simple_radial"
    )
    six = geocalib.camera_from_vector([W, H, 400, 400, 320, 240], model="radial")
    assert (six.k1, six.k2) == (0.0, 0.0)
    assert geocalib.model_from_camera(six) == "simple_radial"  # k2 = 0: the simpler name


def test_bad_input_names_the_argument():
    v = VECTORS["radial"]
    with pytest.raises(pf.InvalidInputError, match="model must be one of GeoCalib's"):
        geocalib.camera_from_vector(v, model="fisheye")
    with pytest.raises(pf.InvalidInputError, match="simple_radial does not use k2"):
        geocalib.camera_from_vector(v, model="simple_radial")
    with pytest.raises(pf.InvalidInputError, match="simple_divisional does not use k2"):
        geocalib.camera_from_vector(v, model="simple_divisional")
    with pytest.raises(pf.InvalidInputError, match="vector must be finite"):
        geocalib.camera_from_vector([W, H, 400, 400, 320, math.nan])
    with pytest.raises(pf.InvalidInputError, match=r"p1 = 0\.001"):
        geocalib.model_from_camera(pf.BrownConrady(W, H, 400.0, 400.0, 320.0, 240.0, p1=1e-3))
    with pytest.raises(pf.InvalidInputError, match="k3"):
        geocalib.vector_from_camera(pf.BrownConrady(W, H, 400.0, 400.0, 320.0, 240.0, k3=1e-3))
    with pytest.raises(pf.InvalidTypeError, match="no model of a FieldOfView"):
        geocalib.vector_from_camera(pf.FieldOfView(W, H, 300.0, 300.0, 320.0, 240.0, omega=0.5))
    with pytest.raises(pf.InvalidTypeError, match="camera must be a pfields camera"):
        geocalib.model_from_camera(v)
