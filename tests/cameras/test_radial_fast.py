"""The radial models' NumPy fast pieces against the generic (array-API) kernels they replace.

``_grid_lift(r²)`` is the float32 grid path's in-place lift of the closed-form models
(division, EUCM, double sphere): it must give ``_lift(r)``'s ``cos θ``, ``g`` and ``h``
wherever ``_lift`` calls the pixel valid, in float64 to rounding and in float32 as
float32. ``fill_invalid`` writes NaN exactly at the invalid pixels.
"""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import pfields as pf
from pfields import testing as pft
from pfields._backend import fill_invalid
from pfields.cameras import _lift_table

CLOSED_FORM = pft.cameras(models=("division", "eucm", "double_sphere"), max_size=8)

#: Special cases with their own branch in ``_grid_lift``.
SPECIAL = [
    pf.Division(8, 8, 4.0, 4.0, 4.0, 4.0, k1=0.0),
    pf.Division(8, 8, 4.0, 4.0, 4.0, 4.0, k1=0.3),
    pf.Division(8, 8, 4.0, 4.0, 4.0, 4.0, k1=-2.0),
    pf.EnhancedUnified(8, 8, 4.0, 4.0, 4.0, 4.0, alpha=0.6, beta=1.0),
    pf.EnhancedUnified(8, 8, 4.0, 4.0, 4.0, 4.0, alpha=0.6, beta=0.0),
    pf.EnhancedUnified(8, 8, 4.0, 4.0, 4.0, 4.0, alpha=0.3, beta=2.5),
    pf.DoubleSphere(8, 8, 4.0, 4.0, 4.0, 4.0, xi=-0.6, alpha=0.2),
    pf.DoubleSphere(8, 8, 4.0, 4.0, 4.0, 4.0, xi=0.5, alpha=0.9),
]


def radii(cam: pf.Camera) -> np.ndarray:
    """Radii from the centre to just inside the model's limit (at most 32)."""
    top = min(cam._edge_radius, 32.0)
    return np.concatenate([np.linspace(0.0, top, 2001), top * (1.0 - np.geomspace(1e-9, 1, 50))])


def check_lift(cam: pf.Camera) -> None:
    r = radii(cam)
    with np.errstate(all="ignore"):
        c, g, h, valid = cam._lift(r)
        fast = cam._grid_lift(r * r)
    assert valid[r < 0.99 * min(cam._edge_radius, 32.0)].all()
    for name, want, got in zip("cgh", (c, g, h), fast, strict=True):
        scale = np.maximum(np.abs(want[valid]), 1.0)
        error = float(np.max(np.abs(got[valid] - want[valid]) / scale))
        assert error < 1e-12, (name, error)
    # really float32 where the grid path runs it, and within a few ε₃₂ of float64
    r32 = r[r < 0.99 * min(cam._edge_radius, 32.0)].astype(np.float32)
    with np.errstate(all="ignore"):
        c64, g64, h64, _ = cam._lift(r32.astype(np.float64))
        single = cam._grid_lift(r32 * r32)
    for name, want, got in zip("cgh", (c64, g64, h64), single, strict=True):
        assert got.dtype == np.float32, name
        scale = np.maximum(np.abs(want), np.abs(g64) ** 2 if name == "h" else 1.0)
        error = float(np.max(np.abs(got - want) / scale))
        assert error < 5e-6, (name, error)


@given(cam=CLOSED_FORM)
def test_grid_lift_equals_the_generic_lift(cam):
    check_lift(cam)


@pytest.mark.parametrize("cam", SPECIAL, ids=lambda c: f"{c.model}-{c._own()}")
def test_grid_lift_special_cases(cam):
    check_lift(cam)


@given(
    mask=st.lists(st.booleans(), min_size=42, max_size=42),
    dtype=st.sampled_from([np.float32, np.float64]),
)
def test_fill_invalid_writes_nan_exactly_where_invalid(mask, dtype):
    up = np.arange(6 * 7 * 2, dtype=dtype).reshape(6, 7, 2)
    latitude = np.arange(6 * 7, dtype=dtype).reshape(6, 7)
    valid = np.array(mask).reshape(6, 7)
    before_up, before_latitude = up.copy(), latitude.copy()
    fill_invalid(up, latitude, valid)
    assert np.isnan(up[~valid]).all()
    assert np.isnan(latitude[~valid]).all()
    np.testing.assert_array_equal(up[valid], before_up[valid])
    np.testing.assert_array_equal(latitude[valid], before_latitude[valid])


@pytest.mark.parametrize(
    "cam",
    [
        pf.Division.from_fov(48, 36, 1.4, k1=0.25, roll=0.2, pitch=0.4),
        pf.EnhancedUnified.from_fov(48, 36, 3.6, alpha=0.7, beta=1.2, roll=0.2, pitch=0.4),
        pf.DoubleSphere.from_fov(48, 36, 3.6, xi=-0.2, alpha=0.7, roll=0.2, pitch=0.4),
    ],
    ids=lambda c: c.model,
)
def test_fields_beyond_the_limit_agree_with_the_generic_route(cam):
    # The image crosses the limit: the fast path's field (float32 and float64) has the
    # generic route's validity and values within the documented bounds.
    wide = cam.replace(fx=0.6 * cam.fx, fy=0.6 * cam.fy)
    reference = pf.perspective_at(wide, pf.conventions.pixel_centers(wide.width, wide.height))
    assert not reference.valid.all()
    assert reference.valid.any()
    for dtype, atol in ((np.float64, 1e-12), (np.float32, 1e-5)):
        field = pf.perspective_field(wide, dtype=dtype)
        pft.assert_fields_close(field, reference, up_atol=atol, latitude_atol=atol)
        assert np.isnan(field.up[~field.valid]).all()
        assert math.isfinite(float(np.abs(field.latitude[field.valid]).max()))


@pytest.mark.parametrize(
    "cam",
    [
        pf.KannalaBrandt.from_fov(40, 30, 2.6, k1=0.03, k2=-0.005, roll=0.2, pitch=0.4),
        pf.FieldOfView.from_fov(40, 30, 2.6, omega=0.9, roll=0.2, pitch=0.4),
        pf.BrownConrady.from_fov(40, 30, 1.2, k1=-0.1, k2=0.01, roll=0.2, pitch=0.4),
    ],
    ids=lambda c: c.model,
)
def test_a_new_small_camera_builds_its_table_on_its_second_field(cam):
    # First float32 field of a small image: float64 (no table); the second: the table.
    cam = cam.replace(cx=cam.cx + 1e-3)  # a camera no other test has asked for
    mx = (np.arange(40) + 0.5 - cam.cx) / cam.fx
    my = (np.arange(30) + 0.5 - cam.cy) / cam.fy
    top = min(float((mx * mx).max() + (my * my).max()), cam._f32_radius**2)
    key = cam.replace(roll=0.0, pitch=0.0)
    assert _lift_table.table_for(key, top, 40 * 30) is None  # a new key: no table yet
    assert _lift_table.table_for(key, top, 40 * 30) is not None  # asked again: built
    fresh = cam.replace(cx=cam.cx + 1e-3)
    first = pf.perspective_field(fresh, dtype=np.float32)
    second = pf.perspective_field(fresh, dtype=np.float32)
    double = pf.perspective_field(fresh)
    # the first is the float64 field rounded to float32; the second the table's
    np.testing.assert_array_equal(first.up, double.up.astype(np.float32))
    np.testing.assert_array_equal(first.valid, double.valid)
    assert not np.array_equal(second.up, first.up)
    pft.assert_fields_close(second, double, up_atol=1e-5, latitude_atol=1e-5)
