"""Every registered model across its whole domain: extreme parameters are refused with a
PFieldsError or give fields that keep every invariant, with float32 within the stated
bound of float64, and rays and pixels that keep theirs.

The cameras come from ``hostile.domain_cameras``: parameters drawn over the whole float
range (focal lengths 1e-12 to 1e15, principal points to ±1e15, own parameters across
their declared domains), constructed where the validators accept them. A model is fuzzed
by being registered.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from harness import field_problems
from hostile import domain_cameras, floats_in
from hypothesis import given
from hypothesis import strategies as st
from profiles import fuzz

import pfields as pf
from pfields.cameras import MODELS

#: float32 fields agree with float64 ones to this many radians (docs/fields.md).
FLOAT32_BOUND = 1e-5


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    cross = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    dot = a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]
    return np.abs(np.arctan2(cross, dot))


def _quiet(function, *args, **kwargs):
    """Call with RuntimeWarnings as errors (pfields must not emit them)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        return function(*args, **kwargs)


@pytest.mark.parametrize("model", sorted(MODELS))
@fuzz(ci=8, deep=1000)
@given(data=st.data())
def test_fields_keep_their_invariants_across_the_domain(model, data, fuzz_files):
    cam = data.draw(domain_cameras(model), label="camera")
    methods = ["auto"] + (["finite_difference"] if cam._has_differential else [])
    fields = {}
    for method in methods:
        f64 = _quiet(pf.perspective_field, cam, method=method)
        f32 = _quiet(pf.perspective_field, cam, method=method, dtype=np.float32)
        assert field_problems(f64) == [], (cam, method)
        assert field_problems(f32) == [], (cam, method)
        both = f64.valid & f32.valid
        up = _angle(f32.up[both], f64.up[both])
        lat = np.abs(f32.latitude[both].astype(np.float64) - f64.latitude[both])
        assert up.max(initial=0) <= FLOAT32_BOUND, (cam, method, up.max())
        assert lat.max(initial=0) <= FLOAT32_BOUND, (cam, method, lat.max())
        # The routes agree on validity except at a rim: one pixel in ten at most.
        assert (f64.valid != f32.valid).mean() <= 0.1 or f64.valid.size < 10, (cam, method)
        fields[method] = f64
    f64 = fields["auto"]
    xs, ys = np.meshgrid(np.arange(cam.width) + 0.5, np.arange(cam.height) + 0.5)
    at = _quiet(pf.perspective_at, cam, np.stack([xs, ys], axis=-1))
    assert field_problems(at) == []
    same = at.valid & f64.valid
    # The up vector is ill-conditioned near the zenith: rounding of order eps / cos(lat).
    tol = 1e-9 + 1e-15 / np.cos(f64.latitude[same])
    assert (_angle(at.up[same], f64.up[same]) <= tol).all(), cam
    assert (np.abs(at.latitude[same] - f64.latitude[same]) <= 1e-9).all(), cam


@pytest.mark.parametrize("model", sorted(MODELS))
@fuzz(ci=8, deep=1000)
@given(data=st.data())
def test_rays_and_pixels_keep_their_invariants(model, data, fuzz_files):
    cam = data.draw(domain_cameras(model), label="camera")
    coordinate = st.one_of(
        floats_in(-2.0 * cam.width, 3.0 * cam.width),
        st.sampled_from([0.0, 1e12, -1e12, 1e13, 1e300, -1e300, 5e-324, math.nan, math.inf]),
    )
    xy = np.array(data.draw(st.lists(st.tuples(coordinate, coordinate), min_size=1, max_size=8)))
    for dtype in (np.float64, np.float32):
        with np.errstate(over="ignore"):
            p = xy.astype(dtype)
        rays, valid = _quiet(cam.unproject, p)
        assert rays.dtype == dtype
        assert valid.shape == p.shape[:-1]
        norms = np.linalg.norm(rays[valid].astype(np.float64), axis=-1)
        assert np.abs(norms - 1).max(initial=0) <= (1e-6 if dtype == np.float32 else 1e-12), cam
        assert np.isnan(rays[~valid]).all()
        field = _quiet(pf.perspective_at, cam, p)
        assert field_problems(field) == [], cam
    component = st.one_of(
        floats_in(-1.0, 1.0), st.sampled_from([0.0, 1e300, -1e300, 1e-300, 5e-324, math.inf])
    )
    s = np.array(data.draw(st.lists(st.tuples(component, component, component), min_size=1)))
    pixels, valid = _quiet(cam.project, s)
    assert np.isfinite(pixels[valid]).all()
    assert np.isnan(pixels[~valid]).all()
    # Scaling a direction by a power of two changes nothing.
    _again, valid2 = _quiet(cam.project, np.ldexp(s, 600) if np.abs(s).max() < 1e-200 else s)
    np.testing.assert_array_equal(valid2, valid)


