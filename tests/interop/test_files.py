"""load_any_field / load_any_camera: the field and camera files the ecosystem writes."""

import json
import sys
import zipfile

import numpy as np
import pytest

import pfields as pf
from pfields.interop import load_any_camera, load_any_field
from pfields.interop.perspective2d import prediction_from_field


@pytest.fixture
def cam():
    return pf.Pinhole.from_degrees(24, 16, vfov_deg=70, roll_deg=8, pitch_deg=-12)


@pytest.fixture
def field(cam):
    return pf.perspective_field(cam)


def official(field):
    """Their output arrays, built by hand from pfields' (an independent route from the loader)."""
    gravity = np.transpose(field.up, (2, 0, 1)).astype(np.float32)
    return gravity, np.degrees(field.latitude).astype(np.float32)


def assert_same(got, field, atol):
    np.testing.assert_array_equal(got.valid, field.valid)
    np.testing.assert_allclose(got.up, field.up, atol=atol, rtol=0)
    np.testing.assert_allclose(got.latitude, field.latitude, atol=atol, rtol=0)


def test_interop_is_an_attribute_of_pf():
    assert pf.interop.load_any_field is load_any_field


def test_pfields_files_load_as_with_load_field(tmp_path, field, cam):
    path = pf.save_field(tmp_path / "f.npz", field, camera=cam)
    assert_same(load_any_field(path), pf.load_field(path), atol=0)
    assert load_any_camera(path) == cam


@pytest.mark.parametrize("dtype", [np.float16, np.float32, np.float64])
def test_plain_npz(tmp_path, field, dtype):
    path = tmp_path / "plain.npz"
    np.savez(
        path, up=field.up.astype(dtype), latitude=field.latitude.astype(dtype), other=np.ones(3)
    )
    got = load_any_field(path)
    assert got.dtype == (np.float32 if dtype == np.float16 else dtype)
    assert_same(got, field, atol=1e-3 if dtype == np.float16 else 1e-7)


def test_plain_npz_with_valid_and_foreign_metadata(tmp_path, field):
    valid = field.valid.copy()
    valid[0, :3] = False
    path = tmp_path / "v.npz"
    meta = np.array(json.dumps({"written_by": "someone"}))
    np.savez_compressed(path, up=field.up, latitude=field.latitude, valid=valid, metadata=meta)
    got = load_any_field(path)
    np.testing.assert_array_equal(got.valid, valid)
    assert np.isnan(got.latitude[0, 0])


def test_plain_npz_refusals_name_the_file(tmp_path, field):
    cases = {
        "degrees": ({"up": field.up, "latitude": np.degrees(field.latitude)}, "is it in degrees"),
        "boollat": ({"up": field.up, "latitude": field.valid}, "latitude must hold floats"),
        "chfirst": ({"up": np.moveaxis(field.up, -1, 0), "latitude": field.latitude}, "shape"),
        "intvalid": (
            {"up": field.up, "latitude": field.latitude, "valid": field.valid.astype(np.uint8)},
            "valid must be a bool array",
        ),
        "nothing": (
            {"gravity": field.up, "lat": field.latitude},
            r"missing keys; found \(gravity, lat\)",
        ),
    }
    for name, (arrays, message) in cases.items():
        path = tmp_path / f"{name}.npz"
        np.savez(path, **arrays)
        with pytest.raises(pf.FileFormatError, match=rf"{name}\.npz: .*{message}"):
            load_any_field(path)


def test_other_conventions_are_still_refused(tmp_path, field):
    path = tmp_path / "c.npz"
    meta = np.array(json.dumps({"conventions": "someone-else"}))
    np.savez(path, up=field.up, latitude=field.latitude, valid=field.valid, metadata=meta)
    with pytest.raises(pf.FileFormatError, match="conventions id 'someone-else'"):
        load_any_field(path)


@pytest.mark.parametrize("prefix", ["pred_", "gt_"])
@pytest.mark.parametrize("mode", [None, "deg", "rad"])
def test_official_output_keys(tmp_path, field, prefix, mode):
    gravity, latitude_deg = official(field)
    arrays = {f"{prefix}gravity_original": gravity[None], f"{prefix}latitude": np.zeros((3, 4))}
    if mode == "rad":
        arrays[f"{prefix}latitude_original"] = np.radians(latitude_deg.astype(np.float64))
    else:
        arrays[f"{prefix}latitude_original"] = latitude_deg
    if mode is not None:
        arrays[f"{prefix}latitude_original_mode"] = np.array(mode)
    path = tmp_path / "o.npz"
    np.savez(path, **arrays)
    assert_same(load_any_field(path), field, atol=2e-6)  # float32 degrees


