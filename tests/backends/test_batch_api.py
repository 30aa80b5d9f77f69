"""Batches of cameras: stack, items, validation element by element, broadcasting of points."""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pytest

import pfields as pf
from pfields.errors import InvalidIndexError, InvalidInputError, InvalidTypeError

torch = pytest.importorskip("torch")

F64 = torch.empty(0, dtype=torch.float64)


def pinholes(n=3):
    return [
        pf.Pinhole.from_degrees(32, 24, vfov_deg=40 + 20 * i, roll_deg=5 * i, pitch_deg=-10 + i)
        for i in range(n)
    ]


def test_stack_gives_a_batch_in_the_namespace_of_like():
    cams = pinholes()
    batch = pf.stack(cams)
    assert batch.batch_shape == (3,)
    assert isinstance(batch.fx, np.ndarray)
    assert batch.fx.dtype == np.float64
    t32 = pf.stack(cams, like=torch.zeros(2, dtype=torch.float32))
    assert isinstance(t32.fx, torch.Tensor)
    assert t32.fx.dtype == torch.float32
    assert t32.dtype == torch.float32
    assert str(t32.device) == "cpu"
    assert pf.perspective_field(t32).up.dtype == torch.float32


def test_items_iteration_and_length():
    cams = pinholes(4)
    batch = pf.stack(cams, like=F64)
    assert len(batch) == 4
    assert batch[-1] == cams[-1]
    assert [c.fx for c in batch] == [c.fx for c in cams]
    assert all(isinstance(c.fx, float) for c in batch)
    with pytest.raises(InvalidIndexError, match="out of range"):
        batch[4]
    with pytest.raises(InvalidIndexError, match="indexed by an int"):
        batch[1:2]
    with pytest.raises(InvalidTypeError, match="no len"):
        len(cams[0])
    with pytest.raises(InvalidIndexError, match="cannot be indexed"):
        cams[0][0]
    assert bool(cams[0])
    assert bool(batch)


def test_replace_keeps_the_graph():
    batch = pf.stack(pinholes(), like=F64)
    t = torch.tensor([50.0, 60.0, 70.0], dtype=torch.float64, requires_grad=True)
    moved = dataclasses.replace(batch, fx=t)
    assert moved.fx is t
    pf.perspective_field(moved).latitude.nansum().backward()
    assert t.grad is not None
    assert torch.isfinite(t.grad).all()


def test_a_single_camera_of_tensors_is_not_a_batch():
    t = torch.tensor(40.0, dtype=torch.float64, requires_grad=True)
    cam = pf.Pinhole(32, 24, t, 40.0, 16.0, 12.0)
    assert cam.batch_shape == ()
    field = pf.perspective_field(cam)
    assert tuple(field.up.shape) == (24, 32, 2)
    want = pf.perspective_field(pf.Pinhole(32, 24, 40.0, 40.0, 16.0, 12.0))
    np.testing.assert_allclose(field.up.detach().numpy(), want.up, atol=1e-12)


@pytest.mark.parametrize(
    ("changes", "error", "message"),
    [
        (
            {"fx": torch.tensor([40.0, -1.0], dtype=torch.float64)},
            InvalidInputError,
            r"fx\[1\] must lie in \(0",
        ),
        (
            {"fx": torch.tensor([40.0, float("nan")], dtype=torch.float64)},
            InvalidInputError,
            r"fx\[1\] must be finite",
        ),
        (
            {"pitch": torch.tensor([0.0, float("inf")], dtype=torch.float64)},
            InvalidInputError,
            r"pitch\[1\] must be finite",
        ),
        ({"fx": torch.tensor([40, 50])}, InvalidTypeError, "float32 or float64"),
        ({"fx": torch.tensor([40.0 + 1j, 50.0])}, InvalidTypeError, "float32 or float64"),
        (
            {"fx": torch.ones(2, dtype=torch.float64), "fy": torch.ones(3, dtype=torch.float64)},
            InvalidInputError,
            "one length",
        ),
        (
            {"fx": torch.ones(2, dtype=torch.float32), "fy": torch.ones(2, dtype=torch.float64)},
            InvalidInputError,
            "one dtype",
        ),
        (
            {"fx": np.ones(2), "fy": torch.ones(2, dtype=torch.float64)},
            InvalidTypeError,
            "one library",
        ),
        ({"fx": torch.ones((2, 2), dtype=torch.float64)}, InvalidInputError, r"shape \(B,\)"),
        ({"width": torch.tensor(32.0, requires_grad=True)}, InvalidInputError, "width"),
        (
            {"cx": torch.tensor([16.0, 1e9], dtype=torch.float64)},
            InvalidInputError,
            r"cx\[1\] must lie within .* fx = 40",
        ),
    ],
)
def test_bad_parameters_name_the_parameter_and_the_index(changes, error, message):
    values = {"width": 32, "height": 24, "fx": 40.0, "fy": 40.0, "cx": 16.0, "cy": 12.0}
    values.update(changes)
    with pytest.raises(error, match=message):
        pf.Pinhole(**values)


