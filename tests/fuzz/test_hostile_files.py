"""Hostile field files: every one is refused with a FileFormatError naming the file, and
reading stays bounded by the field's own size whatever else the archive holds."""

from __future__ import annotations

import io
import json
import math
import os
import tracemalloc
import zipfile
import zlib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from profiles import fuzz

import pfields as pf
from pfields.conventions import CONVENTIONS_ID
from pfields.limits import ARCHIVE_MAX_MEMBERS, METADATA_MAX_CHARS

CAM = pf.Pinhole.from_fov(32, 24, 1.0, roll=0.2, pitch=0.3)


def npy(array: np.ndarray, *, fortran: bool = False) -> bytes:
    buffer = io.BytesIO()
    np.lib.format.write_array(
        buffer, np.asfortranarray(array) if fortran else array, allow_pickle=True
    )
    return buffer.getvalue()


def members(field: pf.PerspectiveField | None = None, **meta: Any) -> dict[str, bytes]:
    f = pf.perspective_field(CAM) if field is None else field
    metadata = {"conventions": CONVENTIONS_ID, **meta}
    return {
        "up.npy": npy(np.asarray(f.up)),
        "latitude.npy": npy(np.asarray(f.latitude)),
        "valid.npy": npy(np.asarray(f.valid)),
        "metadata.npy": npy(np.array(json.dumps(metadata))),
    }


def archive(path: Path, entries: dict[str, bytes] | list[tuple[str, bytes]], *, deflate=False):
    method = zipfile.ZIP_DEFLATED if deflate else zipfile.ZIP_STORED
    items = entries.items() if isinstance(entries, dict) else entries
    with zipfile.ZipFile(path, "w", method) as z:
        for name, data in items:
            z.writestr(name, data)
    return path


def refused(path: Path, match: str, loaders=(pf.load_field,)) -> None:
    for load in loaders:
        with pytest.raises(pf.FileFormatError, match=match) as info:
            load(path)
        assert str(path) in str(info.value)


# -- the archive ---------------------------------------------------------------------------


def test_a_zip_bomb_beside_the_field_is_never_decompressed(tmp_path, monkeypatch):
    """A 256 MiB member that deflates to 256 KiB is ignored: only the four are opened, and
    the memory of the load is a small multiple of the field's own."""
    squeeze = zlib.compressobj(9, zlib.DEFLATED, -15)
    zeros = bytes(1 << 24)
    compressed = b"".join(squeeze.compress(zeros) for _ in range(16)) + squeeze.flush()
    assert len(compressed) < 1 << 20
    bomb = tmp_path / "bomb.npz"
    _write_with_bomb(bomb, members(), compressed, 16 << 24)
    opened: list[str] = []
    real_open = zipfile.ZipFile.open

    def spy(self, name, *args, **kwargs):
        opened.append(name.filename if isinstance(name, zipfile.ZipInfo) else name)
        return real_open(self, name, *args, **kwargs)

    monkeypatch.setattr(zipfile.ZipFile, "open", spy)
    tracemalloc.start()
    field = pf.load_field(bomb)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    own = field.up.nbytes + field.latitude.nbytes + field.valid.nbytes
    assert sorted(opened) == ["latitude.npy", "metadata.npy", "up.npy", "valid.npy"]
    assert peak < 3 * own + (8 << 20), (peak, own)
    np.testing.assert_array_equal(field.up, pf.perspective_field(CAM).up)
    opened.clear()
    assert pf.load_metadata(bomb)["conventions"] == CONVENTIONS_ID
    assert opened == ["metadata.npy"]
    with zipfile.ZipFile(bomb) as z:  # the bomb is real: 256 MiB declared
        assert z.getinfo("junk.npy").file_size == 16 << 24


