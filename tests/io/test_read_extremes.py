"""The conforming check's ranges gathered while reading (``_archive.Extremes``).

They must decide as the check's own passes over the arrays decide: the same smallest and
largest latitude and ``x·x + y·y`` (NaN when any is NaN), over fields of several chunks
and over reads that stop inside a value (short reads).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import pfields as pf
from pfields.io import _archive as io_archive


def read(path, short: int | None = None):
    with io_archive.Archive(path) as archive:
        if short is not None:  # readinto returns at most `short` bytes a call
            real = archive.handle.readinto
            archive.handle.readinto = lambda b: real(memoryview(b)[:short])  # type: ignore
        ranges = io_archive.Extremes(squares=False), io_archive.Extremes(squares=True)
        lat = archive.read("latitude", *archive.header("latitude"), None, ranges[0])
        up = archive.read("up", *archive.header("up"), None, ranges[1])
        valid = archive.read("valid", *archive.header("valid"))
    return {"up": up, "latitude": lat, "valid": valid}, ranges


def same_number(a, b):
    return (np.isnan(a) and np.isnan(b)) or a == b


@settings(max_examples=40, deadline=None)
@given(
    dtype=st.sampled_from([np.float32, np.float64]),
    kind=st.sampled_from(["none", "edge", "scale", "nan_up", "nan_lat", "big_lat", "inf"]),
    where=st.floats(0, 1),
    short=st.sampled_from([None, 777, 4096 + 3]),
    seed=st.integers(0, 9),
)
def test_ranges_decide_as_the_passes(tmp_path_factory, dtype, kind, where, short, seed):
    rng = np.random.default_rng(seed)
    h, w = 130, 300  # float64 up: 624 KB, three chunks and a part
    angle = rng.uniform(-np.pi, np.pi, (h, w))
    up = np.stack([np.cos(angle), np.sin(angle)], -1).astype(dtype)
    lat = rng.uniform(-1.5, 1.5, (h, w)).astype(dtype)
    i = np.unravel_index(min(h * w - 1, int(where * h * w)), (h, w))
    if kind == "edge":
        up[i] *= 1 + 12 * np.finfo(dtype).eps  # x·x + y·y ≈ 1 + 24 eps: over the bound
    elif kind == "scale":
        up[i] *= 1.5
    elif kind == "nan_up":
        up[i][1] = np.nan
    elif kind == "nan_lat":
        lat[i] = np.nan
    elif kind == "big_lat":
        lat[i] = np.nextafter(dtype(np.pi / 2), dtype(4))
    elif kind == "inf":
        up[i] = (np.inf, 0.0)
    path = tmp_path_factory.mktemp("f") / "f.npz"
    meta = np.array(json.dumps({"conventions": pf.conventions.CONVENTIONS_ID}))
    np.savez(path, up=up, latitude=lat, valid=np.ones((h, w), bool), metadata=meta)
    arrays, (lat_range, squares_range) = read(path, short)
    low, high = lat_range.result()
    assert same_number(low, lat.min())
    assert same_number(high, lat.max())
    squares = up[..., 0] * up[..., 0] + up[..., 1] * up[..., 1]  # the constructor's rounding
    low, high = squares_range.result()
    assert same_number(low, squares.min())
    assert same_number(high, squares.max())
    fast = io_archive.conforming_field(arrays, lat_range.result(), squares_range.result())
    assert (fast is None) == (io_archive.conforming_field(arrays) is None)
    assert (fast is None) == (kind != "none")


def test_no_range_without_every_value(tmp_path):
    ranges = io_archive.Extremes(squares=True)
    assert ranges.result() is None  # never bound (a deflated or byte-swapped member)
    field = pf.perspective_field(pf.Pinhole.from_degrees(40, 30, vfov_deg=60))
    path = pf.save_field(tmp_path / "f.npz", field, compress=True)
    _, (lat_range, squares_range) = read(path)
    assert lat_range.result() is None
    assert squares_range.result() is None
    assert pf.load_field(path).latitude.tobytes() == field.latitude.tobytes()


@pytest.mark.parametrize("unit", ["radians", "degrees"])
def test_degrees_are_checked_after_the_conversion(tmp_path, unit):
    lat = np.full((4, 5), 80.0 if unit == "degrees" else 1.4)
    up = np.zeros((4, 5, 2))
    up[..., 1] = -1
    meta = np.array(json.dumps({"conventions": pf.conventions.CONVENTIONS_ID,
                                "units": {"latitude": unit}}))  # fmt: skip
    path = tmp_path / "f.npz"
    np.savez(path, up=up, latitude=lat, valid=np.ones((4, 5), bool), metadata=meta)
    field = pf.load_field(path)
    expected = np.radians(80.0) if unit == "degrees" else 1.4
    np.testing.assert_allclose(field.latitude, expected, rtol=1e-15)
