"""GeoCalib's batched camera and gravity tensors ↔ pfields batches (NumPy and torch).

GeoCalib (``cvg/GeoCalib``, ``geocalib/camera.py``): ``BaseCamera(data)`` with ``data`` of
shape ``(..., {6, 7, 8})`` = ``[w, h, fx, fy, cx, cy, *dist]`` (padded with zeros to 8),
integer pixel centres; ``geocalib/gravity.py``: ``Gravity.from_rp(r, p)._data =
(−sin r cos p, −cos r cos p, sin p)``. Every batch is checked against the one-camera
conversion of each row, against a transcription of GeoCalib's projection, and its
gradients against finite differences (``torch.autograd.gradcheck``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import pfields as pf
from pfields.interop import geocalib

W, H = 96, 72
B = 5


def _data(model: str, seed: int = 0, width: int = 8) -> np.ndarray:
    """``B`` GeoCalib rows of ``model``; principal points in [40, 60] (one binade with +-0.5)."""
    rng = np.random.default_rng(seed)
    rows = np.zeros((B, 8))
    rows[:, 0], rows[:, 1] = W, H
    rows[:, 2] = rng.uniform(60, 120, B)
    rows[:, 3] = rows[:, 2] * rng.uniform(0.95, 1.05, B)
    rows[:, 4] = rng.uniform(40.5, 55, B)
    rows[:, 5] = rng.uniform(33, 38, B)
    uses = geocalib.GEOCALIB_MODELS[model]
    if "k1" in uses:
        rows[:, 6] = rng.uniform(-0.2, 0.1, B)
    if "k2" in uses:
        rows[:, 7] = rng.uniform(-0.02, 0.02, B)
    return rows[:, :width]


def _gravity(seed: int = 0) -> np.ndarray:
    """GeoCalib's ``Gravity.from_rp`` of random rolls and pitches (transcribed), and them."""
    rng = np.random.default_rng(seed)
    r, p = rng.uniform(-1, 1, B), rng.uniform(-0.6, 0.6, B)
    return np.stack([-np.sin(r) * np.cos(p), -np.cos(r) * np.cos(p), np.sin(p)], -1), r, p


@pytest.mark.parametrize("model", sorted(geocalib.GEOCALIB_MODELS))
@pytest.mark.parametrize("width", [6, 7, 8])
def test_each_row_is_its_one_camera_conversion(model, width):
    # a short row: GeoCalib pads it with zeros, and so does camera_from_vector
    data, (gravity, roll, pitch) = _data(model, width=width), _gravity()
    batch = geocalib.batch_from_tensors(data, gravity, model=model)
    assert batch.batch_shape == (B,)
    for i, camera in enumerate(batch):
        r, p = geocalib.roll_pitch_from_gravity(gravity[i])
        one = geocalib.camera_from_vector(data[i], model=model, roll=r, pitch=p)
        assert camera.replace(roll=r, pitch=p) == one
        assert abs(camera.roll - roll[i]) <= 1e-15
        assert abs(camera.pitch - pitch[i]) <= 1e-15


@pytest.mark.parametrize("model", sorted(geocalib.GEOCALIB_MODELS))
def test_the_batch_projects_as_geocalib(model):
    data = _data(model)
    batch = geocalib.batch_from_tensors(data, model=model)
    rng = np.random.default_rng(1)
    rays = rng.normal(size=(B, 200, 3)) * [0.3, 0.3, 0.0] + [0.0, 0.0, 1.0]
    xy, valid = batch.project(rays)
    assert valid.all()
    # GeoCalib's world2image: denormalize(distort(p / z)), integer pixel centres
    p = rays[..., :2] / rays[..., 2:]
    r2 = (p * p).sum(-1, keepdims=True)
    k1, k2 = data[:, None, 6:7], data[:, None, 7:8]
    if model == "simple_divisional":
        distorted = p * (1 - np.sqrt(1 - 4 * k1 * r2)) / (2 * k1 * r2)
    else:
        distorted = p * (1 + k1 * r2 + k2 * r2 * r2)
    theirs = distorted * data[:, None, 2:4] + data[:, None, 4:6] + geocalib.GEOCALIB_OFFSET
    np.testing.assert_allclose(xy, theirs, rtol=0, atol=1e-9)


