"""Field files' stored members, read straight into the arrays with their CRC-32 checked.

``_Archive.read`` reads a stored member (``np.savez``'s) from the file itself rather than
through ``zipfile``; these check that it reads exactly what ``zipfile`` reads, and refuses
every byte that differs from what the archive's CRC-32 says — in the data and in the
``.npy`` header — whatever the archive's layout (zip64 extra fields, other members first,
compressed members beside stored ones).
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest

import pfields as pf
from pfields.io import _archive as io_archive

CAM = pf.Pinhole.from_degrees(48, 36, vfov_deg=60, roll_deg=7, pitch_deg=-11)


def zipfile_arrays(path: Path) -> dict[str, np.ndarray]:
    """The members as NumPy reads them (``zipfile``, its own CRC check)."""
    with np.load(path) as data:
        return {k: data[k] for k in ("up", "latitude", "valid")}


def read_arrays(path: Path) -> dict[str, np.ndarray]:
    with io_archive.Archive(path) as archive:
        return {k: archive.read(k, *archive.header(k)) for k in ("latitude", "up", "valid")}


def rewrite(path: Path, target: Path, *, deflate: frozenset[str] = frozenset(), first: str = ""):
    """The archive's members written again: some deflated, one moved first, zip64 extras."""
    with zipfile.ZipFile(path) as z:
        entries = {i.filename: z.read(i) for i in z.infolist()}
    with zipfile.ZipFile(target, "w") as z:
        for name in sorted(entries, key=lambda n: n != first):
            info = zipfile.ZipInfo(name)
            info.compress_type = zipfile.ZIP_DEFLATED if name in deflate else zipfile.ZIP_STORED
            with z.open(info, "w", force_zip64=True) as out:
                out.write(entries[name])
    return target


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_stored_members_read_as_zipfile_reads_them(tmp_path, dtype):
    path = pf.save_field(tmp_path / "f.npz", pf.perspective_field(CAM, dtype=dtype))
    expected = zipfile_arrays(path)
    variants = [
        path,
        rewrite(path, tmp_path / "zip64.npz"),
        rewrite(path, tmp_path / "meta_first.npz", first="metadata.npy"),
        rewrite(path, tmp_path / "mixed.npz", deflate=frozenset({"up.npy"})),
        pf.save_field(tmp_path / "z.npz", pf.perspective_field(CAM, dtype=dtype), compress=True),
    ]
    for variant in variants:
        got = read_arrays(variant)
        for key, value in expected.items():
            assert got[key].dtype == value.dtype
            assert np.array_equal(got[key], value, equal_nan=True), (variant.name, key)
        assert np.array_equal(pf.load_field(variant).up, expected["up"])


def _flip(path: Path, member: str, offset_in_member: int) -> None:
    """Change one byte of a stored member, ``offset_in_member`` bytes into its data."""
    with zipfile.ZipFile(path) as z:
        info = z.getinfo(member)
    data = bytearray(path.read_bytes())
    local = info.header_offset
    begin = local + 30 + int.from_bytes(data[local + 26 : local + 28], "little")
    begin += int.from_bytes(data[local + 28 : local + 30], "little")
    at = begin + offset_in_member
    data[at] = ord("\t") if data[at] == ord(" ") else data[at] ^ 0x01
    path.write_bytes(bytes(data))


@pytest.mark.parametrize("member", ["up.npy", "latitude.npy", "valid.npy"])
@pytest.mark.parametrize("where", ["first", "last", "header"])
def test_one_changed_byte_fails_the_crc(tmp_path, member, where):
    path = pf.save_field(tmp_path / "f.npz", pf.perspective_field(CAM))
    with zipfile.ZipFile(path) as z:
        size = z.getinfo(member).file_size
        with z.open(member) as handle:
            assert np.lib.format.read_magic(handle) == (1, 0)
            np.lib.format.read_array_header_1_0(handle)
            start = handle.tell()
    if where == "header":  # a padding space of the .npy header: it still parses
        raw = zipfile.ZipFile(path).read(member)[:start]
        offset = raw.rindex(b" ")
    else:
        offset = start if where == "first" else size - 1
    _flip(path, member, offset)
    with pytest.raises(pf.FileFormatError, match=r"(?i)crc-32") as info:
        pf.load_field(path)
    assert str(path) in str(info.value)
    assert member.removesuffix(".npy") in str(info.value)