def test_official_round_trip_with_perspective2d(tmp_path, field):
    gravity, latitude_deg = prediction_from_field(field)
    path = tmp_path / "p.npz"
    np.savez(path, pred_gravity_original=gravity, pred_latitude_original=latitude_deg)
    assert_same(load_any_field(path), field, atol=1e-12)


def test_bad_mode_is_refused(tmp_path, field):
    gravity, latitude_deg = official(field)
    path = tmp_path / "m.npz"
    np.savez(
        path,
        pred_gravity_original=gravity,
        pred_latitude_original=latitude_deg,
        pred_latitude_original_mode=np.array("grad"),
    )
    with pytest.raises(pf.FileFormatError, match="must be 'deg' or 'rad'; got 'grad'"):
        load_any_field(path)


def test_members_are_checked_before_they_are_decompressed(tmp_path, field):
    path = tmp_path / "bomb.npz"
    np.savez_compressed(path, up=field.up, latitude=np.zeros((2000, 2000)))  # 32 MB of zeros
    with pytest.raises(pf.FileFormatError, match=r"latitude has shape \(2000, 2000\), which does"):
        load_any_field(path)
    liar = tmp_path / "liar.npz"
    np.savez(liar, up=field.up, latitude=field.latitude)
    with zipfile.ZipFile(liar) as archive:
        members = {n: archive.read(n) for n in archive.namelist()}
    header = members["latitude.npy"]
    members["latitude.npy"] = header.replace(b"(16, 24)", b"(16, 99)")
    with zipfile.ZipFile(liar, "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    with pytest.raises(pf.FileFormatError, match=r"latitude' declares \(16, 99\)"):
        load_any_field(liar)


def test_files_that_are_no_fields(tmp_path):
    text = tmp_path / "a.npz"
    text.write_text("hello")
    with pytest.raises(pf.FileFormatError, match=r"not a readable \.npz field file"):
        load_any_field(text)
    with pytest.raises(pf.FileFormatError, match="not a regular file"):
        load_any_field(tmp_path)
    with pytest.raises(FileNotFoundError):
        load_any_field(tmp_path / "missing.npz")


@pytest.mark.slow  # importing torch
def test_torch_files(tmp_path, field):
    torch = pytest.importorskip("torch")
    gravity, latitude_deg = official(field)
    path = tmp_path / "pred.pt"
    prediction = {
        "pred_gravity_original": torch.from_numpy(gravity),
        "pred_latitude_original": torch.from_numpy(latitude_deg),
        "pred_latitude_original_mode": "deg",
    }
    torch.save([prediction], path)
    assert_same(load_any_field(path), field, atol=2e-6)
    torch.save({"up": torch.tensor(field.up), "latitude": torch.tensor(field.latitude)}, path)
    assert_same(load_any_field(path), field, atol=0)
    torch.save(torch.zeros(3), path)
    with pytest.raises(pf.FileFormatError, match="of a Tensor; a field is a dict"):
        load_any_field(path)
    torch.save({"weights": torch.zeros(3)}, path)
    with pytest.raises(pf.FileFormatError, match=r"found \(weights\)"):
        load_any_field(path)


def test_torch_files_without_torch(tmp_path, monkeypatch):
    path = tmp_path / "pred.pt"
    path.write_bytes(b"\x80\x02" + b"\0" * 20)
    monkeypatch.setitem(sys.modules, "torch", None)
    with pytest.raises(pf.FileFormatError, match=r"pip install 'pfields\[torch\]'"):
        load_any_field(path)


def test_camera_json(tmp_path, cam):
    path = tmp_path / "cam.json"
    path.write_text(json.dumps(pf.dict_from_camera(cam)))
    assert load_any_camera(path) == cam
    cases = {
        "notjson": ("{", "not a JSON camera description"),
        "deep": ("[" * 100_000 + "]" * 100_000, "nested too deep"),
        "nocam": (json.dumps({"model": "nope"}), "nope"),
        "list": ("[1, 2]", "must be a dict with a 'model' key"),
    }
    for name, (text, message) in cases.items():
        bad = tmp_path / f"{name}.json"
        bad.write_text(text)
        with pytest.raises(pf.FileFormatError, match=rf"{name}\.json: .*{message}"):
            load_any_camera(bad)
    big = tmp_path / "big.json"
    big.write_text(" " * (2 << 20))
    with pytest.raises(pf.FileFormatError, match="larger than"):
        load_any_camera(big)
    nocamera = pf.save_field(tmp_path / "f.npz", pf.perspective_field(cam))
    with pytest.raises(pf.FileFormatError, match="stores no camera"):
        load_any_camera(nocamera)
