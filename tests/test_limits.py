"""The domains of pfields.limits: their corners work, one step beyond is refused by name.

At every corner of a model's domain (shortest and longest focal, principal point at either
end of its range, tilted and level, own parameters at their ends) the fields keep their
invariants and float32 agrees with float64 within the stated 1e-5 rad (docs/fields.md;
measured: 2e-7 rad). Every registered model with focal lengths is tested by registration.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

import pfields as pf
from pfields.cameras import MODELS, IntrinsicCamera
from pfields.limits import (
    COORDINATE_LIMIT,
    EXTENT_LIMIT,
    FOCAL_LIMIT,
    HOMOGRAPHY_CONDITION_LIMIT,
    MAX_PIXELS,
    MAX_SIZE,
    PARAMETER_LIMIT,
)
from pfields.testing import assert_fields_close

INTRINSIC = sorted(n for n, c in MODELS.items() if issubclass(c, IntrinsicCamera))


def corners(cls: type[IntrinsicCamera]):
    """Cameras at the corners of the domain (those the model's own rules accept)."""
    ranges = [sorted({p.default, *p.typical}) for p in cls.parameters]
    if len(ranges) > 2:  # 12 distortion coefficients: 3**12 products; their extremes instead
        ranges = [
            [p.default for p in cls.parameters],
            [r[0] for r in ranges],
            [r[-1] for r in ranges],
        ]
        combos = [tuple(r) for r in ranges]
    else:
        combos = list(itertools.product(*ranges))
    own_values = [
        {p.name: v for p, v in zip(cls.parameters, values, strict=True)} for values in combos
    ]
    for (w, h), scale, where, (roll, pitch), own in itertools.product(
        [(1, 1), (7, 5)],
        [1.0000001 / (2 * EXTENT_LIMIT), 1e-3, 1.0, FOCAL_LIMIT],
        ["low", "centre", "high"],
        [(0.0, 0.0), (0.3, 0.7), (2.0, -1.5), (1.0, math.pi / 2)],
        own_values,
    ):
        f = scale * max(w, h) if scale < 1 else scale
        reach = EXTENT_LIMIT * f
        cx = {"low": w - reach, "centre": w / 2, "high": reach}[where]
        cy = {"low": h - reach, "centre": h / 2, "high": reach}[where]
        try:
            yield cls(w, h, f, f, cx, cy, roll=roll, pitch=pitch, **own)
        except pf.PFieldsError:
            continue  # the model's own rules (e.g. a field of view it cannot have)


@pytest.mark.parametrize("model", INTRINSIC)
def test_fields_at_the_corners_of_the_domain(model):
    count = 0
    for cam in corners(MODELS[model]):
        f64 = pf.perspective_field(cam)
        f32 = pf.perspective_field(cam, dtype=np.float32)
        for field in (f64, f32):
            v = field.valid
            up = field.up[v].astype(np.float64)
            tol = 1e-12 if field.dtype == np.float64 else 1e-6
            assert np.abs(np.hypot(up[:, 0], up[:, 1]) - 1).max(initial=0) <= tol, cam
            assert (np.abs(field.latitude[v]) <= math.pi / 2).all(), cam
            assert np.isnan(field.up[~v]).all(), cam
            assert np.isnan(field.latitude[~v]).all(), cam
        both = f64.valid & f32.valid
        assert_fields_close(f32, f64, up_atol=1e-5, latitude_atol=1e-5, valid=both)
        count += 1
    assert count >= 24


def test_one_step_beyond_is_refused_with_the_range():
    with pytest.raises(pf.InvalidInputError, match=r"fx must lie in \(0, 1e\+12\] pixels"):
        pf.Pinhole(4, 4, 1.01e12, 1.0, 2.0, 2.0)
    with pytest.raises(pf.InvalidInputError, match=r"fy = 1e-09 is too short for an image 4"):
        pf.Pinhole(4, 4, 1.0, 1e-9, 2.0, 2.0)
    with pytest.raises(pf.InvalidInputError, match=r"cx must lie within 1e\+06 focal lengths"):
        pf.Pinhole(4, 4, 1.0, 1.0, 1e6 + 1, 2.0)
    pf.Pinhole(4, 4, 1.0, 1.0, 1e6, 4 - 1e6)  # the ends of the range are in it
    with pytest.raises(pf.InvalidInputError, match=r"\[1, 32766\]"):
        pf.Pinhole(MAX_SIZE + 1, 4, 1.0, 1.0, 2.0, 2.0)
    with pytest.raises(pf.InvalidInputError, match="exceeds the limit of 268435456 pixels"):
        pf.Pinhole(MAX_SIZE, MAX_PIXELS // MAX_SIZE + 1, 1e4, 1e4, 0.0, 0.0)
    with pytest.raises(pf.InvalidInputError, match="width must be a whole number"):
        pf.Pinhole(True, 4, 1.0, 1.0, 2.0, 2.0)
    with pytest.raises(pf.InvalidInputError, match="fx must be finite"):
        pf.Pinhole(4, 4, 10**400, 1.0, 2.0, 2.0)
    with pytest.raises(pf.InvalidInputError, match=r"xi must lie in \[0, 1e\+06\]"):
        pf.UnifiedSpherical(4, 4, 1.0, 1.0, 2.0, 2.0, xi=PARAMETER_LIMIT * 2)


def test_large_cameras_are_cameras_without_memory():
    """The size limits are about what the fields need: a camera costs nothing."""
    cam = pf.Pinhole(MAX_SIZE, MAX_PIXELS // MAX_SIZE, 1e4, 1e4, 0.0, 0.0)
    xy, valid = cam.project(np.array([0.0, 0.0, 1.0]))
    assert bool(valid)
    assert xy.tolist() == [0.0, 0.0]


@pytest.mark.parametrize(
    "scale", [2.0**-170, 2.0**-17, 1.0, -1.0, -(2.0**25), 2.0**166, 1e-5, -3e7]
)
def test_a_homography_and_its_multiples_are_one_map(scale):
    h = np.array([[1.1, 0.05, 3.0], [0.02, 0.9, -2.0], [1e-3, -2e-3, 1.0]])
    base = pf.Pinhole(64, 48, 50.0, 50.0, 32.0, 24.0, roll=0.2, pitch=0.1)
    from pfields.transforms import Homography

    a, b = Homography(h, 70, 50), Homography(scale * h, 70, 50)
    assert a.matrix[2, 2] == 1.0
    if math.frexp(scale)[0] in (0.5, -0.5):  # a power of two: exactly the same matrix
        np.testing.assert_array_equal(a.matrix, b.matrix)
        assert a.camera(base) == b.camera(base) == pf.Warped(base, -scale * h, 70, 50)
    np.testing.assert_allclose(a.matrix, b.matrix, rtol=1e-15, atol=1e-18)
    xy = np.array([[0.5, 0.5], [63.5, 47.5], [20.0, 30.0]])
    np.testing.assert_allclose(a.points(xy), b.points(xy), rtol=1e-14)
    field = pf.perspective_field(base)
    assert_fields_close(a.field(field), b.field(field), up_atol=1e-6, latitude_atol=1e-6)
    assert np.isfinite(b.field(field).up[b.field(field).valid]).all()


def test_the_sign_of_a_homography_follows_the_output_centre():
    """The output centre's preimage is in front (w > 0), whatever the input's centre does."""
    from pfields.transforms import Homography

    # The line at infinity x = 30 separates the input centre (32, 24) from the preimage
    # of the output centre: the output shows the side x < 30.
    h = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1 / 30, 0.0, 1.0]])
    for m in (h, -h):
        t = Homography(m, 64, 48)
        centre = np.linalg.solve(t.matrix, [32.0, 24.0, 1.0])
        assert centre[2] > 0
        assert np.isfinite(t.points([[10.0, 10.0]])).all()
        assert np.isnan(t.points([[40.0, 10.0]])).all()


