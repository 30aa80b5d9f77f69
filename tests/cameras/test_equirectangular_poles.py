"""The equirectangular camera at its own poles, and Warped views over them.

Issue 26: the straight-down ray projected as valid but its pixel unprojected as invalid
(the latitude ``(cy − y)/fy`` of the pole's pixel rounds beyond π/2 for most ``cy``,
``fy``). Now a pixel is valid up to the projection's rounding and its latitude clamped, so
every ray near a pole projects to a pixel that unprojects to it — on the NumPy path and on
the generic route alike.

A Warped view over a pole is the image of the panorama's pole row, where one direction
fills a whole row: its up vectors are the limits along that row (tangent to it), which is
what the Warped field gives — the Jacobian of the homography applied to the base field —
and not the up vector of a perspective view looking at that direction (up to 90° apart).
A documented limit (docs/cameras.md), tested here.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import pfields as pf

torch = pytest.importorskip("torch")


@st.composite
def equirectangular_cameras(draw: st.DrawFn) -> pf.Equirectangular:
    """Any size, focal lengths from 1e-3 to 1e6 px/rad, principal points up to 1e5 f away."""
    w = draw(st.integers(1, 4000))
    h = draw(st.integers(1, 4000))
    fx = 10 ** draw(st.floats(-3, 6))
    fy = 10 ** draw(st.floats(-3, 6))
    fx, fy = max(fx, w / 1.9e6), max(fy, h / 1.9e6)
    cx = draw(st.floats(-1e5, 1e5)) * fx + w / 2
    cy = draw(st.floats(-1e5, 1e5)) * fy + h / 2
    roll = draw(st.floats(-math.pi, math.pi))
    pitch = draw(st.floats(-math.pi / 2, math.pi / 2))
    return pf.Equirectangular(w, h, fx, fy, cx, cy, roll=roll, pitch=pitch)


def _pole_rays(longitude: float) -> np.ndarray:
    """Rays at and next to both poles (within 1e-9 rad), and scaled copies."""
    rays = []
    for sign in (1.0, -1.0):
        for eps in (0.0, 1e-300, 1e-15, 1e-12, 1e-9):
            rays.append([eps * math.sin(longitude), sign, eps * math.cos(longitude)])
    s = np.array(rays)
    return np.concatenate([s, 1e-200 * s, 3e150 * s])


@given(cam=equirectangular_cameras(), longitude=st.floats(-3.0, 3.0))
def test_rays_at_the_poles_project_to_pixels_that_unproject_to_them(cam, longitude):
    s = _pole_rays(longitude)
    first = s[: len(s) // 3]
    unit = np.tile(first / np.linalg.norm(first, axis=-1, keepdims=True), (3, 1))
    xy, valid = cam.project(s)
    assert valid.all()
    rays, back = cam.unproject(xy)
    assert back.all(), xy[~back]
    # The pixel holds the latitude to rounding relative to |cy|/fy (and the longitude to
    # |cx|/fx): the ray comes back within that.
    slack = 1e-14 * (1 + abs(cam.cy) / cam.fy + abs(cam.cx) / cam.fx + xy.max() / cam.fy)
    assert np.abs(rays[:, 1] - unit[:, 1]).max() <= slack
    # The generic route decides the same validity (torch float64).
    t = pf.stack([cam], like=torch.empty(0, dtype=torch.float64))
    xy_t, valid_t = t.project(torch.as_tensor(s)[None])
    assert bool(valid_t.all())
    scale = abs(cam.cx) + abs(cam.cy) + 4 * (cam.fx + cam.fy)
    np.testing.assert_allclose(xy_t[0].numpy(), xy, rtol=0, atol=1e-15 * scale)
    _, back_t = t.unproject(torch.as_tensor(xy)[None])
    assert bool(back_t.all())


@given(cam=equirectangular_cameras())
def test_rows_beyond_the_poles_stay_invalid(cam):
    # One part in 1e-9 beyond the pole is far above the rounding slack: invalid.
    beyond = math.pi / 2 * (1 + 1e-9) + 1e-9 * (abs(cam.cy) / cam.fy)
    y = np.array([cam.cy - cam.fy * beyond, cam.cy + cam.fy * beyond])
    _, valid = cam.unproject(np.stack([np.full(2, cam.cx), y], axis=-1))
    assert not valid.any()


def test_the_pole_rows_of_a_field_are_valid_on_both_routes():
    # fy chosen so that the pole falls on pixel centres: rows 0 and H − 1.
    h = 9
    fy = (h - 1) / math.pi
    cam = pf.Equirectangular(16, h, 16 / (2 * math.pi), fy, 8.0, h / 2, roll=0.2, pitch=0.6)
    field = pf.perspective_field(cam)
    assert field.valid[0].all()
    assert field.valid[-1].all()
    generic = pf.perspective_field(pf.stack([cam]))
    np.testing.assert_array_equal(generic.valid[0], field.valid)
    np.testing.assert_allclose(generic.latitude[0], field.latitude, atol=1e-12)


# -- Warped views over the poles: the documented limit ----------------------------------------


def _warped_zoom(base: pf.Camera, zoom: float) -> tuple[pf.Warped, np.ndarray]:
    """A Warped view magnifying the top edge of ``base`` around x = 40 (the pole row)."""
    h = np.array([[zoom, 0.0, 16 - zoom * 40.0], [0.0, zoom, 1.0], [0.0, 0.0, 1.0]])
    return pf.Warped(base, h, 32, 16), h


def _angle(u, v):
    return np.abs(np.arctan2(u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0], (u * v).sum(-1)))


@pytest.mark.parametrize("zoom", [1e2, 1e4, 1e6])
@pytest.mark.parametrize("pitch", [0.2, 0.8, -1.2])
def test_a_warped_view_over_a_pole_is_the_base_field_through_the_homography(pitch, zoom):
    base = pf.Equirectangular.panorama(128, 64, roll=0.3, pitch=pitch)
    warped, h = _warped_zoom(base, zoom)
    field = pf.perspective_field(warped)
    xy = pf.conventions.pixel_centers(32, 16)
    base_xy = (xy - h[:2, 2]) / zoom  # the homography is a scaling: its Jacobian is isotropic
    want = pf.perspective_at(base, base_xy)
    np.testing.assert_array_equal(field.valid, want.valid)
    assert field.valid[1:].all()
    assert not field.valid[0].any()
    ok = field.valid
    assert _angle(field.up[ok], want.up[ok]).max() <= 1e-9
    assert np.abs(field.latitude[ok] - want.latitude[ok]).max() <= 1e-12
    # The finite-difference route agrees (its O(h²) error grows near the pole).
    fd = pf.perspective_field(warped, method="finite_difference")
    np.testing.assert_array_equal(fd.valid, field.valid)
    assert _angle(fd.up[ok], field.up[ok]).max() <= 1e-4


def test_up_vectors_on_the_pole_row_are_the_limits_along_the_row():
    base = pf.Equirectangular.panorama(128, 64, roll=0.3, pitch=0.5)
    lon = np.linspace(-3.0, 3.0, 25)
    x = base.cx + base.fx * lon
    at = pf.perspective_at(base, np.stack([x, np.full_like(x, 0.0)], axis=-1))
    near = pf.perspective_at(base, np.stack([x, np.full_like(x, 1e-9 * base.fy)], axis=-1))
    assert at.valid.all()
    assert near.valid.all()
    # Continuous at the pole: the field there is the limit of the rows below ...
    assert _angle(at.up, near.up).max() <= 1e-6
    # ... which runs along the row (the whole row is one direction), except where the row
    # meets the zenith's meridian: a perspective view of that direction would show its up
    # vector about 90° away — the limit the docs state.
    zenith_lon = math.atan2(*base.up_direction[[0, 2]])
    away = np.abs(np.sin(lon - zenith_lon)) > 1e-3
    assert np.abs(at.up[away, 1]).max() <= 1e-6


def _central_difference(cam, xy, step):
    """The projection's central difference along the tangent toward the zenith, by hand."""
    r, _ = cam.unproject(xy)
    a = cam.up_direction
    t = a - (r @ a)[:, None] * r
    t /= np.linalg.norm(t, axis=-1, keepdims=True)
    ends = []
    for sign in (1.0, -1.0):
        p, valid = cam.project(r + sign * step[:, None] * t)
        assert valid.all()
        period = 2 * math.pi * cam.fx
        p[:, 0] += period * np.round((xy[:, 0] - p[:, 0]) / period)
        ends.append(p)
    return ends[0] - ends[1]


