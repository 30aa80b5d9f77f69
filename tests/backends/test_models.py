"""Every registered model on the generic route: batches equal the NumPy scalar path.

For each model: a torch float64 batch made by ``pfields.stack`` gives fields, projections
and unprojections equal to those of each plain camera (1e-9, the same validity); a NumPy
batch (the generic route on NumPy) equals the fast paths; ``batch[i]`` is the i-th camera;
autograd gradients equal central differences of the float64 NumPy path (1e-5 relative)
and pass ``torch.autograd.gradcheck``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import pfields as pf
from pfields.cameras import IntrinsicCamera, Warped

from .conftest import (
    HEIGHT,
    WIDTH,
    assert_field_equal,
    cameras_of,
    loss_numpy,
    numpy_of,
)

torch = pytest.importorskip("torch")

F64 = torch.empty(0, dtype=torch.float64)


@pytest.mark.parametrize("method", ["closed_form", "finite_difference"])
def test_torch_batch_fields_equal_each_camera(model, method):
    cams = cameras_of(model)
    if method == "closed_form" and not cams[0]._has_differential:
        pytest.skip("no closed form")
    batch = pf.stack(cams, like=F64)
    field = pf.perspective_field(batch, method=method)
    assert isinstance(field.up, torch.Tensor)
    assert tuple(field.up.shape) == (len(cams), HEIGHT, WIDTH, 2)
    for i, cam in enumerate(cams):
        want = pf.perspective_field(cam, method=method)
        assert_field_equal(field[i], want, atol=1e-9 if method == "closed_form" else 1e-8)


def test_numpy_batch_equals_the_fast_paths(model):
    cams = cameras_of(model, seed=1)
    field = pf.perspective_field(pf.stack(cams))
    assert isinstance(field.up, np.ndarray)
    for i, cam in enumerate(cams):
        assert_field_equal(field[i], pf.perspective_field(cam))


def test_projection_and_unprojection_equal_each_camera(model):
    cams = cameras_of(model, seed=2)
    batch = pf.stack(cams, like=F64)
    rng = np.random.default_rng(3)
    xy = rng.uniform(-2, [WIDTH + 2, HEIGHT + 2], (len(cams), 50, 2))
    rays, valid = batch.unproject(torch.as_tensor(xy))
    for i, cam in enumerate(cams):
        want, want_valid = cam.unproject(xy[i])
        np.testing.assert_array_equal(numpy_of(valid[i]), want_valid)
        np.testing.assert_allclose(numpy_of(rays[i])[want_valid], want[want_valid], atol=1e-10)
    s = rng.normal(size=(1, 50, 3))
    s[..., 2] = np.abs(s[..., 2]) + 0.3
    pixels, valid = batch.project(s)
    assert tuple(pixels.shape) == (len(cams), 50, 2)
    for i, cam in enumerate(cams):
        want, want_valid = cam.project(s[0])
        np.testing.assert_array_equal(numpy_of(valid[i]), want_valid)
        np.testing.assert_allclose(numpy_of(pixels[i])[want_valid], want[want_valid], atol=1e-9)


def test_items_are_the_cameras(model):
    cams = cameras_of(model, seed=4)
    for like in (None, F64):
        batch = pf.stack(cams, like=like)
        assert batch.batch_shape == (len(cams),)
        assert len(batch) == len(cams)
        for i, cam in enumerate(cams):
            assert batch[i] == cam
        assert list(batch) == cams


def _parameter_names(cam):
    """fx, cx, roll, pitch and the first own parameter (of a Warped camera's base)."""
    base = cam.base if isinstance(cam, Warped) else cam
    names = ["fx", "cx", "roll", "pitch"] if isinstance(base, IntrinsicCamera) else []
    names += [p.name for p in type(base).parameters[:1]]
    return names


def _with(cam, name, value):
    if isinstance(cam, Warped):
        return dataclasses.replace(cam, base=dataclasses.replace(cam.base, **{name: value}))
    return dataclasses.replace(cam, **{name: value})


def _value(cam, name):
    return getattr(cam.base if isinstance(cam, Warped) else cam, name)


def test_gradients_equal_central_differences(model):
    cam = cameras_of(model, n=1, seed=5)[0]
    base = pf.perspective_field(cam)
    # away from the validity boundary: pixels whose neighbours are valid too
    valid = base.valid.copy()
    valid[1:] &= base.valid[:-1]
    valid[:-1] &= base.valid[1:]
    valid[:, 1:] &= base.valid[:, :-1]
    valid[:, :-1] &= base.valid[:, 1:]
    rng = np.random.default_rng(6)
    weights = (rng.normal(size=base.up.shape), rng.normal(size=base.latitude.shape))
    for name in _parameter_names(cam):
        v = float(_value(cam, name))
        t = torch.tensor(v, dtype=torch.float64, requires_grad=True)
        field = pf.perspective_field(_with(cam, name, t))
        mask = torch.as_tensor(valid)
        loss = (field.up[mask] * torch.as_tensor(weights[0])[mask]).sum()
        loss = loss + (field.latitude[mask] * torch.as_tensor(weights[1])[mask]).sum()
        (grad,) = torch.autograd.grad(loss, t)
        h = 1e-6 * max(1.0, abs(v))
        fd = (loss_numpy(_with(cam, name, v + h), weights, valid)
              - loss_numpy(_with(cam, name, v - h), weights, valid)) / (2 * h)  # fmt: skip
        assert math.isclose(float(grad), fd, rel_tol=1e-5, abs_tol=1e-5 * max(1.0, abs(fd))), (
            name,
            float(grad),
            fd,
        )


def test_gradcheck_on_a_small_field(model):
    cam = cameras_of(model, n=1, seed=7)[0]
    small = pf.transforms.Crop(4, 3, 6, 5).camera(cam)
    names = _parameter_names(small)
    values = [float(_value(small, n)) for n in names]
    valid = torch.as_tensor(pf.perspective_field(small).valid)

    def field_of(*params):
        c = small
        for n, p in zip(names, params, strict=True):
            c = _with(c, n, p)
        f = pf.perspective_field(c)
        return f.up[valid], f.latitude[valid]

    inputs = tuple(torch.tensor(v, dtype=torch.float64, requires_grad=True) for v in values)
    assert torch.autograd.gradcheck(field_of, inputs, eps=1e-6, atol=1e-5, rtol=1e-4)
