"""Fields, metrics and field files of batches and of any array library, item by item.

Every batch result is compared with the scalar path of each item (plain cameras, NumPy
fields); torch results with the NumPy ones. Pinhole and unified batches (the models ported
to the array API on every branch).
"""

from __future__ import annotations

import copy
import json
import math
import pickle

import numpy as np
import pytest

import pfields as pf
from pfields.errors import FileFormatError, InvalidInputError, InvalidTypeError

from .conftest import HEIGHT, WIDTH, cameras_of

MODELS = ("pinhole", "unified")


@pytest.fixture
def torch():  # type: ignore[no-untyped-def]
    return pytest.importorskip("torch")


def f64(torch):  # type: ignore[no-untyped-def]
    return torch.empty(0, dtype=torch.float64)


def perturbed(cams: list[pf.Camera], seed: int = 1) -> list[pf.Camera]:
    """The cameras with roll, pitch changed by up to 3°: a "prediction" of each."""
    rng = np.random.default_rng(seed)
    return [
        c.replace(roll=c.roll + rng.uniform(-0.05, 0.05), pitch=c.pitch + rng.uniform(-0.05, 0.05))
        for c in cams
    ]


def assert_same_field(a: pf.PerspectiveField, b: pf.PerspectiveField, atol: float = 0.0) -> None:
    """Equal validity; equal values where valid (to ``atol``), NaN elsewhere; as NumPy."""
    a, b = a.to_numpy(), b.to_numpy()
    assert a.shape == b.shape
    np.testing.assert_array_equal(a.valid, b.valid)
    np.testing.assert_allclose(a.up, b.up, rtol=0, atol=atol)  # NaN == NaN here
    np.testing.assert_allclose(a.latitude, b.latitude, rtol=0, atol=atol)


# -- the field type on torch ------------------------------------------------------------


def random_field_arrays(shape=(3, 5, 4), seed=0):
    rng = np.random.default_rng(seed)
    up = rng.normal(size=(*shape, 2)) * rng.uniform(0.2, 5.0, size=(*shape, 1))
    latitude = rng.uniform(-1.5, 1.5, size=shape)
    valid = rng.uniform(size=shape) > 0.2
    up[~valid] = np.nan
    latitude[~valid] = np.nan
    return up, latitude, valid


@pytest.mark.parametrize("dtype", ["float32", "float64"])
@pytest.mark.parametrize("give_valid", [False, True])
def test_a_torch_field_holds_what_the_numpy_constructor_makes(torch, dtype, give_valid):
    up, latitude, valid = random_field_arrays()
    up, latitude = up.astype(dtype), latitude.astype(dtype)
    mask = valid if give_valid else None
    expected = pf.PerspectiveField(up, latitude, mask)
    tmask = None if mask is None else torch.from_numpy(mask)
    field = pf.PerspectiveField(torch.from_numpy(up), torch.from_numpy(latitude), tmask)
    assert isinstance(field.up, torch.Tensor)
    assert isinstance(field.valid, torch.Tensor)
    assert field.dtype == getattr(torch, dtype)
    assert field.shape == (3, 5, 4)
    assert (field.height, field.width) == (5, 4)
    assert str(field.device) == "cpu"
    eps = float(np.finfo(dtype).eps)
    assert_same_field(field, expected, atol=4 * eps)
    norm = torch.linalg.vector_norm(field.up[field.valid], dim=-1)
    assert float((norm - 1).abs().max()) <= 4 * eps
    assert "library=torch" in repr(field)
    assert f"valid={int(valid.sum())}/60" in repr(field)