def _write_with_bomb(
    path: Path, entries: dict[str, bytes], compressed: bytes, size: int, name: str = "junk.npy"
) -> Path:
    """An archive of ``entries`` plus a deflated member ``name`` that declares ``size`` bytes."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED, allowZip64=True) as z:
        for key, data in entries.items():
            if key != name:
                z.writestr(key, data)
        info = zipfile.ZipInfo(name)
        info.compress_type = zipfile.ZIP_DEFLATED
        info.file_size = size
        info.compress_size = len(compressed)
        info.CRC = zlib.crc32(bytes(0))  # not checked: the member is never read
        info.header_offset = z.fp.tell()
        z.fp.write(info.FileHeader(zip64=size > zipfile.ZIP64_LIMIT))
        z.fp.write(compressed)
        z.filelist.append(info)
        z.NameToInfo[info.filename] = info
        z.start_dir = z.fp.tell()
    return path


def test_a_bomb_inside_a_member_is_refused_before_decompressing(tmp_path):
    """Headers declaring more than MAX_PIXELS, or sizes the archive does not declare."""
    header = _header_only((40000, 40000), "<f8")
    squeeze = zlib.compressobj(9, zlib.DEFLATED, -15)
    stream = squeeze.compress(header + bytes(1 << 20)) + squeeze.flush()
    declared = len(header) + 8 * 40000 * 40000  # 12.8 GB, consistent with the header
    path = _write_with_bomb(tmp_path / "big.npz", members(), stream, declared, "latitude.npy")
    refused(path, "1600000000 values exceed the limit of 268435456")
    entries = members()
    entries["latitude.npy"] = _header_only((24, 32), "<f8")  # the data is missing
    refused(archive(tmp_path / "short.npz", entries), "declares .* bytes but the header")


def _header_only(shape: tuple[int, ...], descr: str) -> bytes:
    buffer = io.BytesIO()
    header = {"descr": descr, "fortran_order": False, "shape": shape}
    np.lib.format.write_array_header_1_0(buffer, header)
    return buffer.getvalue()


def test_too_many_or_repeated_members(tmp_path):
    many = list(members().items()) + [(f"x{i}.npy", b"") for i in range(ARCHIVE_MAX_MEMBERS)]
    refused(
        archive(tmp_path / "many.npz", many),
        f"lists {ARCHIVE_MAX_MEMBERS + 4} members",
        (pf.load_field, pf.load_metadata, pf.load_camera),
    )
    repeated = [*members().items(), ("up.npy", npy(np.zeros((24, 32, 2))))]
    with pytest.warns(UserWarning, match="Duplicate name"):
        path = archive(tmp_path / "twice.npz", repeated)
    refused(path, "appear more than once")


@pytest.mark.parametrize("where", [0.0, 0.1, 0.5, 0.9, 0.999])
def test_truncated_files(tmp_path, where):
    path = pf.save_field(tmp_path / "f.npz", pf.perspective_field(CAM), camera=CAM)
    data = path.read_bytes()
    cut = tmp_path / "cut.npz"
    cut.write_bytes(data[: int(len(data) * where)])
    refused(cut, "not a readable|not a zip|corrupt|truncated", (pf.load_field, pf.load_metadata))


def test_corrupt_data_fails_its_crc(tmp_path):
    path = pf.save_field(tmp_path / "f.npz", pf.perspective_field(CAM))
    data = bytearray(path.read_bytes())
    at = data.find(b"latitude.npy") + 200  # inside the latitude's stored data
    data[at] ^= 0xFF
    path.write_bytes(bytes(data))
    refused(path, "corrupt")


def test_not_a_file(tmp_path):
    (tmp_path / "empty.npz").write_bytes(b"")
    refused(tmp_path / "empty.npz", "not a zip archive")
    (tmp_path / "text.npz").write_text("hello")
    refused(tmp_path / "text.npz", "not a zip archive")
    (tmp_path / "folder.npz").mkdir()
    refused(tmp_path / "folder.npz", "a folder")
    if hasattr(os, "mkfifo"):
        os.mkfifo(tmp_path / "fifo.npz")  # opening it would block: never opened
        refused(tmp_path / "fifo.npz", "not a regular file")
    with pytest.raises(FileNotFoundError):
        pf.load_field(tmp_path / "missing.npz")


# -- the metadata ---------------------------------------------------------------------------


def test_metadata_nested_deep_or_large(tmp_path):
    entries = members()
    entries["metadata.npy"] = npy(
        np.array('{"conventions": 1, "x": ' + "[" * 200_000 + "]" * 200_000 + "}")
    )
    refused(
        archive(tmp_path / "deep.npz", entries),
        "not valid JSON|nested",
        (pf.load_field, pf.load_metadata, pf.load_camera),
    )
    entries = members(x=[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[1]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]])
    refused(archive(tmp_path / "deep33.npz", entries), "nested more than 32 levels")
    header = _header_only((), f"<U{METADATA_MAX_CHARS + 1}")
    squeeze = zlib.compressobj(9, zlib.DEFLATED, -15)
    stream = squeeze.compress(header + bytes(1 << 16)) + squeeze.flush()
    declared = len(header) + 4 * (METADATA_MAX_CHARS + 1)
    path = _write_with_bomb(tmp_path / "large.npz", members(), stream, declared, "metadata.npy")
    refused(path, "characters exceed the limit", (pf.load_field, pf.load_metadata))


UP_UNITS = "unit vector, pixel axes (x right, y down)"  # what save_field writes


def _units(units: Any) -> np.ndarray:
    return np.array(json.dumps({"conventions": CONVENTIONS_ID, "units": units}))


@pytest.mark.parametrize(
    ("metadata", "match"),
    [
        (np.array([json.dumps({"conventions": CONVENTIONS_ID})] * 2), "0-d unicode string"),
        (np.array(b"{}"), "0-d unicode string"),
        (np.array("{not json"), "not valid JSON"),
        (np.array("[1, 2]"), "conventions id"),
        (np.array(json.dumps({"conventions": "perspective2d-degrees"})), "conventions id"),
        (np.array(json.dumps({"conventions": CONVENTIONS_ID, "units": 3})), "units must be"),
        (_units({"up": UP_UNITS, "latitude": "gradians"}), "latitude units must be one of"),
        (_units({"up": "degrees", "latitude": "radians"}), "up must be a 'unit vector"),
        (_units({"latitude": "radians", "valid": "yes"}), "a dict with 'up' and 'latitude'"),
        (_units("radians"), "units must be a dict"),
    ],
)
def test_bad_metadata(tmp_path, metadata, match):
    entries = members()
    entries["metadata.npy"] = npy(metadata)
    refused(archive(tmp_path / "m.npz", entries), match, (pf.load_field, pf.load_metadata))


def test_a_stored_camera_of_another_size_or_invalid(tmp_path):
    other = pf.Pinhole.from_fov(10, 10, 1.0)
    path = archive(tmp_path / "other.npz", members(camera=pf.dict_from_camera(other)))
    refused(path, "stored camera is 10×10 but the field is 32×24", (pf.load_field, pf.load_camera))
    broken = {**pf.dict_from_camera(CAM), "fx": math.nan}
    path = archive(tmp_path / "nan.npz", members(camera=broken))
    refused(path, "stored camera is not valid: fx must be finite", (pf.load_field, pf.load_camera))
    path = archive(tmp_path / "junk.npz", members(camera={"model": "nope"}))
    refused(path, "unknown camera model", (pf.load_field, pf.load_camera))


# -- the arrays -----------------------------------------------------------------------------


def _with(name: str, array: np.ndarray, **kw: Any) -> dict[str, bytes]:
    entries = members()
    entries[f"{name}.npy"] = npy(array, **kw)
    return entries


@pytest.mark.parametrize(
    ("name", "array", "match"),
    [
        ("latitude", np.zeros((24, 32), bool), "latitude: must be float32 or float64; got bool"),
        ("latitude", np.zeros((24, 32), np.int64), "must be float32 or float64; got int64"),
        ("latitude", np.zeros((24, 32), np.float16), "must be float32 or float64; got float16"),
        ("latitude", np.zeros((24, 32), np.complex128), "must be float32 or float64"),
        ("latitude", np.zeros((24, 32), object), "never loads pickles"),
        ("up", np.zeros((24, 32, 2), np.float32), "must have the latitude's dtype"),
        ("up", np.zeros((24, 32, 3)), r"must have shape \(24, 32, 2\)"),
        ("valid", np.ones((24, 32)), "valid: must be bool"),
        ("valid", np.ones((24, 31), bool), "valid: must be bool of shape"),
        ("valid", np.full((24, 32), 2, np.uint8).view(bool), "bytes other than 0 and 1"),
        ("latitude", np.full((24, 32), 2.0), r"latitude must lie in \[-π/2, π/2\]"),
        ("latitude", np.full((24, 32), np.nan), "must be finite where valid"),
        ("up", np.zeros((24, 32, 2)), "must be non-zero where valid"),
    ],
)
def test_arrays_that_are_not_a_field(tmp_path, name, array, match):
    refused(archive(tmp_path / "a.npz", _with(name, array)), match)


def test_pickles_are_never_loaded(tmp_path):
    class Boom:
        def __reduce__(self):
            return (os.system, ("echo pwned > pwned.txt",))

    entries = _with("latitude", np.array([Boom()] * 768, dtype=object).reshape(24, 32))
    refused(archive(tmp_path / "p.npz", entries), "never loads pickles")
    assert not Path("pwned.txt").exists()


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_fortran_order_and_big_endian_are_the_same_numbers(tmp_path, dtype):
    field = pf.perspective_field(CAM, dtype=dtype)
    entries = members()
    entries["up.npy"] = npy(np.asarray(field.up).astype(np.dtype(dtype).newbyteorder(">")))
    entries["latitude.npy"] = npy(np.asarray(field.latitude).astype(np.dtype(dtype)), fortran=True)
    entries["valid.npy"] = npy(np.asarray(field.valid), fortran=True)
    same = pf.load_field(archive(tmp_path / "f.npz", entries, deflate=True))
    assert same.dtype == dtype
    np.testing.assert_array_equal(same.up, field.up)
    np.testing.assert_array_equal(same.latitude, field.latitude)
    np.testing.assert_array_equal(same.valid, field.valid)


def test_invalid_pixels_and_unnormalised_vectors_are_cleaned_not_refused(tmp_path):
    """Invalid pixels' numbers are ignored (stored as NaN); non-unit vectors renormalised."""
    field = pf.perspective_field(CAM)
    valid = np.asarray(field.valid).copy()
    valid[0] = False
    entries = members()
    entries["up.npy"] = npy(np.asarray(field.up) * 3.0)
    entries["valid.npy"] = npy(valid)
    same = pf.load_field(archive(tmp_path / "f.npz", entries))
    assert np.isnan(same.up[0]).all()
    assert np.isnan(same.latitude[0]).all()
    np.testing.assert_allclose(same.up[1:], field.up[1:], atol=1e-15)


