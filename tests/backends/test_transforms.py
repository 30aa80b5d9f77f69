"""Transforms of camera batches, Warped batches, and batch fields through transforms.

A transform applied to a batch (NumPy or torch float64) gives the batch of the transformed
cameras: item by item equal (``==``) to transforming each camera, and its fields equal
theirs to 1e-9 rad. A Warped batch holds ``(B, 3, 3)`` homographies (a Warped of a base
batch, or a stack of Warped cameras). Field methods take batch fields ``(B, H, W)``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import pfields as pf
from pfields.cameras import Warped
from pfields.errors import InvalidInputError
from pfields.transforms import Compose, Crop, HFlip, Homography, Resize, Rot90, Rotate, VFlip

from .conftest import HEIGHT, WIDTH, cameras_of

torch = pytest.importorskip("torch")

from .conftest import assert_field_equal, numpy_of  # noqa: E402

F64 = torch.empty(0, dtype=torch.float64)

#: A small homography of the backend tests' image (output the same size).
TILT = np.array([[1.0, 0.02, 1.0], [0.01, 0.98, -1.0], [1e-3, -5e-4, 1.0]])

TRANSFORMS = [
    Crop(2, 1, 16, 12),
    Resize(30, 20),
    HFlip(),
    VFlip(),
    Rot90(1),
    Rot90(2),
    Rot90(3),
    Rotate(0.3),
    Rotate(-2.0, (4.0, 3.0)),
    Homography(TILT, WIDTH, HEIGHT),
    Compose([Crop(1, 1, 20, 15), Rotate(0.2), HFlip(), Resize(12, 9)]),
]

#: Models whose transform hooks are written for batches. The lens models' own hooks are
#: not yet: ``LensCamera._rotate`` (cameras/_lens.py) branches on ``fx != fy`` and the
#: distortion models' flips and turns convert their parameters with ``float()``.
MODELS = ["pinhole", "unified", "equirectangular", "warped"]


def _ids(t):
    return type(t).__name__ if not isinstance(t, Rotate) else f"Rotate({t.angle:g})"


@pytest.mark.parametrize("like", [None, F64], ids=["numpy", "torch"])
@pytest.mark.parametrize("t", TRANSFORMS, ids=[f"{i}-{_ids(t)}" for i, t in enumerate(TRANSFORMS)])
@pytest.mark.parametrize("model", MODELS)
def test_a_transformed_batch_is_the_batch_of_the_transformed_cameras(model, t, like):
    cams = cameras_of(model, seed=11)
    batch = pf.stack(cams, like=like)
    out = t.camera(batch)
    assert out.batch_shape == (len(cams),)
    if like is not None:
        assert out.xp is batch.xp
    wants = [t.camera(cam) for cam in cams]
    field = pf.perspective_field(out)
    for i, want in enumerate(wants):
        assert out[i] == want, (out[i], want)
        assert_field_equal(field[i], pf.perspective_field(want))


def test_a_rotation_of_a_batch_with_one_non_square_camera_warps_the_batch():
    cams = cameras_of("pinhole", seed=12)
    cams[1] = cams[1].replace(fx=cams[1].fx * 1.1)
    batch = pf.stack(cams)
    out = Rotate(0.4).camera(batch)
    assert isinstance(out, Warped)
    field = pf.perspective_field(out)
    for i, cam in enumerate(cams):
        want = pf.perspective_field(Rotate(0.4).camera(cam))
        assert_field_equal(field[i], want)


def test_transforms_keep_the_graph_and_give_the_gradients_of_each_camera():
    cams = cameras_of("pinhole", n=3, seed=13)
    t = Compose([Crop(1, 2, 20, 14), Rotate(0.25), VFlip(), Resize(16, 12)])
    fx = torch.tensor([c.fx for c in cams], dtype=torch.float64, requires_grad=True)
    batch = dataclasses.replace(pf.stack(cams, like=F64), fx=fx)
    field = pf.perspective_field(t.camera(batch))
    loss = field.latitude[field.valid].sum() + field.up[..., 0][field.valid].sum()
    (grad,) = torch.autograd.grad(loss, fx)
    for i, cam in enumerate(cams):
        h = 1e-6 * cam.fx

        def value(f, cam=cam):
            g = pf.perspective_field(t.camera(cam.replace(fx=f)))
            return float(g.latitude[g.valid].sum() + g.up[..., 0][g.valid].sum())

        fd = (value(cam.fx + h) - value(cam.fx - h)) / (2 * h)
        assert math.isclose(float(grad[i]), fd, rel_tol=1e-5, abs_tol=1e-7), (i, grad[i], fd)


# -- Warped batches ------------------------------------------------------------------------


@pytest.mark.parametrize("method", ["closed_form", "finite_difference"])
def test_a_warped_of_a_base_batch_is_the_warped_of_each_base(method):
    bases = cameras_of("equirectangular", seed=14)
    for like in (None, F64):
        batch = Warped(pf.stack(bases, like=like), TILT, WIDTH, HEIGHT)
        assert batch.batch_shape == (len(bases),)
        field = pf.perspective_field(batch, method=method)
        for i, base in enumerate(bases):
            want = Warped(base, TILT, WIDTH, HEIGHT)
            assert batch[i] == want
            atol = 1e-9 if method == "closed_form" else 1e-8
            assert_field_equal(field[i], pf.perspective_field(want, method=method), atol=atol)


def test_homographies_of_shape_b33_over_one_base():
    base = cameras_of("unified", n=1, seed=15)[0]
    rng = np.random.default_rng(16)
    hs = np.eye(3) + rng.uniform(-0.02, 0.02, (3, 3, 3)) * [[1, 1, 10], [1, 1, 10], [1e-2] * 3]
    hs *= [[[2.0]], [[-0.5]], [[3.0]]]  # any scale and sign: each one is normalised
    for value in (hs, torch.as_tensor(hs)):
        batch = Warped(base, value, WIDTH, HEIGHT)
        assert batch.batch_shape == (3,)
        field = pf.perspective_field(batch)
        for i in range(3):
            want = Warped(base, hs[i], WIDTH, HEIGHT)
            assert batch[i] == want
            assert_field_equal(field[i], pf.perspective_field(want))


def test_a_homography_that_records_gradients_keeps_its_graph():
    base = cameras_of("pinhole", n=1, seed=17)[0]
    h = torch.tensor(2.0 * TILT, dtype=torch.float64, requires_grad=True)  # normalised by 1/2
    cam = Warped(base, h, WIDTH, HEIGHT)
    field = pf.perspective_field(cam)
    loss = field.latitude[field.valid].sum()
    (grad,) = torch.autograd.grad(loss, h)
    assert torch.isfinite(grad).all()
    step = 1e-7
    for k in [(0, 1), (1, 2), (2, 0)]:
        plus, minus = 2.0 * TILT.copy(), 2.0 * TILT.copy()
        plus[k] += step
        minus[k] -= step

        def value(m):
            f = pf.perspective_field(Warped(base, m, WIDTH, HEIGHT))
            return float(f.latitude[f.valid].sum())

        fd = (value(plus) - value(minus)) / (2 * step)
        assert math.isclose(float(grad[k]), fd, rel_tol=1e-5, abs_tol=1e-6), (k, grad[k], fd)


def test_bad_warped_batches_name_the_homography():
    bases = pf.stack(cameras_of("pinhole", seed=18))
    with pytest.raises(InvalidInputError, match="one length"):
        Warped(bases, np.stack([np.eye(3)] * 3), WIDTH, HEIGHT)
    bad = np.stack([np.eye(3)] * 4)
    bad[2] = [[1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    with pytest.raises(InvalidInputError, match=r"homography\[2\]"):
        Warped(bases, bad, WIDTH, HEIGHT)
    with pytest.raises(InvalidInputError, match=r"shape"):
        Warped(bases, np.zeros((4, 2, 3, 3)), WIDTH, HEIGHT)
    with pytest.raises(InvalidInputError, match="share one dtype"):
        Warped(
            pf.stack(cameras_of("pinhole", seed=18), like=F64),
            torch.eye(3, dtype=torch.float32),
            WIDTH,
            HEIGHT,
        )


# -- batch fields through transforms -------------------------------------------------------


@pytest.mark.parametrize("t", TRANSFORMS, ids=[f"{i}-{_ids(t)}" for i, t in enumerate(TRANSFORMS)])
def test_batch_fields_transform_like_each_field(t):
    cams = cameras_of("unified", seed=19)
    batch = pf.perspective_field(pf.stack(cams))
    assert batch.shape == (len(cams), HEIGHT, WIDTH)
    out = t.field(batch)
    for i in range(len(cams)):
        want = t.field(batch[i])
        np.testing.assert_array_equal(out.valid[i], want.valid)
        np.testing.assert_array_equal(out.up[i], want.up)
        np.testing.assert_array_equal(out.latitude[i], want.latitude)


def test_batch_fields_of_a_transformed_batch_agree_with_the_transformed_fields():
    # The law t.field(field(batch)) ≈ field(t.camera(batch)) on a batch, per camera.
    cams = cameras_of("pinhole", seed=20)
    batch = pf.stack(cams, like=F64)
    for t in (Crop(3, 2, 12, 10), HFlip(), VFlip(), Rot90(1)):
        moved = t.field(pf.perspective_field(pf.stack(cams)))
        direct = pf.perspective_field(t.camera(batch))
        for i in range(len(cams)):
            assert_field_equal(direct[i], moved[i])
    assert numpy_of(direct.up).shape == (len(cams), WIDTH, HEIGHT, 2)


def _torch_field(field):
    return pf.PerspectiveField.unchecked(
        torch.as_tensor(field.up), torch.as_tensor(field.latitude), torch.as_tensor(field.valid)
    )


@pytest.mark.parametrize("t", TRANSFORMS, ids=[f"{i}-{_ids(t)}" for i, t in enumerate(TRANSFORMS)])
@pytest.mark.parametrize("batched", [False, True], ids=["one", "batch"])
def test_torch_fields_transform_like_numpy_fields_and_stay_torch(t, batched):
    field = pf.perspective_field(pf.stack(cameras_of("unified", seed=21)))
    if not batched:
        field = field[1]
    out = t.field(_torch_field(field))
    want = t.field(field)
    assert isinstance(out.up, torch.Tensor)
    assert isinstance(out.valid, torch.Tensor)
    np.testing.assert_array_equal(out.valid.numpy(), want.valid)
    np.testing.assert_array_equal(out.up.numpy(), want.up)
    np.testing.assert_array_equal(out.latitude.numpy(), want.latitude)


def test_exact_transforms_of_torch_fields_keep_the_graph_resampling_ones_refuse_it():
    cams = cameras_of("pinhole", seed=22)
    fx = torch.tensor([c.fx for c in cams], dtype=torch.float64, requires_grad=True)
    field = pf.perspective_field(dataclasses.replace(pf.stack(cams, like=F64), fx=fx))
    t = Compose([Crop(2, 1, 16, 12), HFlip(), Rot90(1), VFlip()])
    moved = t.field(field)
    direct = pf.perspective_field(t.camera(dataclasses.replace(pf.stack(cams, like=F64), fx=fx)))
    weights = torch.linspace(-1.0, 1.0, moved.up.numel(), dtype=torch.float64)
    weights = weights.reshape(moved.up.shape)
    (grad_moved,) = torch.autograd.grad((moved.up * weights).sum(), fx)
    (grad_direct,) = torch.autograd.grad((direct.up * weights).sum(), fx)
    # The law t.field(field(cam)) == field(t.camera(cam)) holds for the derivatives too.
    np.testing.assert_allclose(grad_moved.numpy(), grad_direct.numpy(), rtol=1e-9, atol=1e-12)
    with pytest.raises(InvalidInputError, match="not differentiable"):
        Resize(12, 9).field(field)