def test_a_torch_field_keeps_the_graph_and_invalid_pixels_get_no_gradient(torch):
    up, latitude, valid = random_field_arrays(seed=1)
    tu = torch.tensor(np.where(valid[..., None], up, 1.0), requires_grad=True)
    tl = torch.tensor(np.where(valid, latitude, 0.0), requires_grad=True)
    field = pf.PerspectiveField(tu, tl, torch.from_numpy(valid))
    weights = torch.from_numpy(np.random.default_rng(2).normal(size=up.shape))
    loss = (torch.where(field.valid[..., None], field.up, 0.0) * weights).sum()
    loss = loss + torch.where(field.valid, field.latitude, 0.0).sum()
    loss.backward()
    assert torch.isfinite(tu.grad).all()
    assert torch.isfinite(tl.grad).all()
    assert (tu.grad[torch.from_numpy(~valid)] == 0).all()
    assert (tl.grad[torch.from_numpy(~valid)] == 0).all()
    assert (tl.grad[torch.from_numpy(valid)] == 1).all()

    def unit(u):  # the normalisation of valid vectors, against numerical derivatives
        f = pf.PerspectiveField(u, torch.zeros(u.shape[:-1], dtype=u.dtype))
        return f.up

    sample = torch.tensor(up[valid][:6], requires_grad=True)
    assert torch.autograd.gradcheck(unit, (sample,), eps=1e-6, atol=1e-8)


def test_the_torch_constructor_names_what_is_wrong(torch):
    up, latitude, _ = random_field_arrays(seed=3)
    up, latitude = np.nan_to_num(up, nan=1.0), np.nan_to_num(latitude)
    tu, tl = torch.from_numpy(up), torch.from_numpy(latitude)
    with pytest.raises(InvalidTypeError, match="latitude must be an array of the library"):
        pf.PerspectiveField(tu, latitude)
    with pytest.raises(InvalidTypeError, match="up must be an array of the library"):
        pf.PerspectiveField(up, tl)
    with pytest.raises(InvalidTypeError, match="valid must be a bool array"):
        pf.PerspectiveField(tu, tl, torch.ones(tl.shape, dtype=torch.int64))
    with pytest.raises(InvalidTypeError, match="float32 or float64"):
        pf.PerspectiveField(tu.to(torch.int64), tl)
    with pytest.raises(InvalidInputError, match="dtype of up"):
        pf.PerspectiveField(tu, tl.to(torch.float32))
    with pytest.raises(InvalidInputError, match="latitude must have shape"):
        pf.PerspectiveField(tu, tl[0])
    with pytest.raises(InvalidInputError, match="RGB"):
        pf.PerspectiveField(torch.zeros((2, 2, 3), dtype=torch.float64), tl[0, :2, :2])
    with pytest.raises(InvalidInputError, match=r"in degrees"):
        pf.PerspectiveField(tu, tl * 90)
    zero = tu.clone()
    zero[1, 2, 3] = 0.0
    with pytest.raises(InvalidInputError, match=r"non-zero.*index \(1, 2, 3\)"):
        pf.PerspectiveField(zero, tl)
    bad = tl.clone()
    bad[2, 0, 1] = math.inf
    with pytest.raises(InvalidInputError, match=r"finite.*index \(2, 0, 1\)"):
        pf.PerspectiveField(tu, bad, torch.ones(tl.shape, dtype=torch.bool))
    with pytest.raises(InvalidTypeError, match="copy must be a bool"):
        pf.PerspectiveField(tu, tl, copy=1)


def test_torch_fields_index_cast_and_copy_to_numpy(torch):
    cams = cameras_of("unified", 3)
    field = pf.perspective_field(pf.stack(cams, like=f64(torch)))
    for i, cam in enumerate(cams):
        assert_same_field(field[i], pf.perspective_field(cam), atol=1e-9)
    part = field[1, 2:5, ::3]
    assert isinstance(part.up, torch.Tensor)
    assert_same_field(part, field.to_numpy()[1, 2:5, ::3])
    single = field.astype("float32")
    assert single.dtype == torch.float32
    assert isinstance(single.up, torch.Tensor)
    assert field.astype(torch.float32).dtype == torch.float32
    back = single.astype(np.float64)
    assert back.dtype == torch.float64
    norm = torch.linalg.vector_norm(back.up[back.valid], dim=-1)
    assert float((norm - 1).abs().max()) <= 4e-16  # renormalised in float64
    assert_same_field(back, field, atol=1e-7)
    host = field.to_numpy()
    assert isinstance(host.up, np.ndarray)
    assert not host.up.flags.writeable
    assert host.to_numpy() is host
    with pytest.raises(InvalidInputError, match="float32 or float64"):
        field.astype(torch.int32)


