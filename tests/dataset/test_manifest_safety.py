"""Reading a dataset whose manifest or files were tampered with (issue 26).

Paths stay inside the dataset's folder, every entry is checked, and a record's image, field
and camera must agree in size: each failure is a pfields error naming the manifest line and
key, never a bare ``TypeError``, ``RecursionError`` or ``IndexError``, never a file outside.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

import pfields as pf
from pfields import dataset as ds

CONFIG = ds.DatasetConfig(views_per_panorama=2, width=24, height=16)


@pytest.fixture(scope="module")
def made(tmp_path_factory) -> Path:
    src = tmp_path_factory.mktemp("src")
    pf.write_image(src / "room.png", pf.synthetic_panorama(128, 64, seed=0))
    out = tmp_path_factory.mktemp("made") / "set"
    ds.generate(CONFIG, src, out, progress=False)
    return out


@pytest.fixture
def copy(made, tmp_path) -> Path:
    out = tmp_path / "set"
    shutil.copytree(made, out)
    return out


def edit_line(out: Path, number: int, change) -> None:
    manifest = out / ds.MANIFEST
    lines = manifest.read_text().splitlines()
    record = json.loads(lines[number - 1])
    change(record)
    lines[number - 1] = json.dumps(record)
    manifest.write_text("\n".join(lines) + "\n")


def set_key(key, value):
    def change(record):
        record[key] = value

    return change


OUTSIDE = [
    "../outside.png",
    "images/../../outside.png",
    "/etc/hostname",
    "http://example.com/x.png",
    "s3://bucket/x.png",
    "file:///etc/hostname",
    "c:/windows/x.png",
    "images//room_0000.png",
    "./images/room_0000.png",
    "images\\room_0000.png",
    "images/room_0000.png\0.txt",
    "",
]


@pytest.mark.parametrize("key", ["image", "field"])
@pytest.mark.parametrize("value", OUTSIDE, ids=repr)
def test_names_outside_the_dataset_are_refused_naming_line_and_key(copy, key, value):
    (copy.parent / "outside.png").write_bytes((copy / "images" / "room_0000.png").read_bytes())
    edit_line(copy, 2, set_key(key, value))
    views = ds.open(copy)
    assert views[0].name == "room_0000"  # other lines are unaffected
    with pytest.raises(pf.FileFormatError, match=rf"manifest\.jsonl line 2, key '{key}': "):
        views[1]


WRONG = [
    (key, value)
    for key in ("image", "field", "name", "yaw", "camera", "width")
    for value in (3, 2.5, True, ["images/a.png"], {"a": 1}, None)
    if (key, value) not in [("field", None), ("yaw", 3), ("yaw", 2.5)]  # valid entries
]


@pytest.mark.parametrize(("key", "value"), WRONG, ids=repr)
def test_entries_of_the_wrong_type_are_format_errors(copy, key, value):
    edit_line(copy, 1, set_key(key, value))
    with pytest.raises(pf.FileFormatError, match=rf"line 1(, key '{key}'| must be a manifest)"):
        ds.open(copy)[0]


@pytest.mark.parametrize(
    "text",
    ['{"a": ' * 200_000 + "1" + "}" * 200_000, "[" * 100_000, "[1, 2]", '"a"', "null", "{"],
    ids=["deep dict", "deep list", "a list", "a string", "null", "truncated"],
)
def test_lines_that_are_no_record_are_format_errors(copy, text):
    manifest = copy / ds.MANIFEST
    manifest.write_text(text + "\n" + manifest.read_text())
    views = ds.open(copy)
    with pytest.raises(pf.FileFormatError, match=r"line 1 "):
        views[0]
    assert views[1].name == "room_0000"


def test_a_camera_that_is_no_camera_names_its_line(copy):
    edit_line(copy, 1, lambda r: r["camera"].update(fx=-1.0))
    with pytest.raises(pf.FileFormatError, match=r"line 1, key 'camera': not a valid camera"):
        ds.open(copy)[0]


def test_an_index_past_the_end_is_an_invalid_index_error(copy):
    views = ds.open(copy)
    for index in (2, -3, 10**30):
        with pytest.raises(pf.InvalidIndexError, match=r"index must lie in \[-2, 1\]"):
            views[index]
    assert views[-2].name == "room_0000"


def test_a_symlink_leaving_the_dataset_is_refused(copy, tmp_path):
    secret = tmp_path / "secret.png"
    secret.write_bytes((copy / "images" / "room_0001.png").read_bytes())
    (copy / "images" / "room_0001.png").unlink()
    os.symlink(secret, copy / "images" / "room_0001.png")
    with pytest.raises(pf.FileFormatError, match=r"line 2, key 'image': .* leaves the dataset"):
        ds.open(copy)[1]
    os.symlink(copy / "fields", copy / "elsewhere")  # inside: allowed
    edit_line(copy, 1, set_key("field", "elsewhere/room_0000.npz"))
    assert ds.open(copy)[0].field.shape == (16, 24)
    shutil.copytree(copy / "fields", tmp_path / "other")
    os.symlink(tmp_path / "other", copy / "out")  # a folder link to outside
    edit_line(copy, 1, set_key("field", "out/room_0000.npz"))
    with pytest.raises(pf.FileFormatError, match=r"line 1, key 'field': .* leaves the dataset"):
        ds.open(copy)[0]


def test_files_of_another_size_than_the_camera_are_refused_on_read(copy):
    swap = pf.Pinhole.from_fov(64, 48, 1.0)
    pf.write_image(copy / "images" / "room_0000.png", np.zeros((48, 64, 3), np.uint8))
    pf.save_field(copy / "fields" / "room_0001.npz", pf.perspective_field(swap), camera=swap)
    views = ds.open(copy)
    with pytest.raises(pf.FileFormatError, match=r"line 1, key 'image': .* is 64×48 but the"):
        _ = views[0].image
    assert views[0].field.shape == (16, 24)
    with pytest.raises(pf.FileFormatError, match=r"line 2, key 'field': .* is 64×48 but the"):
        _ = views[1].field
    assert views[1].image.shape[:2] == (16, 24)


def test_swapped_files_of_the_same_size_are_read_as_they_are(copy):
    """Sizes are what a reader can check; the content of two views of one size is not."""
    images = copy / "images"
    a, b = (images / "room_0000.png").read_bytes(), (images / "room_0001.png").read_bytes()
    (images / "room_0000.png").write_bytes(b)
    (images / "room_0001.png").write_bytes(a)
    np.testing.assert_array_equal(ds.open(copy)[0].image, pf.read_image(images / "room_0000.png"))


def test_a_record_size_disagreeing_with_its_camera_is_refused(copy):
    edit_line(copy, 1, set_key("width", 64))
    with pytest.raises(pf.FileFormatError, match=r"line 1, key 'width': 64 is not the camera"):
        ds.open(copy)[0]


def test_settings_that_are_no_settings_are_format_errors(copy):
    (copy / "dataset.json").write_text("[1, 2]")
    with pytest.raises(pf.FileFormatError, match="not a settings object"):
        ds.open(copy)
    (copy / "dataset.json").write_text('{"field_dtype": "float16"}')
    with pytest.raises(pf.FileFormatError, match="field_dtype must be one of"):
        ds.open(copy)
