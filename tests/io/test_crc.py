"""``pfields._crc``: ISA-L's CRC-32 (``pfields[fast]``) is zlib's, and zlib's is the fallback."""

from __future__ import annotations

import sys
import zlib

import numpy as np
import pytest

import pfields as pf
from pfields import _crc


@pytest.fixture
def fresh_choice(monkeypatch):
    """The implementation chosen again in this test, and again after it."""
    _crc.implementation.cache_clear()
    yield monkeypatch
    _crc.implementation.cache_clear()


def buffers():
    rng = np.random.default_rng(7)
    data = rng.bytes(3 << 20)
    yield b""
    yield b"\x00"
    yield b"\xff"
    yield bytes(1000)  # zeros
    yield b"\xff" * 4099
    for n in (1, 2, 3, 7, 15, 16, 17, 63, 64, 65, 255, 4097, 65537):
        yield data[:n]
    view = memoryview(data)
    for start in (1, 3, 5, 7, 13):  # unaligned starts and lengths
        yield view[start : start + (1 << 20) + start]
    yield view  # 3 MiB
    yield np.arange(12345, dtype=np.float64).data  # a NumPy buffer, as the reader passes


def test_isal_is_the_same_crc_as_zlib():
    isal_zlib = pytest.importorskip("isal.isal_zlib")
    for data in buffers():
        for start in (0, 1, 0xDEADBEEF, 0xFFFFFFFF):
            assert isal_zlib.crc32(data, start) == zlib.crc32(data, start)


def test_crc32_continues_like_zlib(fresh_choice):
    data = np.random.default_rng(1).bytes(1 << 20)
    crc = 0
    for k in range(0, len(data), 4097):
        crc = _crc.crc32(data[k : k + 4097], crc)
    assert crc == zlib.crc32(data)
    for data in buffers():
        assert _crc.crc32(data, 12345) == zlib.crc32(data, 12345)


def test_isal_is_chosen_when_installed(fresh_choice):
    isal_zlib = pytest.importorskip("isal.isal_zlib")
    fresh_choice.delenv(_crc.ENV, raising=False)
    assert _crc.implementation() is isal_zlib.crc32


@pytest.mark.parametrize("how", ["missing", "switched off"])
def test_zlib_is_the_fallback(fresh_choice, tmp_path, how):
    if how == "missing":
        fresh_choice.setitem(sys.modules, "isal.isal_zlib", None)  # import raises ImportError
        fresh_choice.setitem(sys.modules, "isal", None)
    else:
        fresh_choice.setenv(_crc.ENV, "zlib")
    assert _crc.implementation() is zlib.crc32
    # and a field file is read, its CRC still checked
    field = pf.perspective_field(pf.Pinhole.from_degrees(40, 30, vfov_deg=50))
    path = pf.save_field(tmp_path / "f.npz", field)
    assert np.array_equal(pf.load_field(path).latitude, field.latitude)
    data = bytearray(path.read_bytes())
    at = data.index(b"latitude.npy")
    data[at + 400] ^= 0x01  # one bit of the latitude's stored bytes
    path.write_bytes(bytes(data))
    with pytest.raises(pf.errors.FileFormatError, match="CRC"):
        pf.load_field(path)