def test_ill_conditioned_homographies_are_refused_with_the_limit():
    from pfields.transforms import Homography, homography_from_points

    with pytest.raises(pf.InvalidInputError, match="above the limit of 1e\\+08"):
        Homography(np.diag([1.0, 1e-9, 1.0]), 10, 10)
    Homography(np.diag([1.0, 1.0 / HOMOGRAPHY_CONDITION_LIMIT * 10, 1.0]), 10, 10)
    Homography(np.array([[1.0, 0, 30000.0], [0, 1, 0], [0, 0, 1]]), 32766, 10)  # image units
    unit = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    with pytest.raises(pf.InvalidInputError, match="collinear"):
        homography_from_points(unit, [[0, 0], [1, 1e-12], [2, 0], [3, 1]])
    with pytest.raises(pf.InvalidInputError, match="collinear"):
        homography_from_points([[0, 0], [1, 0], [2, 1e-10], [0, 1]], unit)
    np.testing.assert_array_equal(homography_from_points(unit * 7, unit * 7), np.eye(3))


def test_points_beyond_the_coordinate_limit_are_invalid_not_errors():
    cam = pf.Pinhole(4, 4, 1e-5, 1e-5, 2.0, 2.0)
    xy = np.array([[1.0, 1.0], [COORDINATE_LIMIT, 0.0], [2 * COORDINATE_LIMIT, 0.0], [np.nan, 0]])
    rays, valid = cam.unproject(xy)
    assert valid.tolist() == [True, True, False, False]
    np.testing.assert_allclose(np.linalg.norm(rays[valid], axis=-1), 1.0, atol=1e-15)
    field = pf.perspective_at(cam, xy)
    assert field.valid.tolist() == [True, True, False, False]
    # Directions of any magnitude project like their unit vectors.
    s = np.array([[1e-300, 2e-300, 3e-300], [1e300, 2e300, 3e300], [1.0, 2.0, 3.0]])
    pixels, ok = cam.project(s)
    assert ok.all()
    np.testing.assert_array_equal(pixels[0], pixels[2])
    np.testing.assert_array_equal(pixels[1], pixels[2])