# -- bytes mutated at random -----------------------------------------------------------------

GOOD: list[bytes] = []


def _good() -> bytes:
    if not GOOD:
        buffer = io.BytesIO()
        small = pf.perspective_field(pf.Pinhole.from_fov(3, 2, 1.0))
        path = Path(os.environ.get("TMPDIR", "/tmp")) / f"pfields-fuzz-{os.getpid()}.npz"
        pf.save_field(path, small, camera=pf.Pinhole.from_fov(3, 2, 1.0), metadata={"a": [1]})
        buffer.write(path.read_bytes())
        path.unlink()
        GOOD.append(buffer.getvalue())
    return GOOD[0]


@st.composite
def mutations(draw: st.DrawFn) -> bytes:
    data = bytearray(_good())
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["flip", "set", "cut", "insert", "delete"]))
        if not data:
            kind = "insert"
        at = draw(st.integers(0, max(0, len(data) - 1)))
        if kind == "flip":
            data[at] ^= 1 << draw(st.integers(0, 7))
        elif kind == "set":
            data[at] = draw(st.sampled_from([0x00, 0xFF, 0x7F, 0x80, ord("["), ord("9")]))
        elif kind == "cut":
            del data[at:]
        elif kind == "insert":
            data[at:at] = draw(st.binary(min_size=1, max_size=16))
        else:
            del data[at : at + draw(st.integers(1, 16))]
    return bytes(data)


@fuzz(ci=40, deep=3000)
@given(data=mutations())
def test_mutated_files_are_refused_or_read_as_valid_fields(data, fuzz_files):
    path = fuzz_files.root / "mutated.npz"
    path.write_bytes(data)
    from pfields.interop import load_any_camera, load_any_field

    for load in (pf.load_field, pf.load_metadata, pf.load_camera, load_any_field, load_any_camera):
        try:
            out = load(path)
        except pf.FileFormatError as error:
            message = str(error)
            assert str(path) in message
            continue
        if isinstance(out, pf.PerspectiveField):
            from harness import field_problems

            assert field_problems(out) == []
