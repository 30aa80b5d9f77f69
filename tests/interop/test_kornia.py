"""kornia's PinholeCamera tensors ↔ pinhole batches: the layout without kornia, then kornia.

kornia (``kornia.geometry.camera.PinholeCamera``): ``(B, 4, 4)`` intrinsics with integer
pixel centres, ``(B, 4, 4)`` world-to-camera extrinsics (``project`` = ``K (R X + t)``),
``(B,)`` height and width. pfields' world frame is y down along gravity, so a world point's
latitude is ``asin(−X_y / |X|)``: the pfields field at the pixel kornia projects it to must
say so (the roll/pitch mapping, tested by projecting points with both).
"""

from __future__ import annotations

import sys

import numpy as np
import pytest

import pfields as pf
from pfields.interop import kornia as pk

torch = pytest.importorskip("torch")

W, H = 80, 60
ROLLS = [0.3, -1.2, 2.5, 0.0]
PITCHES = [0.2, -0.7, 0.4, 1.3]


def _batch(dtype=torch.float64):
    cams = [
        pf.Pinhole(W, H, 60.0 + 7 * i, 61.0 + 5 * i, 33.25 + i, 27.5 - i, roll=r, pitch=p)
        for i, (r, p) in enumerate(zip(ROLLS, PITCHES, strict=True))
    ]
    return cams, pf.stack(cams, like=torch.empty(0, dtype=dtype))


def _world_points(n: int = 50, seed: int = 0):
    """World points in front of each camera of the batch (direction from its optical axis)."""
    rng = np.random.default_rng(seed)
    out = []
    for r, p in zip(ROLLS, PITCHES, strict=True):
        rot = pf.camera_from_world(r, p, 0.0)
        local = np.c_[rng.uniform(-0.4, 0.4, (n, 2)), np.ones(n)] * rng.uniform(1, 5, (n, 1))
        out.append(local @ rot)  # rot.T @ local: camera frame → world
    return torch.asarray(np.stack(out))


def test_the_tensor_layout():
    cams, batch = _batch()
    k, e, h, w = pk.tensors_from_pinhole(batch)
    assert k.shape == e.shape == (4, 4, 4)
    assert h.shape == w.shape == (4,)
    assert (h == H).all()
    assert (w == W).all()
    for i, c in enumerate(cams):
        assert k[i].tolist() == [
            [c.fx, 0, c.cx - 0.5, 0],
            [0, c.fy, c.cy - 0.5, 0],
            [0, 0, 1, 0],
            [0, 0, 0, 1],
        ]
        np.testing.assert_allclose(
            e[i, :3, :3].numpy(), pf.camera_from_world(c.roll, c.pitch, 0.0), rtol=0, atol=4e-16
        )
        assert e[i, :3, 3].tolist() == [0, 0, 0]
        assert e[i, 3].tolist() == [0, 0, 0, 1]


def test_the_tensors_project_world_points_where_the_field_has_their_latitude():
    _, batch = _batch()
    k, e, _, _ = pk.tensors_from_pinhole(batch)
    world = _world_points()
    camera = torch.einsum("bij,bnj->bni", e[:, :3, :3], world) + e[:, None, :3, 3]
    uvw = torch.einsum("bij,bnj->bni", k[:, :3, :3], camera)
    uv = uvw[..., :2] / uvw[..., 2:]  # kornia's K (R X + t), integer pixel centres
    xy, valid = batch.project(camera)
    assert valid.all()
    np.testing.assert_allclose((uv + pk.KORNIA_OFFSET).numpy(), xy.numpy(), rtol=0, atol=1e-11)
    # the roll/pitch mapping: the field's latitude at the pixel is the world point's
    at = pf.perspective_at(batch, xy)
    assert at.valid.all()
    latitude = at.latitude
    theirs = torch.asin(-world[..., 1] / torch.linalg.vector_norm(world, dim=-1))
    np.testing.assert_allclose(latitude.numpy(), theirs.numpy(), rtol=0, atol=1e-12)


def test_round_trips():
    cams, batch = _batch()
    back = pk.pinhole_from_tensors(*pk.tensors_from_pinhole(batch))
    assert back.dtype == torch.float64
    for mine, cam in zip(back, cams, strict=True):
        assert mine.replace(roll=cam.roll, pitch=cam.pitch) == cam  # intrinsics bit for bit
        assert abs(mine.roll - cam.roll) <= 1e-15
        assert abs(mine.pitch - cam.pitch) <= 1e-15
    # kornia's own tensors, with a yaw and a translation pfields drops
    k, e, h, w = pk.tensors_from_pinhole(batch)
    yawed = e.clone()
    for i, c in enumerate(cams):
        yawed[i, :3, :3] = torch.asarray(pf.camera_from_world(c.roll, c.pitch, 0.4 * i - 0.5))
        yawed[i, :3, 3] = torch.tensor([1.0, -2.0, 3.0 * i])
    again = pk.pinhole_from_tensors(k, yawed, h, w)
    np.testing.assert_allclose(again.roll.numpy(), ROLLS, rtol=0, atol=1e-15)
    np.testing.assert_allclose(again.pitch.numpy(), PITCHES, rtol=0, atol=1e-15)
    k2, _, h2, w2 = pk.tensors_from_pinhole(again)
    assert torch.equal(k2, k)
    assert torch.equal(h2, h)
    assert torch.equal(w2, w)


