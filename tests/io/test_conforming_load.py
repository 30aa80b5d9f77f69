"""``load_field``'s fast path: a conforming file is wrapped as is, anything else constructed.

The fast path must give exactly what the constructor gives, for every file: the same
arrays bit for bit, or the same refusal.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import pfields as pf
from pfields.io import _archive as io_archive


def constructed(up, lat, valid):
    try:
        return pf.PerspectiveField(up, lat, valid)
    except pf.PFieldsError as error:
        return type(error)


def loaded(tmp_path, up, lat, valid):
    path = tmp_path / "f.npz"
    meta = np.array(json.dumps({"conventions": pf.conventions.CONVENTIONS_ID}))
    np.savez(path, up=up, latitude=lat, valid=valid, metadata=meta)
    try:
        return pf.load_field(path)
    except pf.PFieldsError as error:
        return type(error)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize(
    "camera",
    [
        pf.Pinhole.from_degrees(40, 30, vfov_deg=60, roll_deg=5, pitch_deg=89.9),
        pf.UnifiedSpherical.from_fov(40, 30, 3.0, xi=1.5),  # a disc: invalid corners
        pf.Equirectangular.panorama(40, 20),  # latitudes up to ±π/2 (rounded in float32)
    ],
)
def test_fields_pfields_writes_take_the_fast_path(tmp_path, camera, dtype, monkeypatch, same):
    field = pf.perspective_field(camera, dtype=dtype)
    path = pf.save_field(tmp_path / "f.npz", field)

    def no_constructor(*args, **kwargs):
        raise AssertionError("the constructor ran on a conforming file")

    monkeypatch.setattr(io_archive, "PerspectiveField", type("P", (), {
        "__init__": no_constructor, "unchecked": staticmethod(pf.PerspectiveField.unchecked)
    }))  # fmt: skip
    out = pf.load_field(path)
    assert same(out, field)
    assert not out.up.flags.writeable


def perturbations():
    return st.sampled_from(
        [
            "none",
            "scale",
            "tiny",
            "edge",
            "nan_valid",
            "value_invalid",
            "inf",
            "big_lat",
            "deg",
            "zero",
            "nan_up",
        ]
    )


@settings(max_examples=60, deadline=None)
@given(
    kind=perturbations(),
    dtype=st.sampled_from([np.float32, np.float64]),
    seed=st.integers(0, 99),
    all_valid=st.booleans(),  # the fast path's two routes: every pixel valid, or not
)
def test_any_file_loads_as_the_constructor_builds_it(
    tmp_path_factory, same, kind, dtype, seed, all_valid
):
    rng = np.random.default_rng(seed)
    h, w = 5, 7
    angle = rng.uniform(-np.pi, np.pi, (h, w))
    up = np.stack([np.cos(angle), np.sin(angle)], -1).astype(dtype)
    lat = rng.uniform(-np.pi / 2, np.pi / 2, (h, w)).astype(dtype)
    valid = np.ones((h, w), bool) if all_valid else rng.random((h, w)) < 0.8
    up[~valid] = np.nan
    lat[~valid] = np.nan
    i = tuple(np.argwhere(valid)[0])
    j = tuple(np.argwhere(~valid)[0]) if (~valid).any() else i
    if kind == "scale":
        up[i] *= 1.5  # renormalised by the constructor
    elif kind == "tiny":
        up[i] *= 1 + 3 * np.finfo(dtype).eps  # within the constructor's tolerance
    elif kind == "edge":
        up[i] *= 1 + 7 * np.finfo(dtype).eps  # kept by the constructor, not by the fast path
    elif kind == "nan_up":
        up[i][1] = np.nan  # one component only
    elif kind == "nan_valid":
        lat[i] = np.nan
    elif kind == "value_invalid" and j != i:
        up[j] = (0.0, -1.0)
        lat[j] = 0.1
    elif kind == "inf":
        up[i] = (np.inf, 0.0)
    elif kind == "big_lat":
        lat[i] = np.nextafter(dtype(np.pi / 2), dtype(4))  # one ulp over: clipped
    elif kind == "deg":
        lat[i] = 45.0
    elif kind == "zero":
        up[i] = 0.0
    tmp = tmp_path_factory.mktemp("f")
    expected, got = constructed(up, lat, valid), loaded(tmp, up, lat, valid)
    if isinstance(expected, type):  # the constructor refuses: the file is refused
        assert got is pf.FileFormatError
    else:
        assert same(got, expected)
    if kind in ("scale", "nan_valid", "inf", "big_lat", "deg", "zero", "nan_up"):
        assert io_archive.conforming_field({"up": up, "latitude": lat, "valid": valid}) is None
