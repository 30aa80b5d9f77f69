"""Cameras of every registered model for the backend tests, drawn reproducibly."""

from __future__ import annotations

import numpy as np
import pytest

import pfields as pf
from pfields._backend import to_numpy
from pfields.cameras import MODELS, Warped

#: Image size of the backend tests (small: every model runs several routes).
WIDTH, HEIGHT = 24, 18


def cameras_of(model: str, n: int = 4, seed: int = 0) -> list[pf.Camera]:
    """``n`` cameras of ``model`` (a ``Warped`` batch: homographies of pinholes)."""
    rng = np.random.default_rng(seed)
    if MODELS[model] is Warped:
        bases = pf.sample_cameras(n, rng, width=WIDTH, height=HEIGHT)
        out = []
        for base in bases:
            h = np.eye(3)
            h[:2] += rng.uniform(-0.03, 0.03, (2, 3)) * [[1, 1, WIDTH], [1, 1, HEIGHT]]
            h[2, :2] = rng.uniform(-2e-3, 2e-3, 2)
            out.append(pf.Warped(base, h, WIDTH, HEIGHT))
        return out
    return pf.sample_cameras(
        n,
        rng,
        model=model,
        width=WIDTH,
        height=HEIGHT,
        principal_point_range=(-0.15, 0.15),
        vfov_range=(np.radians(40), np.radians(100)),
    )


@pytest.fixture(params=sorted(MODELS))
def model(request: pytest.FixtureRequest) -> str:
    return str(request.param)


# -- helpers shared by the backend tests (torch-free: the NumPy parts run without it) -----


def angle_between(u, v):
    """Angle (rad) between up vectors of shape (..., 2)."""
    cross = u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]
    dot = (u * v).sum(-1)
    return np.abs(np.arctan2(cross, dot))


def numpy_of(x):
    """A NumPy copy of an array of any library (torch tensors detached, off the device)."""
    return to_numpy(x)


def assert_field_equal(got, want, atol=1e-9):
    valid = numpy_of(got.valid)
    np.testing.assert_array_equal(valid, want.valid)
    up = numpy_of(got.up)
    lat = numpy_of(got.latitude)
    assert np.isnan(up[~valid]).all()
    assert np.isnan(lat[~valid]).all()
    if valid.any():
        assert angle_between(up[valid], want.up[valid]).max() <= atol
        assert np.abs(lat[valid] - want.latitude[valid]).max() <= atol


def loss_numpy(cam, weights, valid):
    f = pf.perspective_field(cam)
    assert f.valid[valid].all(), "a step changed the validity"
    return float(
        (f.up[valid] * weights[0][valid]).sum() + (f.latitude[valid] * weights[1][valid]).sum()
    )