def test_fields_pickle_and_copy_whole(torch):
    cams = cameras_of("pinhole", 2)
    for like in (None, f64(torch)):
        field = pf.perspective_field(pf.stack(cams, like=like))
        for back in (pickle.loads(pickle.dumps(field)), copy.deepcopy(field), copy.copy(field)):
            assert type(back.up) is type(field.up)
            assert_same_field(back, field)
    back = pickle.loads(pickle.dumps(pf.perspective_field(cams[0])))
    assert not back.up.flags.writeable  # NumPy arrays stay read-only


@pytest.mark.parametrize("model", MODELS)
def test_the_dtype_of_a_batch_field_is_the_one_asked(torch, model):
    cams = cameras_of(model, 2)
    for like, names in ((None, (np.float32, "float32")), (f64(torch), (torch.float32, "float32"))):
        batch = pf.stack(cams, like=like)
        full = pf.perspective_field(batch)
        for name in names:
            single = pf.perspective_field(batch, dtype=name)
            assert single.dtype == (np.float32 if like is None else torch.float32)
            assert_same_field(single, full, atol=1e-7)  # float64 values, rounded once
    t32 = pf.stack(cams, like=torch.empty(0, dtype=torch.float32))
    assert pf.perspective_field(t32, dtype="float64").dtype == torch.float64


# -- perspective_at of batches ----------------------------------------------------------


@pytest.mark.parametrize("model", MODELS)
def test_perspective_at_of_a_batch_is_each_cameras(model):
    cams = cameras_of(model, 4)
    batch = pf.stack(cams)
    rng = np.random.default_rng(4)
    xy = rng.uniform(-2, [WIDTH + 2, HEIGHT + 2], size=(4, 7, 2))
    xy[0, 0] = np.nan  # an undefined point stays undefined
    field = pf.perspective_at(batch, xy)
    assert field.shape == (4, 7)
    for i, cam in enumerate(cams):
        assert_same_field(field[i], pf.perspective_at(cam, xy[i]), atol=1e-12)
    assert not bool(field.valid[0, 0])
    shared = pf.perspective_at(batch, xy[:1])  # (1, N, 2): the same points for every camera
    for i, cam in enumerate(cams):
        assert_same_field(shared[i], pf.perspective_at(cam, xy[0]), atol=1e-12)
    with pytest.raises(InvalidInputError):
        pf.perspective_at(batch, xy[:3])


@pytest.mark.parametrize("model", MODELS)
def test_perspective_at_of_a_torch_batch_is_each_cameras(torch, model):
    cams = cameras_of(model, 3)
    batch = pf.stack(cams, like=f64(torch))
    xy = np.random.default_rng(5).uniform(0, [WIDTH, HEIGHT], size=(3, 6, 2))
    field = pf.perspective_at(batch, torch.from_numpy(xy))
    assert isinstance(field.up, torch.Tensor)
    assert field.shape == (3, 6)
    for i, cam in enumerate(cams):
        assert_same_field(field[i], pf.perspective_at(cam, xy[i]), atol=1e-9)
    from_numpy = pf.perspective_at(batch, xy)  # NumPy points: the batch's library
    assert isinstance(from_numpy.latitude, torch.Tensor)
    assert_same_field(from_numpy, field)


# -- metrics per item -------------------------------------------------------------------