@pytest.mark.parametrize("model", sorted(MODELS))
@fuzz(ci=6, deep=1000)
@given(data=st.data())
def test_transforms_of_cameras_in_the_domain(model, data, fuzz_files):
    """Every transform of a camera in the domain gives a camera or a PFieldsError."""
    from pfields import transforms as tr

    cam = data.draw(domain_cameras(model), label="camera")
    every = [
        tr.HFlip(),
        tr.VFlip(),
        tr.Rot90(data.draw(st.integers(1, 3))),
        tr.Resize(data.draw(st.integers(1, 9)), data.draw(st.integers(1, 9))),
        tr.Rotate(data.draw(floats_in(-math.pi, math.pi))),
        tr.Crop(0, 0, max(1, cam.width // 2), max(1, cam.height // 2)),
    ]
    for t in every:
        try:
            out = _quiet(t.camera, cam)
        except pf.PFieldsError:
            continue
        assert field_problems(_quiet(pf.perspective_field, out)) == [], (cam, t)
        assert pf.camera_from_dict(pf.dict_from_camera(out)) == out


def test_the_reliability_page_lists_every_model() -> None:
    """docs/reliability.md states the domain of every registered model's own parameters."""
    from pathlib import Path

    page = (Path(__file__).parents[2] / "docs" / "reliability.md").read_text(encoding="utf-8")
    rows = {
        line.split("|")[1].strip().strip("`") for line in page.splitlines() if line[:3] == "| `"
    }
    for name, cls in MODELS.items():
        assert name in rows, f"docs/reliability.md has no row for model {name!r}"
        row = next(line for line in page.splitlines() if line.startswith(f"| `{name}` |"))
        assert f"`{cls.__name__}`" in row, row
        for p in getattr(cls, "parameters", ()):
            assert p.name in row or p.name[0] + "1 …" in row, f"{name}: {p.name} not in {row}"


def test_a_negligible_leading_distortion_coefficient_keeps_the_fold() -> None:
    """A subnormal k1 with k6 ≠ 0 put infinities into the fold's companion matrix
    (LinAlgError from perspective_field; found by the deep profile)."""
    kwargs = {"k2": 0.05, "k6": -0.006, "s1": 0.3, "p2": 6e-8}
    tiny = pf.BrownConrady(2, 6, 1.0, 3.7e8, 0.0, 0.001, k1=-2.2250738585e-313, **kwargs)
    zero = pf.BrownConrady(2, 6, 1.0, 3.7e8, 0.0, 0.001, k1=0.0, **kwargs)
    assert tiny.fold_radius == pytest.approx(zero.fold_radius, rel=1e-12)
    assert field_problems(pf.perspective_field(tiny)) == []
    # No real root (1 − 0.9 t + 0.25 t² > 0): no fold before the perspective limit.
    assert pf.BrownConrady(64, 48, 50.0, 50.0, 32, 24, k1=-0.3, k2=0.05).fold_radius == 1e6


def test_float32_pixels_beyond_float32_range_are_invalid() -> None:
    """A float32 ``project`` whose pixel exceeds float32's range warned on the cast and
    returned inf marked valid (found by the deep profile)."""
    cam = pf.Division(3, 4, 69.7, 35.6, 0.85, 0.0, k1=0.0)
    s = np.array([[1e-30, 1.0, 1e-38], [0.1, 0.2, 1.0]], np.float32)
    xy, valid = _quiet(cam.project, s)
    assert valid.tolist() == [False, True]
    assert np.isnan(xy[0]).all()
    assert _quiet(cam.project, s.astype(np.float64))[1].tolist() == [True, True]