@pytest.mark.parametrize("model", sorted(geocalib.GEOCALIB_MODELS))
def test_tensors_round_trip_exactly(model):
    data, (gravity, _, _) = _data(model), _gravity()
    batch = geocalib.batch_from_tensors(data, gravity, model=model)
    assert geocalib.model_from_camera(batch) == model
    back, up = geocalib.tensors_from_batch(batch)
    np.testing.assert_array_equal(back, data)  # bit for bit (the +-0.5 stays in a binade)
    np.testing.assert_allclose(up, gravity, rtol=0, atol=2e-16 * 4)
    again = geocalib.batch_from_tensors(back, up, model=model)
    assert again.replace(roll=batch.roll, pitch=batch.pitch) == batch
    np.testing.assert_allclose(again.roll, batch.roll, rtol=0, atol=1e-15)
    np.testing.assert_allclose(again.pitch, batch.pitch, rtol=0, atol=1e-15)


def test_a_batch_of_pfields_cameras_round_trips():
    cams = [
        pf.BrownConrady(W, H, 80.0 + i, 81.0, 47.75 + i, 36.25, k1=-0.1 * i, roll=0.1 * i)
        for i in range(4)
    ]
    batch = pf.stack(cams)
    data, up = geocalib.tensors_from_batch(batch)
    assert data.shape == (4, 8)
    assert up.shape == (4, 3)
    np.testing.assert_array_equal(data[:, 4], [c.cx - 0.5 for c in cams])
    assert geocalib.model_from_camera(batch) == "simple_radial"
    for i, cam in enumerate(cams):
        np.testing.assert_array_equal(data[i], geocalib.vector_from_camera(cam))
        np.testing.assert_allclose(up[i], pf.up_direction(cam.roll, cam.pitch), atol=0)
    back = geocalib.batch_from_tensors(data, up, model="simple_radial")
    assert list(back.replace(roll=batch.roll, pitch=batch.pitch)) == cams
    np.testing.assert_allclose(back.roll, batch.roll, rtol=0, atol=1e-15)
    radial, _ = geocalib.tensors_from_batch(batch, model="radial")
    np.testing.assert_array_equal(radial, data)
    one, g = geocalib.tensors_from_batch(cams[1])  # one camera: NumPy (8,), (3,)
    np.testing.assert_array_equal(one, data[1])
    assert g.shape == (3,)


def test_torch_tensors_stay_torch_and_float32_stays_float32():
    torch = pytest.importorskip("torch")
    data, (gravity, _, _) = _data("radial"), _gravity()
    ref = geocalib.batch_from_tensors(data, gravity, model="radial")
    for dtype in (torch.float64, torch.float32):
        t, g = torch.asarray(data, dtype=dtype), torch.asarray(gravity, dtype=dtype)
        batch = geocalib.batch_from_tensors(t, g, model="radial")
        assert isinstance(batch.fx, torch.Tensor)
        assert batch.dtype == dtype
        back, up = geocalib.tensors_from_batch(batch)
        assert back.dtype == dtype
        assert up.dtype == dtype
        assert torch.equal(back, t)
        tol = 1e-15 if dtype == torch.float64 else 3e-7
        np.testing.assert_allclose(up.numpy(), g.numpy(), rtol=0, atol=tol)
        if dtype == torch.float64:
            for mine, theirs in zip(batch, ref, strict=True):
                assert mine == theirs


def test_gradients_flow_from_the_tensors_into_the_field():
    torch = pytest.importorskip("torch")
    data, (gravity, _, _) = _data("radial"), _gravity()
    small = data[:2].copy()
    small[:, 0], small[:, 1] = 8, 6
    small[:, 2:4] /= 12
    small[:, 4], small[:, 5] = 3.75, 2.75

    def latitude(d, g):
        field = pf.perspective_field(geocalib.batch_from_tensors(d, g, model="radial"))
        assert bool(field.valid.all())
        return field.latitude, field.up

    d = torch.asarray(small, dtype=torch.float64).requires_grad_(True)
    g = torch.asarray(gravity[:2], dtype=torch.float64).requires_grad_(True)

    def f(fx, rest, g):  # w, h are sizes, not parameters: no gradient for them
        return latitude(torch.cat([d[:, :2].detach(), fx, rest], -1), g)

    fx = d[:, 2:3].detach().clone().requires_grad_(True)
    rest = d[:, 3:].detach().clone().requires_grad_(True)
    assert torch.autograd.gradcheck(f, (fx, rest, g), eps=1e-6, atol=1e-7, rtol=1e-5)