def test_float32_and_numpy_and_one_camera():
    cams, batch32 = _batch(torch.float32)
    k, e, h, _ = pk.tensors_from_pinhole(batch32)
    assert k.dtype == e.dtype == h.dtype == torch.float32
    back = pk.pinhole_from_tensors(*pk.tensors_from_pinhole(batch32))
    assert back.dtype == torch.float32
    np.testing.assert_allclose(back.roll.numpy(), ROLLS, atol=1e-6)
    k, e, h, w = pk.tensors_from_pinhole(cams[1])  # one camera of numbers: NumPy, B = 1
    assert isinstance(k, np.ndarray)
    assert k.shape == (1, 4, 4)
    (one,) = pk.pinhole_from_tensors(k, e, h, w)
    assert one.replace(roll=0.0, pitch=0.0) == cams[1].replace(roll=0.0, pitch=0.0)


def test_gradients_flow_both_ways():
    t = torch.float64

    def tensors(fx, cx, roll, pitch):
        cam = pf.Pinhole(W, H, fx, fx * 1.02, cx, 30.0, roll=roll, pitch=pitch)
        return pk.tensors_from_pinhole(cam)[:2]

    args = [
        torch.tensor(v, dtype=t, requires_grad=True)
        for v in ([60.0, 70.0], [40.0, 39.0], [0.3, -2.0], [0.2, -0.9])
    ]
    assert torch.autograd.gradcheck(tensors, args, eps=1e-6, atol=1e-8)

    _, batch = _batch()
    k, e, h, w = (x.detach() for x in pk.tensors_from_pinhole(batch))
    focal = (
        torch.stack([k[:, 0, 0], k[:, 1, 1], k[:, 0, 2], k[:, 1, 2]], -1) / 10
    ).requires_grad_()
    e.requires_grad_(True)  # gradcheck's steps (1e-6) keep it a rotation to 1e-5

    def field(focal, e):  # an 8 × 6 image; kornia's K of (fx, fy, cx, cy)
        zero, one = torch.zeros_like(focal[:, 0]), torch.ones_like(focal[:, 0])
        rows = [focal[:, 0], zero, focal[:, 2], zero, zero, focal[:, 1], focal[:, 3], zero]
        rows += [zero, zero, one, zero, zero, zero, zero, one]
        small = pk.pinhole_from_tensors(
            torch.stack(rows, -1).reshape(-1, 4, 4), e, h // 10, w // 10
        )
        f = pf.perspective_field(small)
        return f.latitude, f.up

    assert torch.autograd.gradcheck(field, (focal, e), eps=1e-6, atol=1e-7, rtol=1e-5)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda k, e, h, w: (k.clone().index_put_((torch.tensor(2), torch.tensor(0), torch.tensor(1)), torch.tensor(0.5, dtype=k.dtype)), e, h, w), r"pinhole matrices .* at index 2"),  # noqa: E501
        (lambda k, e, h, w: (k, e * 1.1, h, w), r"must be rotations .* at index 0"),
        (lambda k, e, h, w: (k, e, h, w + torch.tensor([0, 0, 0, 1.0])), r"got 81 at index 3"),
        (lambda k, e, h, w: (k, e, h + 0.5, w), r"height: .*whole"),
        (lambda k, e, h, w: (k[:, :2], e, h, w), r"intrinsics must have shape \(B, 4, 4\)"),
        (lambda k, e, h, w: (k, e[:2], h, w), r"extrinsics must have shape \(4, 4, 4\)"),
        (lambda k, e, h, w: (k, e, h[:2], w[:2]), r"height and width must have shape \(4,\)"),
    ],
)  # fmt: skip
def test_bad_tensors_name_the_index(change, message):
    _, batch = _batch()
    with pytest.raises(pf.InvalidInputError, match=message):
        pk.pinhole_from_tensors(*change(*pk.tensors_from_pinhole(batch)))