def test_stack_refuses_what_is_not_one_model_of_one_size():
    cams = pinholes(2)
    with pytest.raises(InvalidInputError, match=r"cameras\[1\] is a unified camera"):
        pf.stack([cams[0], pf.UnifiedSpherical.from_fov(32, 24, 1.0, xi=0.5)])
    with pytest.raises(InvalidInputError, match="one image size"):
        pf.stack([cams[0], pf.Pinhole.from_fov(33, 24, 1.0)])
    with pytest.raises(InvalidInputError, match="non-empty"):
        pf.stack([])
    with pytest.raises(InvalidTypeError, match=r"cameras\[1\] must be a pfields camera"):
        pf.stack([cams[0], "pinhole"])
    with pytest.raises(InvalidInputError, match="stack single cameras"):
        pf.stack([pf.stack(cams)])
    with pytest.raises(InvalidTypeError, match="float32 or float64"):
        pf.stack(cams, like=torch.zeros(1, dtype=torch.int64))


def test_points_broadcast_along_their_first_axis_only():
    batch = pf.stack(pinholes(3), like=F64)
    one, _ok = batch.unproject(np.array([3.0, 4.0]))
    assert tuple(one.shape) == (3, 3)
    same, _ = batch.unproject(np.zeros((1, 5, 2)))
    assert tuple(same.shape) == (3, 5, 3)
    own, _ = batch.unproject(np.zeros((3, 5, 2)))
    assert tuple(own.shape) == (3, 5, 3)
    with pytest.raises(InvalidInputError, match=r"first axis \(5\) must be 1 or the batch size 3"):
        batch.unproject(np.zeros((5, 2)))
    with pytest.raises(InvalidInputError, match="first axis"):
        pf.perspective_at(batch, np.zeros((2, 4, 2)))


def test_points_of_a_plain_camera_in_torch_take_the_generic_route():
    cam = pinholes(1)[0]
    xy = torch.tensor([[3.0, 4.0], [10.5, 7.25]], dtype=torch.float64, requires_grad=True)
    rays, _valid = cam.unproject(xy)
    assert isinstance(rays, torch.Tensor)
    want, _ = cam.unproject(xy.detach().numpy())
    np.testing.assert_allclose(rays.detach().numpy(), want, atol=1e-15)
    rays.sum().backward()
    assert torch.isfinite(xy.grad).all()


def test_invalid_points_are_nan_and_invalid_with_finite_gradients():
    cam = pf.UnifiedSpherical.from_fov(32, 24, 3.5, xi=1.5)
    t = torch.tensor(cam.fx, dtype=torch.float64, requires_grad=True)
    batch = dataclasses.replace(cam, fx=t)
    field = pf.perspective_field(batch)
    assert not field.valid.all()
    assert torch.isnan(field.up[~field.valid]).all()
    field.latitude[field.valid].sum().backward()
    assert torch.isfinite(t.grad)


def test_batches_pickle_and_numpy_batches_hold_numpy():
    batch = pf.stack(pinholes())
    back = pickle.loads(pickle.dumps(batch))
    assert list(back) == list(batch)
    tb = pf.stack(pinholes(), like=F64)
    assert list(pickle.loads(pickle.dumps(tb))) == list(tb)


def test_stack_names_the_base_of_a_warped_camera_that_does_not_fit():
    a = pf.Warped(pf.Pinhole.from_degrees(32, 24, vfov_deg=50), np.eye(3), 32, 24)
    b = pf.Warped(pf.Pinhole.from_degrees(30, 24, vfov_deg=50), np.eye(3), 32, 24)
    with pytest.raises(pf.InvalidInputError, match=r"the base of cameras\[1\] is 30×24"):
        pf.stack([a, b])


def test_batches_compare_as_cameras():
    cams = pf.sample_cameras(3, 0, model="fov", width=20, height=15)
    batch = pf.stack(cams)
    assert batch == pf.stack(cams)
    assert batch == pf.stack(cams, like=torch.empty(0, dtype=torch.float64))
    assert batch != pf.stack(cams[::-1])
    assert batch != cams[0]
    assert batch[1] == cams[1]
    assert pf.camera_from_dict(pf.dict_from_camera(batch)) == batch