def test_gradients_flow_from_the_batch_into_the_tensors():
    torch = pytest.importorskip("torch")
    t = torch.float64

    def tensors(fx, cx, k1, roll, pitch):
        batch = pf.BrownConrady(W, H, fx, fx * 1.01, cx, 36.0, k1=k1, roll=roll, pitch=pitch)
        return geocalib.tensors_from_batch(batch, model="radial")

    args = [
        torch.tensor(v, dtype=t, requires_grad=True)
        for v in ([80.0, 90.0], [48.0, 47.0], [-0.1, 0.05], [0.3, -1.0], [0.2, -0.5])
    ]
    assert torch.autograd.gradcheck(tensors, args, eps=1e-6, atol=1e-8)
    data, up = tensors(*args)
    (data[:, 2].sum() + data[:, 4].sum() + up[:, 2].sum()).backward()
    np.testing.assert_array_equal(args[0].grad.numpy(), [1.0, 1.0])  # fx → column 2
    np.testing.assert_array_equal(args[1].grad.numpy(), [1.0, 1.0])  # cx → column 4
    np.testing.assert_allclose(args[4].grad.numpy(), np.cos([0.2, -0.5]), rtol=1e-15)


def test_gravity_straight_up_gives_roll_zero_and_finite_gradients():
    torch = pytest.importorskip("torch")
    data = torch.asarray(_data("pinhole")[:1])
    g = torch.tensor([[0.0, 0.0, 1.0]], dtype=torch.float64, requires_grad=True)
    batch = geocalib.batch_from_tensors(data, g)
    assert batch.roll.item() == 0.0
    assert batch.pitch.item() == math.pi / 2
    (batch.roll + batch.pitch).sum().backward()
    assert torch.isfinite(g.grad).all()


@pytest.mark.parametrize(
    ("data", "gravity", "message"),
    [
        (np.zeros((2, 5)), None, r"shape \(B, P\) or \(P,\) with P in \{6, 7, 8\}"),
        (np.zeros((2, 2, 8)), None, r"shape \(B, P\)"),
        ("widths", None, r"width \(column 0\) of every camera.*got 97 at index 3"),
        ("fractional", None, r"height \(column 1\).*got 72.5 at index 0"),
        ("nan", None, r"camera must be finite; got nan at index \(1, 4\)"),
        ("k2", None, r"simple_radial does not use k2 \(column 7\); got 0.01 in row 2"),
        (None, np.zeros((3, 3)), r"gravity must have shape \(5, 3\)"),
        (None, np.zeros((5, 3)), r"gravity must be finite and non-zero; got \[0.0, 0.0, 0.0\]"),
    ],
)
def test_bad_tensors_name_the_argument_and_index(data, gravity, message):
    rows = _data("simple_radial")
    if not isinstance(data, str):
        rows = rows if data is None else data
    elif data == "widths":
        rows[3, 0] = 97
    elif data == "fractional":
        rows[:, 1] = 72.5
    elif data == "nan":
        rows[1, 4] = np.nan
    elif data == "k2":
        rows[2, 7] = 0.01
    with pytest.raises(pf.InvalidInputError, match=message):
        geocalib.batch_from_tensors(rows, gravity, model="simple_radial")


def test_bad_types_and_models():
    torch = pytest.importorskip("torch")
    with pytest.raises(pf.InvalidTypeError, match="float32 or float64 array; got dtype int64"):
        geocalib.batch_from_tensors(torch.zeros((2, 8), dtype=torch.int64))
    with pytest.raises(pf.InvalidInputError, match="model must be one of GeoCalib's"):
        geocalib.batch_from_tensors(_data("pinhole"), model="fisheye")
    with pytest.raises(pf.InvalidTypeError, match="gravity is a numpy array"):
        geocalib.batch_from_tensors(torch.asarray(_data("pinhole")), _gravity()[0])
    with pytest.raises(pf.InvalidInputError, match="at least one camera"):
        geocalib.batch_from_tensors(np.zeros((0, 8)))
    batch = geocalib.batch_from_tensors(_data("radial"), model="radial")
    with pytest.raises(pf.InvalidInputError, match="'simple_radial' cannot hold"):
        geocalib.tensors_from_batch(batch, model="simple_radial")
    with pytest.raises(pf.InvalidInputError, match=r"k3 = 0\.001"):
        geocalib.tensors_from_batch(batch.replace(k3=np.full(B, 1e-3)))
    with pytest.raises(pf.InvalidInputError, match="tensors_from_batch"):
        geocalib.vector_from_camera(batch)
    with pytest.raises(pf.InvalidTypeError, match="no model of a KannalaBrandt"):
        geocalib.tensors_from_batch(pf.stack([pf.KannalaBrandt(W, H, 50, 50, 48, 36)] * 2))
