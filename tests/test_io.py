import json

import numpy as np
import pytest

import pfields as pf
from pfields.conventions import CONVENTIONS_ID


@pytest.fixture
def cam():
    return pf.UnifiedSpherical(32, 24, 12.0, 12.0, 16.0, 12.0, 1.4, roll=0.2, pitch=0.3)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_round_trip_with_camera_and_metadata(tmp_path, cam, dtype):
    field = pf.perspective_field(cam, dtype=dtype)
    assert not field.valid.all()  # the fisheye's disc leaves invalid corners
    path = pf.save_field(tmp_path / "f", field, camera=cam, metadata={"scene": 3})
    assert path.name == "f.npz"
    same = pf.load_field(path)
    assert same.dtype == dtype
    np.testing.assert_array_equal(same.valid, field.valid)
    np.testing.assert_array_equal(same.up, field.up)
    np.testing.assert_array_equal(same.latitude, field.latitude)
    assert pf.load_camera(path) == cam
    meta = pf.load_metadata(path)
    assert meta["conventions"] == CONVENTIONS_ID
    assert meta["units"]["latitude"] == "radians"
    assert meta["pfields_version"] == pf.__version__
    assert meta["user"] == {"scene": 3}


def test_camera_is_optional(tmp_path, cam):
    path = pf.save_field(tmp_path / "f.npz", pf.perspective_field(cam))
    assert pf.load_camera(path) is None


def write(path, **arrays):
    np.savez(path, **arrays)
    return path


def good_arrays(cam):
    field = pf.perspective_field(cam)
    meta = json.dumps({"conventions": CONVENTIONS_ID})
    return {
        "up": field.up,
        "latitude": field.latitude,
        "valid": field.valid,
        "metadata": np.array(meta),
    }


def test_missing_keys_are_named(tmp_path, cam):
    arrays = good_arrays(cam)
    del arrays["valid"]
    with pytest.raises(pf.FileFormatError, match=r"missing keys \['valid'\]"):
        pf.load_field(write(tmp_path / "f.npz", **arrays))


def test_other_conventions_are_refused(tmp_path, cam):
    arrays = good_arrays(cam)
    arrays["metadata"] = np.array(json.dumps({"conventions": "perspective2d-degrees"}))
    with pytest.raises(pf.FileFormatError, match="conventions id 'perspective2d-degrees'"):
        pf.load_field(write(tmp_path / "f.npz", **arrays))


def test_bad_shapes_and_files_are_reported_with_the_path(tmp_path, cam):
    arrays = good_arrays(cam)
    arrays["latitude"] = arrays["latitude"][:-1]
    path = write(tmp_path / "f.npz", **arrays)
    with pytest.raises(pf.FileFormatError, match=r"f\.npz: latitude must have shape"):
        pf.load_field(path)
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip")
    with pytest.raises(pf.FileFormatError, match=r"junk\.npz: not a readable"):
        pf.load_field(junk)
    arrays = good_arrays(cam)
    arrays["metadata"] = np.array("{not json")
    with pytest.raises(pf.FileFormatError, match="not valid JSON"):
        pf.load_field(write(tmp_path / "g.npz", **arrays))


def test_save_rejects_non_fields(tmp_path):
    with pytest.raises(TypeError, match="PerspectiveField"):
        pf.save_field(tmp_path / "x.npz", np.zeros((2, 2)))
    field = pf.perspective_field(pf.Pinhole.from_degrees(4, 4, vfov_deg=60))
    with pytest.raises(ValueError, match="JSON"):
        pf.save_field(tmp_path / "x.npz", field, metadata={"bad": object()})