@pytest.mark.parametrize("sign", [1.0, -1.0], ids=["top", "bottom"])
def test_the_closed_form_is_right_next_to_a_pole(sign):
    # Independent route: central differences with a step far below the distance to the
    # pole (the library's finite difference uses 1e-5 rad, which cannot resolve it there).
    base = pf.Equirectangular.panorama(128, 64, roll=0.3, pitch=0.5)
    a = base.up_direction
    zenith_lon = math.atan2(a[0], a[2])
    lon = zenith_lon + np.array([0.0, 0.5, 1.5, math.pi - 0.01, math.pi, -2.0])
    lon = np.remainder(lon + math.pi, 2 * math.pi) - math.pi
    for distance in (1e-3, 1e-5, 1e-7):
        y = np.full_like(lon, base.cy - sign * base.fy * (math.pi / 2 - distance))
        xy = np.stack([base.cx + base.fx * lon, y], axis=-1)
        field = pf.perspective_at(base, xy)
        assert field.valid.all()
        want = _central_difference(base, xy, np.full(len(lon), 1e-3 * distance))
        want /= np.linalg.norm(want, axis=-1, keepdims=True)
        assert _angle(field.up, want).max() <= 1e-6, distance


def test_finite_differences_cannot_resolve_the_field_within_their_step_of_a_pole():
    # The documented limit (docs/cameras.md): within FINITE_DIFFERENCE_STEP (1e-5 rad) of a
    # pole a step crosses or sweeps round it; on the zenith's meridian the result is 90°
    # off. Beyond 1e-3 rad it agrees with the closed form.
    base = pf.Equirectangular.panorama(128, 64, roll=0.3, pitch=0.5)
    a = base.up_direction
    x = base.cx + base.fx * math.atan2(a[0], a[2])
    for distance, agree in ((1e-3, True), (1e-6, False)):
        xy = np.array([[x, base.cy - base.fy * (math.pi / 2 - distance)]])
        closed = pf.perspective_at(base, xy)
        fd = pf.perspective_at(base, xy, method="finite_difference")
        assert closed.valid.all()
        assert fd.valid.all()
        error = float(_angle(closed.up, fd.up)[0])
        assert (error <= 1e-6) if agree else (error >= math.radians(80)), (distance, error)