def test_field_indexing_selects_whole_pixels():
    field = pf.perspective_field(pf.Pinhole.from_fov(8, 6, 1.0, roll=0.3))
    for index, shape in [
        (np.s_[..., ::2], (6, 4)),
        (np.s_[1:3], (2, 8)),
        (np.s_[2, 3], ()),
        (np.s_[None, ..., 1], (1, 6)),
        (np.s_[field.latitude > 0], (int((field.latitude > 0).sum()),)),
        (np.s_[[0, 5], ::-3], (2, 3)),
    ]:
        sub = field[index]
        assert sub.shape == shape
        assert sub.up.shape == (*shape, 2)
        np.testing.assert_array_equal(sub.latitude, field.latitude[index])
    assert len(list(field)) == 6  # iteration stops at the InvalidIndexError
    for bad in (6, -7, (0, 0, 0), "a", 1.5, 10**400, (Ellipsis, Ellipsis)):
        with pytest.raises(pf.InvalidIndexError, match="cannot index a field"):
            field[bad]


def test_tiny_and_huge_up_vectors_normalise_exactly():
    for v in ([5e-324, 5e-324], [1e-320, -3e-321], [1.7e308, 1.7e308], [3.0, 4.0]):
        f = pf.PerspectiveField(np.array([v]), np.array([0.1]))
        np.testing.assert_allclose(np.hypot(*f.up[0]), 1.0, atol=1e-15)
    f = pf.PerspectiveField(np.array([[3e38, 3e38]], np.float32), np.array([0.1], np.float32))
    np.testing.assert_allclose(np.hypot(*f.up[0].astype(float)), 1.0, atol=1e-7)
    f32 = pf.perspective_field(pf.Pinhole.from_fov(8, 6, 1.0, roll=0.3), dtype=np.float32)
    f64 = f32.astype(np.float64)
    np.testing.assert_allclose(np.hypot(f64.up[..., 0], f64.up[..., 1]), 1.0, atol=1e-15)


def test_copy_false_validates_in_place_and_copy_true_never_writes():
    up = np.array([[3.0, 4.0], [np.nan, 1.0]])
    lat = np.array([0.2, 0.3])
    before = up.copy()
    field = pf.PerspectiveField(up, lat)
    np.testing.assert_array_equal(up, before)
    assert up.flags.writeable
    assert field.valid.tolist() == [True, False]
    owned = pf.PerspectiveField(up, lat, copy=False)
    assert not up.flags.writeable  # taken over
    assert not owned.up.flags.writeable
    np.testing.assert_allclose(up[0], [0.6, 0.8])
    assert np.isnan(lat[1])
    with pytest.raises(pf.InvalidTypeError, match="copy must be a bool"):
        pf.PerspectiveField([[0.0, 1.0]], [0.0], copy=np.array([]))
