"""Hostile ``.npy`` headers in field files: negative shapes and invalid code points (issue 26).

Each is a ``FileFormatError`` naming the file and the member, never a bare ``ValueError``
or ``SystemError``, and ``pfields draw`` reports it as bad input (exit 2).
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

import pfields as pf
from pfields.cli import main
from pfields.conventions import CONVENTIONS_ID

CAM = pf.Pinhole.from_fov(6, 4, 1.0)


def header(descr: str, shape: tuple[int, ...]) -> bytes:
    """A version 1.0 ``.npy`` header declaring anything (numpy's writer refuses these)."""
    text = f"{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape!r}, }}"
    text += " " * (-(10 + len(text) + 1) % 64) + "\n"
    return b"\x93NUMPY\x01\x00" + len(text).to_bytes(2, "little") + text.encode("latin1")


def npy(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.lib.format.write_array(buffer, array)
    return buffer.getvalue()


def good_members() -> dict[str, bytes]:
    field = pf.perspective_field(CAM)
    meta = json.dumps({"conventions": CONVENTIONS_ID, "camera": pf.dict_from_camera(CAM)})
    return {
        "up.npy": npy(field.up),
        "latitude.npy": npy(field.latitude),
        "valid.npy": npy(field.valid),
        "metadata.npy": npy(np.array(meta)),
    }


def write(path: Path, members: dict[str, bytes]) -> Path:
    with zipfile.ZipFile(path, "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    return path


#: Shapes with a negative size; those whose product is ≥ 0 carry data of that size, so the
#: declared member size matches the header and only the shape check stands in the way.
NEGATIVE = [(-1,), (-2, -3), (4, -1, -6), (-4, 6), (0, -1)]
DESCR = {"latitude": "<f8", "up": "<f8", "valid": "|b1", "metadata": "<U8"}
ITEMSIZE = {"latitude": 8, "up": 8, "valid": 1, "metadata": 32}


@pytest.mark.parametrize("member", sorted(DESCR))
@pytest.mark.parametrize("shape", NEGATIVE, ids=str)
def test_negative_shapes_are_refused_by_every_reader(tmp_path, member, shape):
    members = good_members()
    count = max(int(np.prod(shape)), 0)
    members[f"{member}.npy"] = header(DESCR[member], shape) + b"\0" * (count * ITEMSIZE[member])
    path = write(tmp_path / "hostile.npz", members)
    readers = {  # the readers that read the member's header
        "metadata": (pf.load_field, pf.load_metadata, pf.load_camera),
        "latitude": (pf.load_field, pf.load_camera),
    }.get(member, (pf.load_field,))
    for read in readers:
        with pytest.raises(pf.FileFormatError, match=rf"^{path}: {member}: .*sizes must be ≥ 0"):
            read(path)


@pytest.mark.parametrize("point", [0x110000, 0xD800_0000, 0xFFFFFFFF])
@pytest.mark.parametrize("order", ["<", ">"])
def test_metadata_with_an_invalid_code_point_is_a_format_error(tmp_path, point, order):
    members = good_members()
    data = point.to_bytes(4, "little" if order == "<" else "big")
    members["metadata.npy"] = header(f"{order}U1", ()) + data
    path = write(tmp_path / "hostile.npz", members)
    for read in (pf.load_field, pf.load_metadata, pf.load_camera):
        with pytest.raises(pf.FileFormatError, match=rf"^{path}: metadata: .*invalid code point"):
            read(path)


def test_the_largest_code_point_is_still_text(tmp_path):
    """U+10FFFF is a code point: the metadata is then refused as JSON, not as text."""
    members = good_members()
    members["metadata.npy"] = header("<U1", ()) + (0x10FFFF).to_bytes(4, "little")
    path = write(tmp_path / "odd.npz", members)
    with pytest.raises(pf.FileFormatError, match="not valid JSON"):
        pf.load_field(path)


def test_pfields_draw_reports_a_hostile_header_as_bad_input(tmp_path, capsys):
    members = good_members()
    members["latitude.npy"] = header("<f8", (-2, -3)) + b"\0" * 48
    path = write(tmp_path / "hostile.npz", members)
    pf.write_image(tmp_path / "photo.png", np.zeros((4, 6, 3), np.uint8))
    out = tmp_path / "overlay.png"
    assert main(["draw", str(tmp_path / "photo.png"), str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "internal error" not in err
    assert "sizes must be ≥ 0" in err
    assert not out.exists()


def test_camera_descriptions_nested_too_deep_are_refused():
    description = pf.dict_from_camera(CAM)
    for _ in range(2000):
        description = {"model": "warped", "base": description, "homography": np.eye(3).tolist()}
    with pytest.raises(pf.InvalidInputError, match="nest at most 64 cameras deep"):
        pf.camera_from_dict(description)
    deep = {"model": "pinhole"}
    for _ in range(2000):
        deep = {"model": deep}
    with pytest.raises(pf.InvalidInputError, match="unknown camera model dict"):
        pf.camera_from_dict(deep)


def test_cameras_nested_within_the_limit_round_trip():
    camera: pf.Camera = CAM
    for k in range(63):
        camera = pf.cameras.Warped(camera, np.diag([1.0 + k / 100, 1.0, 1.0]), 6, 4)
    assert pf.camera_from_dict(pf.dict_from_camera(camera)) == camera