def fields_of(model: str, n: int = 4, like=None):  # type: ignore[no-untyped-def]
    cams = cameras_of(model, n)
    preds = perturbed(cams)
    gt = pf.perspective_field(pf.stack(cams, like=like))
    pred = pf.perspective_field(pf.stack(preds, like=like))
    singles = [
        (pf.perspective_field(p), pf.perspective_field(c)) for p, c in zip(preds, cams, strict=True)
    ]
    return pred, gt, singles


def some_masks(n: int) -> np.ndarray:
    rng = np.random.default_rng(6)
    mask = rng.uniform(size=(n, HEIGHT, WIDTH)) > 0.3
    mask[:, 0, 0] = True  # at least one pixel each
    return mask


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("up_weight", [0.5, 0.2])
def test_apfd_per_item_is_the_apfd_of_each_item(model, up_weight):
    pred, gt, singles = fields_of(model)
    per_item = pf.apfd(pred, gt, up_weight=up_weight, per_item=True)
    assert per_item.shape == (4,)
    assert per_item.dtype == np.float64
    expected = [pf.apfd(p, g, up_weight=up_weight) for p, g in singles]
    np.testing.assert_allclose(per_item, expected, rtol=1e-12, atol=0)
    assert len(set(per_item.tolist())) == 4  # the items differ: no item was repeated
    mask = some_masks(4)
    masked = pf.apfd(pred, gt, mask=mask, up_weight=up_weight, per_item=True)
    expected = [
        pf.apfd(p, g, mask=m, up_weight=up_weight) for (p, g), m in zip(singles, mask, strict=True)
    ]
    np.testing.assert_allclose(masked, expected, rtol=1e-12, atol=0)
    # Without per_item the batch pools its pixels: the count-weighted mean of the items.
    counts = [int((p.valid & g.valid).sum()) for p, g in singles]
    pooled = np.dot(counts, [pf.apfd(p, g, up_weight=up_weight) for p, g in singles])
    assert pf.apfd(pred, gt, up_weight=up_weight) == pytest.approx(pooled / sum(counts), rel=1e-12)


@pytest.mark.parametrize("model", MODELS)
def test_apfd_and_field_errors_of_torch_fields_are_the_numpy_ones(torch, model):
    pred, gt, singles = fields_of(model, 3, like=f64(torch))
    assert isinstance(pred.up, torch.Tensor)
    mask = some_masks(3)
    expected = [pf.apfd(p, g, mask=m) for (p, g), m in zip(singles, mask, strict=True)]
    for given in (mask, torch.from_numpy(mask)):
        per_item = pf.apfd(pred, gt, mask=given, per_item=True)
        assert isinstance(per_item, torch.Tensor)
        assert per_item.dtype == torch.float64
        assert per_item.shape == (3,)
        np.testing.assert_allclose(per_item.numpy(), expected, rtol=1e-9, atol=1e-12)
        host = pf.apfd(pred.to_numpy(), gt.to_numpy(), mask=mask, per_item=True)
        np.testing.assert_allclose(per_item.numpy(), host, rtol=1e-13, atol=0)
    pooled = pf.apfd(pred, gt, up_weight=0.7)
    assert isinstance(pooled, torch.Tensor)
    assert pooled.shape == ()
    assert float(pooled) == pytest.approx(
        pf.apfd(pred.to_numpy(), gt.to_numpy(), up_weight=0.7), rel=1e-13
    )
    summaries = pf.field_errors(pred, gt, per_item=True)
    for summary, (p, g) in zip(summaries, singles, strict=True):
        one = pf.field_errors(p, g)
        assert summary.pixel_count == one.pixel_count
        for key in ("up_mean_deg", "up_median_deg", "latitude_mean_deg", "latitude_median_deg"):
            assert getattr(summary, key) == pytest.approx(getattr(one, key), rel=1e-9, abs=1e-10)