def test_other_cameras_are_refused():
    with pytest.raises(pf.InvalidTypeError, match="no lens distortion"):
        pk.tensors_from_pinhole(pf.BrownConrady(W, H, 50, 50, 40, 30, k1=0.1))
    with pytest.raises(pf.InvalidTypeError, match="kornia PinholeCamera"):
        pk.from_kornia(object())
    _, batch = _batch()
    k, e, h, w = pk.tensors_from_pinhole(batch)
    with pytest.raises(pf.InvalidTypeError, match="extrinsics is a numpy array"):
        pk.pinhole_from_tensors(k, e.numpy(), h, w)
    with pytest.raises(pf.InvalidInputError, match="at least one camera"):
        pk.pinhole_from_tensors(k[:0], e[:0], h[:0], w[:0])
    with pytest.raises(pf.InvalidTypeError, match="float32 or float64"):
        pk.pinhole_from_tensors(*(torch.zeros(s, dtype=torch.int64) for s in ((1, 4, 4),) * 2),
                                torch.ones(1), torch.ones(1))  # fmt: skip


def test_to_kornia_without_kornia_names_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "kornia", None)  # import kornia raises ImportError
    monkeypatch.setitem(sys.modules, "kornia.geometry.camera", None)
    cams, _ = _batch()
    with pytest.raises(pf.MissingDependencyError, match="pip install kornia") as info:
        pk.to_kornia(cams[0])
    assert isinstance(info.value, ImportError)
    assert info.value.extra == "kornia"


def test_kornia_projects_as_pfields():
    pytest.importorskip("kornia")
    cams, batch = _batch()
    kc = pk.to_kornia(batch)
    world = _world_points()
    uv = kc.project(world)
    rot = torch.asarray(np.stack([pf.camera_from_world(c.roll, c.pitch, 0.0) for c in cams]))
    xy, valid = batch.project(torch.einsum("bij,bnj->bni", rot, world))
    assert valid.all()
    np.testing.assert_allclose((uv + pk.KORNIA_OFFSET).numpy(), xy.numpy(), rtol=0, atol=1e-11)
    latitude = pf.perspective_at(batch, uv + pk.KORNIA_OFFSET).latitude
    theirs = torch.asin(-world[..., 1] / torch.linalg.vector_norm(world, dim=-1))
    np.testing.assert_allclose(latitude.numpy(), theirs.numpy(), rtol=0, atol=1e-12)
    # and back from kornia's pixels: kornia's world points at depth z are on pfields' rays
    depth = torch.einsum("bij,bnj->bni", rot, world)[..., 2:]
    back = kc.unproject(uv, depth)
    np.testing.assert_allclose(back.numpy(), world.numpy(), rtol=0, atol=1e-10)
    rays, ok = batch.unproject(uv + pk.KORNIA_OFFSET)
    assert ok.all()
    camera_points = torch.einsum("bij,bnj->bni", rot, world)
    unit = camera_points / torch.linalg.vector_norm(camera_points, dim=-1, keepdim=True)
    np.testing.assert_allclose(rays.numpy(), unit.numpy(), rtol=0, atol=1e-13)


def test_a_kornia_camera_with_a_pose_comes_in():
    kornia = pytest.importorskip("kornia")
    cams, _ = _batch()
    k = torch.zeros(4, 4, 4, dtype=torch.float64)
    e = torch.zeros(4, 4, 4, dtype=torch.float64)
    for i, c in enumerate(cams):
        k[i, :3, :3] = torch.tensor([[c.fx, 0, c.cx - 0.5], [0, c.fy, c.cy - 0.5], [0, 0, 1]])
        k[i, 3, 3] = 1
        e[i, :3, :3] = torch.asarray(pf.camera_from_world(c.roll, c.pitch, 0.7 * i))
        e[i, :3, 3] = torch.tensor([0.5, -1.0, 2.0 + i])
        e[i, 3, 3] = 1
    size = torch.full((4,), 1.0, dtype=torch.float64)
    theirs = kornia.geometry.camera.PinholeCamera(k, e, size * H, size * W)
    batch = pk.from_kornia(theirs)
    for mine, cam in zip(batch, cams, strict=True):
        assert mine.replace(roll=cam.roll, pitch=cam.pitch) == cam
        assert abs(mine.roll - cam.roll) <= 1e-15
        assert abs(mine.pitch - cam.pitch) <= 1e-15
    rng = np.random.default_rng(2)
    local = torch.asarray(np.c_[rng.uniform(-0.4, 0.4, (4, 30, 2)), np.ones((4, 30, 1))] * 3)
    rot, t = e[:, :3, :3], e[:, None, :3, 3]
    world = torch.einsum("bji,bnj->bni", rot, local - t)  # Rᵀ (X_camera − t)
    uv = theirs.project(world)
    xy, valid = batch.project(local)
    assert valid.all()
    np.testing.assert_allclose((uv + pk.KORNIA_OFFSET).numpy(), xy.numpy(), rtol=0, atol=1e-11)
