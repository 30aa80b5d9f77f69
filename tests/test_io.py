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
    with pytest.raises(pf.FileFormatError, match=r"f\.npz: up: must have shape \(23, 32, 2\)"):
        pf.load_field(path)
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip")
    with pytest.raises(pf.FileFormatError, match=r"junk\.npz: not a readable"):
        pf.load_field(junk)
    arrays = good_arrays(cam)
    arrays["metadata"] = np.array("{not json")
    with pytest.raises(pf.FileFormatError, match="not valid JSON"):
        pf.load_field(write(tmp_path / "g.npz", **arrays))


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize(
    "make",
    [
        lambda cam: pf.perspective_at(cam, [3.5, 2.5]),  # one point: shape ()
        lambda cam: pf.perspective_at(cam, [[3.5, 2.5]]),  # (1,)
        lambda cam: pf.perspective_at(cam, np.zeros((0, 2))),  # no point
        lambda cam: pf.perspective_field(cam)[::2, ::-3],  # a strided view
        lambda cam: pf.perspective_field(cam)[..., 5],  # a column: (H,)
        lambda cam: pf.PerspectiveField(  # a batch (B, H, W)
            np.stack([pf.perspective_field(cam).up] * 2),
            np.stack([pf.perspective_field(cam).latitude] * 2),
        ),
    ],
    ids=["point", "one", "none", "view", "column", "batch"],
)
def test_every_field_pfields_makes_round_trips(tmp_path, cam, make, dtype):
    field = make(cam).astype(dtype)
    for compress in (False, True):
        path = pf.save_field(tmp_path / f"f{compress}.npz", field, compress=compress)
        same = pf.load_field(path)
        assert same.shape == field.shape
        assert same.dtype == field.dtype
        np.testing.assert_array_equal(same.up, field.up)
        np.testing.assert_array_equal(same.latitude, field.latitude)
        np.testing.assert_array_equal(same.valid, field.valid)


def test_a_camera_belongs_to_a_field_of_its_size(tmp_path, cam):
    field = pf.perspective_field(cam)
    with pytest.raises(pf.InvalidInputError, match="camera is 32×24 but the field is 16×24"):
        pf.save_field(tmp_path / "f.npz", field[:, :16], camera=cam)
    points = pf.perspective_at(cam, [[1.5, 2.5], [3.5, 4.5]])
    path = pf.save_field(tmp_path / "p.npz", points, camera=cam)  # points: any camera
    assert pf.load_camera(path) == cam
    batch = pf.PerspectiveField(np.stack([field.up] * 3), np.stack([field.latitude] * 3))
    path = pf.save_field(tmp_path / "b.npz", batch, camera=cam)  # (B, H, W): the last two
    assert pf.load_camera(path) == cam


def test_save_refuses_what_load_would_refuse(tmp_path, cam):
    field = pf.perspective_field(cam)
    deep: dict = {}
    leaf = deep
    for _ in range(40):
        leaf["a"] = {}
        leaf = leaf["a"]
    with pytest.raises(pf.InvalidInputError, match="nested more than 32 levels"):
        pf.save_field(tmp_path / "f.npz", field, metadata=deep)
    with pytest.raises(pf.InvalidInputError, match="at most 1048576 characters"):
        pf.save_field(tmp_path / "f.npz", field, metadata={"x": "y" * (1 << 20)})
    loop: list = []
    loop.append(loop)
    with pytest.raises(pf.InvalidInputError, match=r"nested|JSON"):
        pf.save_field(tmp_path / "f.npz", field, metadata={"loop": loop})
    with pytest.raises(pf.InvalidTypeError, match="metadata must be a dict"):
        pf.save_field(tmp_path / "f.npz", field, metadata=[1, 2])
    with pytest.raises(pf.InvalidInputError, match="non-empty path"):
        pf.save_field("", field)
    with pytest.raises(pf.InvalidTypeError, match="path"):
        pf.save_field(None, field)


def test_degrees_are_honoured_and_unknown_units_refused(tmp_path, cam):
    arrays = good_arrays(cam)
    meta = {"conventions": CONVENTIONS_ID, "units": {"latitude": "degrees"}}
    arrays["metadata"] = np.array(json.dumps(meta))
    arrays["latitude"] = np.degrees(arrays["latitude"])
    field = pf.load_field(write(tmp_path / "deg.npz", **arrays))
    np.testing.assert_allclose(field.latitude, pf.perspective_field(cam).latitude, atol=1e-15)
    for units, match in [
        ({"latitude": "gradians"}, "latitude units must be one of"),
        ({"up": "degrees"}, "up must be a 'unit vector"),
        ({"valid": "yes"}, "units must be a dict with 'up' and 'latitude'"),
        ("radians", "units must be a dict"),
    ]:
        arrays["metadata"] = np.array(json.dumps({"conventions": CONVENTIONS_ID, "units": units}))
        with pytest.raises(pf.FileFormatError, match=match):
            pf.load_field(write(tmp_path / "u.npz", **arrays))
        with pytest.raises(pf.FileFormatError, match=match):
            pf.load_metadata(tmp_path / "u.npz")


def test_save_rejects_non_fields(tmp_path):
    with pytest.raises(TypeError, match="PerspectiveField"):
        pf.save_field(tmp_path / "x.npz", np.zeros((2, 2)))
    field = pf.perspective_field(pf.Pinhole.from_degrees(4, 4, vfov_deg=60))
    with pytest.raises(ValueError, match="JSON"):
        pf.save_field(tmp_path / "x.npz", field, metadata={"bad": object()})