@pytest.mark.parametrize("model", MODELS)
def test_field_errors_per_item_are_each_items(model):
    pred, gt, singles = fields_of(model, 3)
    mask = some_masks(3)
    summaries = pf.field_errors(pred, gt, mask=mask, threshold_deg=2, per_item=True)
    assert isinstance(summaries, list)
    assert len(summaries) == 3
    for i, (summary, (p, g), m) in enumerate(zip(summaries, singles, mask, strict=True)):
        item = pf.field_errors(pred[i], gt[i], mask=m, threshold_deg=2)
        assert summary.as_dict() == item.as_dict()  # the item's own summary, exactly
        np.testing.assert_array_equal(summary.up_errors, item.up_errors)
        # ... and that of the scalar cameras' fields (the batch's field is theirs to 1e-9)
        one = pf.field_errors(p, g, mask=m, threshold_deg=2)
        for key, value in one.as_dict().items():
            assert summary.as_dict()[key] == pytest.approx(value, rel=1e-9, abs=1e-10)
        np.testing.assert_allclose(summary.latitude_errors, one.latitude_errors, atol=1e-11)
    assert pf.aggregate(summaries).images == 3


def test_per_item_errors_name_the_item():
    pred, gt, _ = fields_of("pinhole", 3)
    mask = some_masks(3)
    mask[1] = False
    with pytest.raises(InvalidInputError, match="item 1 of the batch: no pixel"):
        pf.apfd(pred, gt, mask=mask, per_item=True)
    with pytest.raises(InvalidInputError, match="item 1 of the batch"):
        pf.field_errors(pred, gt, mask=mask, per_item=True)
    with pytest.raises(InvalidInputError, match="mask"):
        pf.apfd(pred, gt, mask=mask[:2], per_item=True)
    point = pf.PerspectiveField(np.array([0.0, -1.0]), np.array(0.1))
    with pytest.raises(InvalidInputError, match="leading item axis"):
        pf.apfd(point, point, per_item=True)
    with pytest.raises(InvalidTypeError, match="per_item"):
        pf.apfd(pred, gt, per_item="yes")


@pytest.mark.parametrize("model", MODELS)
def test_per_pixel_errors_of_torch_fields_are_the_numpy_ones_and_differentiable(torch, model):
    pred, gt, _ = fields_of(model, 3, like=f64(torch))
    hp, hg = pred.to_numpy(), gt.to_numpy()
    for function in (pf.up_error, pf.latitude_error):
        out = function(pred, gt)
        assert isinstance(out, torch.Tensor)
        np.testing.assert_allclose(out.numpy(), function(hp, hg), rtol=0, atol=1e-12)
    out = pf.pfd(pred, gt, up_weight=0.3)
    np.testing.assert_allclose(out.numpy(), pf.pfd(hp, hg, up_weight=0.3), rtol=0, atol=1e-12)
    with pytest.raises(InvalidInputError, match="one library"):
        pf.pfd(pred, hg)

    # A training loss: pfd of a field built from tensors, against numerical derivatives.
    rng = np.random.default_rng(7)
    up = torch.tensor(rng.normal(size=(5, 2)), requires_grad=True)
    latitude = torch.tensor(rng.uniform(-1, 1, size=5), requires_grad=True)
    target = pf.PerspectiveField(
        torch.tensor(rng.normal(size=(5, 2))), torch.tensor(rng.uniform(-1, 1, size=5))
    )

    def loss(u, lat):
        return pf.pfd(pf.PerspectiveField(u, lat), target).sum()

    assert torch.autograd.gradcheck(loss, (up, latitude), eps=1e-6, atol=1e-8)
    invalid = pf.PerspectiveField(up, latitude, torch.tensor([True, False, True, True, True]))
    value = pf.pfd(invalid, target)
    assert bool(torch.isnan(value[1]))
    assert not bool(torch.isnan(value[[0, 2, 3, 4]]).any())
    value[[0, 2, 3, 4]].sum().backward()
    assert torch.isfinite(up.grad).all()
    assert (up.grad[1] == 0).all()


