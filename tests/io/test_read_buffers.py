"""``read_field`` into reused ``Buffers``: the same fields as ``load_field``, no new arrays."""

from __future__ import annotations

import json

import numpy as np
import pytest

import pfields as pf
from pfields.io.fields import Buffers, read_field


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_buffers_are_refilled_with_the_next_field(tmp_path, dtype, same):
    cameras = [pf.Pinhole.from_degrees(40, 30, vfov_deg=60, roll_deg=r) for r in (0, 10, -25)]
    paths = [pf.save_field(tmp_path / f"{k}.npz", pf.perspective_field(c, dtype=dtype))
             for k, c in enumerate(cameras)]  # fmt: skip
    buffers = Buffers()
    pointers = set()
    for path in paths:
        field = read_field(path, buffers)
        assert same(field, pf.load_field(path))
        assert not field.up.flags.writeable
        pointers.add((field.up.ctypes.data, field.latitude.ctypes.data, field.valid.ctypes.data))
    assert len(pointers) == 1  # the same three arrays, filled again


def test_other_shapes_dtypes_and_fields_that_need_the_constructor(tmp_path, same):
    buffers = Buffers()
    small = pf.perspective_field(pf.Pinhole.from_degrees(8, 6, vfov_deg=60))
    big = pf.perspective_field(pf.Pinhole.from_degrees(16, 12, vfov_deg=60), dtype=np.float32)
    # not unit to rounding: the constructor renormalises (into the reused array, or not)
    raw = tmp_path / "raw.npz"
    up = np.asarray(small.up) * 1.001
    meta = np.array(json.dumps({"conventions": pf.conventions.CONVENTIONS_ID}))
    np.savez(raw, up=up, latitude=small.latitude, valid=small.valid, metadata=meta)
    for field in (small, big, small):
        path = pf.save_field(tmp_path / "f.npz", field)
        assert same(read_field(path, buffers), field)
        assert same(read_field(raw, buffers), pf.load_field(raw))


def test_a_failed_read_leaves_the_next_one_right(tmp_path, same):
    buffers = Buffers()
    field = pf.perspective_field(pf.Pinhole.from_degrees(30, 20, vfov_deg=60))
    good = pf.save_field(tmp_path / "good.npz", field)
    bad = tmp_path / "bad.npz"
    data = bytearray(good.read_bytes())
    data[data.index(b"up.npy") + 300] ^= 0x10  # a bit of up's data: the CRC fails
    bad.write_bytes(bytes(data))
    read_field(good, buffers)
    with pytest.raises(pf.errors.FileFormatError, match="CRC"):
        read_field(bad, buffers)
    assert same(read_field(good, buffers), field)