def test_apfd_of_float32_torch_fields_is_computed_in_float64(torch):
    pred, gt, _ = fields_of("unified", 3, like=torch.empty(0, dtype=torch.float32))
    assert pred.dtype == torch.float32
    per_item = pf.apfd(pred, gt, per_item=True)
    assert per_item.dtype == torch.float64
    host = pf.apfd(pred.to_numpy(), gt.to_numpy(), per_item=True)  # NumPy: float64 too
    np.testing.assert_allclose(per_item.numpy(), host, rtol=1e-13, atol=0)


def test_apfd_of_torch_fields_is_a_differentiable_loss_per_image(torch):
    rng = np.random.default_rng(8)
    target = pf.PerspectiveField(
        torch.tensor(rng.normal(size=(2, 3, 4, 2))), torch.tensor(rng.uniform(-1, 1, (2, 3, 4)))
    )
    valid = torch.from_numpy(rng.uniform(size=(2, 3, 4)) > 0.3)
    up = torch.tensor(rng.normal(size=(2, 3, 4, 2)), requires_grad=True)
    latitude = torch.tensor(rng.uniform(-1, 1, (2, 3, 4)), requires_grad=True)
    mask = rng.uniform(size=(2, 3, 4)) > 0.2

    def loss(u, lat):
        return pf.apfd(pf.PerspectiveField(u, lat, valid), target, mask=mask, per_item=True)

    assert torch.autograd.gradcheck(loss, (up, latitude), eps=1e-6, atol=1e-8)
    loss(up, latitude).sum().backward()
    unused = ~(valid.numpy() & mask)
    assert (latitude.grad[torch.from_numpy(unused)] == 0).all()
    assert torch.isfinite(up.grad).all()
    empty = valid.clone()
    empty[1] = False
    with pytest.raises(InvalidInputError, match="item 1 of the batch: no pixel"):
        pf.apfd(pf.PerspectiveField(up, latitude, empty), target, per_item=True)
    with pytest.raises(InvalidInputError, match="no pixel"):
        pf.apfd(pf.PerspectiveField(up, latitude, empty & False), target)
    with pytest.raises(InvalidInputError, match="mask must have shape"):
        pf.apfd(target, target, mask=mask[0], per_item=True)


# -- field files and camera dicts of batches --------------------------------------------


@pytest.mark.parametrize("model", MODELS)
def test_a_batch_saves_and_loads_exactly_with_its_cameras(tmp_path, model):
    cams = cameras_of(model, 3)
    batch = pf.stack(cams)
    field = pf.perspective_field(batch)
    path = pf.save_field(tmp_path / "batch", field, camera=batch, metadata={"split": "val"})
    loaded = pf.load_field(path)
    assert_same_field(loaded, field)
    assert loaded.dtype == field.dtype
    camera = pf.load_camera(path)
    assert camera is not None
    assert camera.batch_shape == (3,)
    assert list(camera) == cams  # every item exactly
    assert pf.load_metadata(path)["user"] == {"split": "val"}
    with pytest.raises(InvalidInputError, match="batch of 3 cameras"):
        pf.save_field(tmp_path / "bad", field[:2], camera=batch)
    with pytest.raises(InvalidInputError, match="batch of 3 cameras"):
        pf.save_field(tmp_path / "bad", field[0], camera=batch)


def test_a_torch_batch_saves_from_its_host_copy(tmp_path, torch):
    cams = cameras_of("unified", 2)
    batch = pf.stack(cams, like=torch.empty(0, dtype=torch.float32))
    field = pf.perspective_field(batch)
    path = pf.save_field(tmp_path / "torch.npz", field, camera=batch)
    loaded = pf.load_field(path)
    assert isinstance(loaded.up, np.ndarray)
    assert loaded.dtype == np.float32
    assert_same_field(loaded, field)
    camera = pf.load_camera(path)
    assert isinstance(camera.fx, np.ndarray)
    assert camera.fx.dtype == np.float64
    for name in ("fx", "fy", "cx", "cy", "xi", "roll", "pitch"):
        np.testing.assert_array_equal(getattr(camera, name), getattr(batch, name).numpy())


def test_a_single_camera_file_in_the_old_format_still_loads(tmp_path):
    # Written by hand as pfields 0.x wrote single-camera files (no batch in sight).
    camera = {
        "model": "pinhole", "width": 4, "height": 3, "fx": 3.5, "fy": 3.5,
        "cx": 2.0, "cy": 1.5, "roll": 0.1, "pitch": -0.2,
    }  # fmt: skip
    meta = {
        "conventions": pf.conventions.CONVENTIONS_ID,
        "units": {"up": "unit vector, pixel axes (x right, y down)", "latitude": "radians"},
        "pfields_version": "0.1.0",
        "camera": camera,
    }
    expected = pf.perspective_field(pf.Pinhole(4, 3, 3.5, 3.5, 2.0, 1.5, roll=0.1, pitch=-0.2))
    path = tmp_path / "old.npz"
    np.savez(
        path,
        up=np.asarray(expected.up),
        latitude=np.asarray(expected.latitude),
        valid=np.asarray(expected.valid),
        metadata=np.array(json.dumps(meta)),
    )
    assert_same_field(pf.load_field(path), expected)
    loaded = pf.load_camera(path)
    assert loaded == pf.Pinhole(4, 3, 3.5, 3.5, 2.0, 1.5, roll=0.1, pitch=-0.2)
    assert loaded.batch_shape == ()
    assert isinstance(loaded.fx, float)


def test_a_file_whose_batch_does_not_match_its_field_is_refused(tmp_path):
    batch = pf.stack(cameras_of("pinhole", 3))
    field = pf.perspective_field(batch)[:2]
    meta = {
        "conventions": pf.conventions.CONVENTIONS_ID,
        "units": {"up": "unit vector, pixel axes (x right, y down)", "latitude": "radians"},
        "camera": pf.dict_from_camera(batch),
    }
    path = tmp_path / "mismatch.npz"
    np.savez(
        path, up=field.up, latitude=field.latitude, valid=field.valid,
        metadata=np.array(json.dumps(meta)),
    )  # fmt: skip
    with pytest.raises(FileFormatError, match="batch of 3 cameras"):
        pf.load_camera(path)


@pytest.mark.parametrize("model", MODELS)
def test_the_dict_of_a_batch_is_json_and_gives_the_batch_back(model, torch):
    cams = cameras_of(model, 3)
    for like in (None, f64(torch)):
        batch = pf.stack(cams, like=like)
        data = json.loads(json.dumps(pf.dict_from_camera(batch)))
        back = pf.camera_from_dict(data)
        assert back.batch_shape == (3,)
        assert back.xp is pf.stack(cams).xp
        assert list(back) == cams
    assert pf.camera_from_dict(pf.dict_from_camera(cams[0])) == cams[0]
    data = pf.dict_from_camera(pf.stack(cams))
    data["roll"] = [0.1, "high", 0.2]
    with pytest.raises(InvalidInputError, match="roll must be a list of numbers"):
        pf.camera_from_dict(data)


def test_numpy_only_operations_refuse_a_torch_field_naming_to_numpy():
    torch = pytest.importorskip("torch")
    cam = pf.Pinhole.from_degrees(16, 12, vfov_deg=60, roll_deg=3)
    field = pf.perspective_field(pf.stack([cam], like=torch.empty(0, dtype=torch.float64)))[0]
    for call in (
        lambda: pf.calibrate(field),
        lambda: pf.horizon_from_field(field),
        lambda: pf.viz.draw_field(None, field),
    ):
        with pytest.raises(pf.InvalidTypeError, match=r"torch arrays — pass field\.to_numpy\(\)"):
            call()
    assert pf.calibrate(field.to_numpy()).success
