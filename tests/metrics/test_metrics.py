"""Metrics: axioms (hypothesis), hand-computed values, the aggregation protocols, cameras."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import pfields as pf
from pfields.testing import cameras
from pfields.testing.assertions import angle_difference

SMALL = cameras(max_size=12)


def noisy(field, rng, noise_deg, invalid_fraction):
    """A copy of ``field`` with Gaussian angular noise and randomly invalid pixels."""
    angle = rng.normal(0.0, math.radians(noise_deg), field.shape)
    latitude = field.latitude + rng.normal(0.0, math.radians(noise_deg), field.shape)
    valid = field.valid & (rng.random(field.shape) >= invalid_fraction)
    return pf.PerspectiveField(
        np.where(valid[..., None], rotate(field.up, angle), np.nan),
        np.where(valid, np.clip(latitude, -math.pi / 2, math.pi / 2), np.nan),
        valid,
    )


@st.composite
def field_pairs(draw, invalid_fraction=0.2):
    """Two noisy, partly invalid versions of one camera's field (same shape)."""
    # (pfields.testing.fields(camera_strategy) warns on bool(strategy); see the report.)
    field = pf.perspective_field(draw(SMALL))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    return noisy(field, rng, 15.0, invalid_fraction), noisy(field, rng, 15.0, invalid_fraction)


def rotate(up, angle):
    """Rotate 2-vectors ``(..., 2)`` by ``angle`` radians (counter-clockwise in x-y)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * up[..., 0] - s * up[..., 1], s * up[..., 0] + c * up[..., 1]], axis=-1)


def field_with_errors(up_errors_deg, latitude_errors_deg):
    """(pred, gt) 1×N fields whose per-pixel errors are exactly the given angles."""
    e = np.radians(np.asarray(up_errors_deg, dtype=np.float64))[None, :]
    la = np.radians(np.asarray(latitude_errors_deg, dtype=np.float64))[None, :]
    gt = pf.PerspectiveField(np.tile([0.0, -1.0], (1, e.shape[1], 1)), np.zeros_like(e))
    pred = pf.PerspectiveField(rotate(gt.up, e), la)
    return pred, gt


# -- axioms -------------------------------------------------------------------------------


@given(field_pairs())
def test_apfd_axioms(pair):
    a, b = pair
    if not (a.valid & b.valid).any():
        with pytest.raises(pf.InvalidInputError, match="no pixel is valid in both"):
            pf.apfd(a, b)
        return
    d = pf.apfd(a, b)
    assert d >= 0.0
    assert pf.apfd(a, b) == pf.apfd(b, a)  # exact: |cross| and dot are symmetric
    if a.valid.any():
        assert pf.apfd(a, a) == 0.0
    per_pixel = pf.pfd(a, b)
    both = a.valid & b.valid
    assert np.all(per_pixel[both] >= 0)
    assert np.isnan(per_pixel[~both]).all()
    assert np.all(pf.up_error(a, b)[both] <= math.pi)


@given(field_pairs(), st.integers(0, 2**32 - 1))
def test_apfd_invariant_to_pixel_permutation(pair, seed):
    a, b = pair
    if not (a.valid & b.valid).any():
        return
    order = np.random.default_rng(seed).permutation(a.valid.size)

    def shuffled(f):
        return pf.PerspectiveField(
            f.up.reshape(-1, 2)[order], f.latitude.reshape(-1)[order], f.valid.reshape(-1)[order]
        )

    # The mean is summed in another order: equal to float64 rounding.
    assert pf.apfd(shuffled(a), shuffled(b)) == pytest.approx(pf.apfd(a, b), rel=1e-12, abs=0)


@given(field_pairs(invalid_fraction=0.0), st.integers(0, 2**32 - 1))
def test_mask_is_respected(pair, seed):
    a, b = pair
    rng = np.random.default_rng(seed)
    mask = rng.random(a.shape) < 0.5
    if not (mask & a.valid & b.valid).any():
        with pytest.raises(pf.InvalidInputError, match="inside mask"):
            pf.apfd(a, b, mask=mask)
        return
    # Changing pixels outside the mask changes nothing...
    other = pf.PerspectiveField(
        np.where(mask[..., None], b.up, rotate(b.up, 1.0)),
        np.where(mask, b.latitude, -b.latitude),
        b.valid,
    )
    assert pf.apfd(a, other, mask=mask) == pf.apfd(a, b, mask=mask)
    # ...and the mask equals marking the pixels outside it invalid.
    cut = pf.PerspectiveField(b.up, b.latitude, b.valid & mask)
    assert pf.apfd(a, cut) == pytest.approx(pf.apfd(a, b, mask=mask), rel=1e-15)
    e = pf.field_errors(a, b, mask=mask)
    assert e.pixel_count == int((mask & a.valid & b.valid).sum())


@given(field_pairs(), field_pairs())
def test_triangle_inequality(pair1, pair2):
    a, b = pair1
    c = pair2[0]
    if a.shape != c.shape:
        return
    # Angles between directions are a metric; so is |Δ latitude|, and so is their sum.
    for error in (pf.up_error, pf.latitude_error, pf.pfd):
        lhs = error(a, c)
        rhs = error(a, b) + error(b, c)
        ok = np.isfinite(rhs) & np.isfinite(lhs)
        assert np.all(lhs[ok] <= rhs[ok] + 1e-12)


@given(field_pairs())
def test_up_error_matches_an_independent_route(pair):
    a, b = pair
    # Route 2: the difference of the vectors' polar angles, wrapped to (−π, π].
    theta_a = np.arctan2(a.up[..., 1], a.up[..., 0])
    theta_b = np.arctan2(b.up[..., 1], b.up[..., 0])
    expected = np.abs(angle_difference(theta_a, theta_b))
    got = pf.up_error(a, b)
    both = a.valid & b.valid
    np.testing.assert_allclose(got[both], expected[both], rtol=0, atol=1e-12)
    # Route 3: acos of the dot product, accurate away from 0 and π.
    dot = np.clip(np.sum(a.up * b.up, axis=-1), -1, 1)
    far = both & (np.abs(dot) < 0.99)
    np.testing.assert_allclose(got[far], np.arccos(dot[far]), rtol=0, atol=1e-12)


@given(field_pairs(), st.floats(0.0, 1.0))
def test_pfd_is_the_weighted_sum(pair, weight):
    a, b = pair
    both = a.valid & b.valid
    expected = weight * pf.up_error(a, b) + (1 - weight) * pf.latitude_error(a, b)
    np.testing.assert_allclose(pf.pfd(a, b, weight)[both], expected[both], rtol=1e-15)
    np.testing.assert_array_equal(pf.pfd(a, b, 1.0)[both], pf.up_error(a, b)[both])
    np.testing.assert_array_equal(pf.pfd(a, b, 0.0)[both], pf.latitude_error(a, b)[both])
    if both.any():
        assert pf.apfd(a, b, up_weight=weight) == pytest.approx(
            float(np.mean(expected[both])), rel=1e-12
        )


def test_up_error_is_accurate_for_tiny_and_near_pi_angles():
    gt = pf.PerspectiveField([[0.0, -1.0], [0.0, -1.0]], [0.0, 0.0])
    for angle in (1e-10, math.pi - 1e-10):
        pred = pf.PerspectiveField(rotate(gt.up, np.array([angle, -angle])), [0.0, 0.0])
        np.testing.assert_allclose(pf.up_error(pred, gt), angle, rtol=1e-6)


# -- hand-computed values -----------------------------------------------------------------


@pytest.mark.parametrize("weight", [0.5, 0.25])
def test_constant_rotation_and_latitude_offset_give_the_exact_apfd(weight):
    cam = pf.Pinhole.from_degrees(40, 30, vfov_deg=50, roll_deg=7, pitch_deg=10)
    gt = pf.perspective_field(cam)
    theta, delta = math.radians(3.0), math.radians(2.0)
    pred = pf.PerspectiveField(rotate(gt.up, theta), gt.latitude + delta)
    # Every pixel has up error 3° and latitude error 2°: APFD = λ·3° + (1 − λ)·2°.
    expected = weight * theta + (1 - weight) * delta
    assert pf.apfd(pred, gt, up_weight=weight) == pytest.approx(expected, rel=0, abs=1e-14)
    assert weight != 0.5 or expected == pytest.approx(math.radians(2.5), abs=1e-16)
    e = pf.field_errors(pred, gt)
    assert e.up_mean_deg == pytest.approx(3.0, abs=1e-11)
    assert e.up_median_deg == pytest.approx(3.0, abs=1e-11)
    assert e.latitude_mean_deg == pytest.approx(2.0, abs=1e-11)
    assert (e.up_within, e.latitude_within, e.pixel_count) == (1.0, 1.0, 1200)
    assert pf.field_errors(pred, gt, threshold_deg=2.5).up_within == 0.0


def test_field_errors_hand_computed():
    pred, gt = field_with_errors([0, 1, 2, 10], [1, 1, 3, 6])
    e = pf.field_errors(pred, gt)
    assert e.up_mean_deg == pytest.approx(13 / 4, abs=1e-12)
    assert e.up_median_deg == pytest.approx(1.5, abs=1e-12)
    assert e.up_within == 3 / 4
    assert e.latitude_mean_deg == pytest.approx(11 / 4, abs=1e-12)
    assert e.latitude_median_deg == pytest.approx(2.0, abs=1e-12)
    assert e.latitude_within == 3 / 4
    assert e.pixel_count == 4
    assert e.threshold_deg == 5.0
    np.testing.assert_allclose(e.up_errors, np.radians([0, 1, 2, 10]), atol=1e-15)
    assert not e.up_errors.flags.writeable


def _three_images():
    # Per-pixel up errors (degrees); latitude errors are half of them.
    #   A: [1, 3]          mean 2,  median 2,    < 5°: 2/2
    #   B: [1, 2, 3, 14]   mean 5,  median 2.5,  < 5°: 3/4
    #   C: [6]             mean 6,  median 6,    < 5°: 0/1
    # Latitude (halved):   A mean 1, median 1, 2/2; B mean 2.5, median 1.25, 3/4 (7 ≥ 5);
    #                      C mean 3, median 3, 1/1.
    images = ([1, 3], [1, 2, 3, 14], [6])
    return [pf.field_errors(*field_with_errors(u, np.array(u) / 2)) for u in images]


def test_aggregate_paper_and_pooled_differ_hand_computed():
    errors = _three_images()
    paper = pf.aggregate(errors)
    # paper: median of per-image means, median of per-image medians, mean of fractions.
    assert paper.up_mean_deg == pytest.approx(5.0, abs=1e-12)  # median(2, 5, 6)
    assert paper.up_median_deg == pytest.approx(2.5, abs=1e-12)  # median(2, 2.5, 6)
    assert paper.up_within == pytest.approx(7 / 12, abs=1e-15)  # mean(1, 3/4, 0)
    assert paper.latitude_mean_deg == pytest.approx(2.5, abs=1e-12)  # median(1, 2.5, 3)
    assert paper.latitude_median_deg == pytest.approx(1.25, abs=1e-12)  # median(1, 1.25, 3)
    assert paper.latitude_within == pytest.approx(11 / 12, abs=1e-15)  # mean(1, 3/4, 1)
    assert (paper.images, paper.pixel_count, paper.protocol) == (3, 7, "paper")

    pooled = pf.aggregate(errors, protocol="pooled")
    # pooled: all 7 pixels [1, 3, 1, 2, 3, 14, 6]; sorted [1, 1, 2, 3, 3, 6, 14].
    assert pooled.up_mean_deg == pytest.approx(30 / 7, abs=1e-12)
    assert pooled.up_median_deg == pytest.approx(3.0, abs=1e-12)
    assert pooled.up_within == pytest.approx(5 / 7, abs=1e-15)
    # latitude [0.5, 1.5, 0.5, 1, 1.5, 7, 3]: sum 15, median 1.5, six below 5°.
    assert pooled.latitude_mean_deg == pytest.approx(15 / 7, abs=1e-12)
    assert pooled.latitude_median_deg == pytest.approx(1.5, abs=1e-12)
    assert pooled.latitude_within == pytest.approx(6 / 7, abs=1e-15)

    evaluator = pf.aggregate(errors, protocol="evaluator")
    # The official training-time evaluators: mean and median of the per-image means.
    assert evaluator.up_mean_deg == pytest.approx(13 / 3, abs=1e-12)
    assert evaluator.up_median_deg == pytest.approx(5.0, abs=1e-12)
    assert evaluator.up_within == pytest.approx(7 / 12, abs=1e-15)
    assert evaluator.latitude_mean_deg == pytest.approx(6.5 / 3, abs=1e-12)


@given(field_pairs(invalid_fraction=0.0))
def test_aggregate_of_one_image_is_that_image(pair):
    e = pf.field_errors(*pair)
    for protocol in ("paper", "pooled", "evaluator"):
        s = pf.aggregate([e], protocol=protocol)
        for key in ("up_mean_deg", "up_within", "latitude_mean_deg", "latitude_within"):
            assert getattr(s, key) == pytest.approx(getattr(e, key), rel=1e-12, abs=1e-12)
        if protocol != "evaluator":
            assert s.up_median_deg == pytest.approx(e.up_median_deg, rel=1e-12, abs=1e-12)
        assert s.pixel_count == e.pixel_count


def test_aggregate_pooled_equals_field_errors_of_the_concatenation():
    a = field_with_errors([1, 3], [2, 2])
    b = field_with_errors([1, 2, 3, 14], [0, 9, 1, 1])
    joined = (
        pf.PerspectiveField(
            np.concatenate([a[0].up, b[0].up], axis=1),
            np.concatenate([a[0].latitude, b[0].latitude], 1),
        ),
        pf.PerspectiveField(
            np.concatenate([a[1].up, b[1].up], axis=1),
            np.concatenate([a[1].latitude, b[1].latitude], 1),
        ),
    )
    pooled = pf.aggregate([pf.field_errors(*a), pf.field_errors(*b)], protocol="pooled")
    whole = pf.field_errors(*joined)
    for key in ("up_mean_deg", "up_median_deg", "up_within", "latitude_mean_deg"):
        assert getattr(pooled, key) == pytest.approx(getattr(whole, key), rel=1e-14)


def test_float32_fields():
    cam = pf.Pinhole.from_degrees(20, 16, vfov_deg=60, pitch_deg=5)
    a = pf.perspective_field(cam, dtype=np.float32)
    b = pf.perspective_field(cam.replace(pitch=0.0), dtype=np.float32)
    assert pf.up_error(a, b).dtype == np.float32
    assert pf.latitude_error(a, b).dtype == np.float32
    assert pf.pfd(a, b).dtype == np.float32
    a64 = a.astype(np.float64)
    b64 = b.astype(np.float64)
    assert isinstance(pf.apfd(a, b), float)
    # apfd works in float64 internally: the float32 inputs give the float64 answer.
    assert pf.apfd(a, b) == pytest.approx(pf.apfd(a64, b64), rel=1e-12)
    mixed = pf.up_error(a, b64)
    assert mixed.dtype == np.float64


# -- bad input ----------------------------------------------------------------------------


def test_bad_input_is_reported():
    cam = pf.Pinhole.from_degrees(8, 6, vfov_deg=60)
    f = pf.perspective_field(cam)
    g = pf.perspective_field(cam.replace(width=9))
    with pytest.raises(pf.InvalidTypeError, match="a must be a PerspectiveField; got ndarray"):
        pf.up_error(f.up, f)
    with pytest.raises(pf.InvalidInputError, match="same shape"):
        pf.apfd(f, g)
    with pytest.raises(pf.InvalidInputError, match=r"weight must lie in \[0, 1\]; got 2"):
        pf.apfd(f, f, up_weight=2)
    with pytest.raises(pf.InvalidTypeError, match="mask must be a bool array"):
        pf.apfd(f, f, mask=np.ones(f.shape))
    with pytest.raises(pf.InvalidInputError, match=r"mask must have shape \(6, 8\)"):
        pf.apfd(f, f, mask=np.ones((6, 9), bool))
    with pytest.raises(pf.InvalidInputError, match=r"threshold_deg must lie in \(0, 180\]"):
        pf.field_errors(f, f, threshold_deg=0)
    with pytest.raises(pf.InvalidTypeError, match="pred must be a PerspectiveField"):
        pf.field_errors(None, f)
    nothing = pf.PerspectiveField(f.up, f.latitude, np.zeros(f.shape, bool))
    for func in (pf.apfd, pf.field_errors):
        with pytest.raises(pf.InvalidInputError, match="no pixel is valid in both"):
            func(f, nothing)
    with pytest.raises(pf.InvalidInputError, match="at least one"):
        pf.aggregate([])
    with pytest.raises(pf.InvalidInputError, match="protocol must be one of"):
        pf.aggregate([pf.field_errors(f, f)], protocol="mean")
    with pytest.raises(pf.InvalidInputError, match="share one threshold_deg"):
        pf.aggregate([pf.field_errors(f, f), pf.field_errors(f, f, threshold_deg=3)])
    with pytest.raises(pf.InvalidTypeError, match=r"errors\[0\] must be a FieldErrors"):
        pf.aggregate([{"up_mean_deg": 1.0}])


def test_results_are_frozen_and_serialisable():
    e = pf.field_errors(*field_with_errors([1, 2], [1, 2]))
    with pytest.raises(AttributeError):
        e.up_mean_deg = 0.0
    assert set(e.as_dict()) == {
        "up_mean_deg",
        "up_median_deg",
        "up_within",
        "latitude_mean_deg",
        "latitude_median_deg",
        "latitude_within",
        "pixel_count",
        "threshold_deg",
    }
    assert pf.aggregate([e]).as_dict()["protocol"] == "paper"
    assert e == pf.field_errors(*field_with_errors([1, 2], [1, 2]))


# -- cameras ------------------------------------------------------------------------------


def _fov_star_law_of_cosines(cam):
    """FoV* of a pinhole from the triangle (centre, top midpoint, bottom midpoint)."""
    dx = (cam.width / 2 - cam.cx) / cam.fx
    top = np.array([dx, (0 - cam.cy) / cam.fy, 1.0])
    bottom = np.array([dx, (cam.height - cam.cy) / cam.fy, 1.0])
    p2, q2 = top @ top, bottom @ bottom
    side2 = (bottom - top) @ (bottom - top)
    return math.acos((p2 + q2 - side2) / (2 * math.sqrt(p2 * q2)))


@given(cameras(models=("pinhole",)))
def test_general_vfov_of_pinholes(cam):
    np.testing.assert_allclose(pf.general_vfov(cam), _fov_star_law_of_cosines(cam), atol=1e-9)


def test_general_vfov_centred_pinhole_is_the_vfov():
    cam = pf.Pinhole.from_degrees(64, 48, vfov_deg=73, roll_deg=20, pitch_deg=-30)
    assert pf.general_vfov(cam) == pytest.approx(math.radians(73), abs=1e-14)
    # A horizontal shift puts the edge midpoints off axis, farther away: FoV* narrows.
    shifted = cam.replace(cx=cam.cx + 20)
    assert pf.general_vfov(shifted) < pf.general_vfov(cam)


@pytest.mark.parametrize("xi", [0.0, 0.6, 1.0, 1.4])
def test_general_vfov_unified(xi):
    # A ray at θ off the axis lands at radius r = sin θ / (cos θ + ξ) (normalised units).
    theta = math.radians(50)
    r = math.sin(theta) / (math.cos(theta) + xi)
    cam = pf.UnifiedSpherical(40, 30, 15 / r, 15 / r, 20, 15, xi, roll=0.3, pitch=0.2)
    assert pf.general_vfov(cam) == pytest.approx(2 * theta, abs=1e-12)


def test_general_vfov_equirectangular_and_warped():
    eq = pf.Equirectangular(30, 20, 12.0, 10.0, 15.0, 13.0)
    # Both midpoints sit at longitude 0: FoV* is the latitude span H / fy.
    assert pf.general_vfov(eq) == pytest.approx(20 / 10.0, abs=1e-14)
    base = pf.Pinhole.from_degrees(32, 24, vfov_deg=60, cx=18.0)
    # Scaling by 2 about the origin maps the edge midpoints onto the new edge midpoints.
    scaled = pf.Warped(base, np.diag([2.0, 2.0, 1.0]), 64, 48)
    assert pf.general_vfov(scaled) == pytest.approx(pf.general_vfov(base), abs=1e-14)
    identity = pf.Warped(base, np.eye(3), 32, 24)
    assert pf.general_vfov(identity) == pytest.approx(pf.general_vfov(base), abs=1e-15)


def test_general_vfov_undefined_is_an_error():
    # ξ = 1.5 images a disc of normalised radius 1/sqrt(ξ² − 1) ≈ 0.894; the edge midpoints
    # sit at radius 2.
    cam = pf.UnifiedSpherical(40, 40, 10.0, 10.0, 20.0, 20.0, 1.5)
    with pytest.raises(pf.InvalidInputError, match="cannot unproject the top"):
        pf.general_vfov(cam)
    with pytest.raises(pf.InvalidTypeError, match="camera must be a pfields camera"):
        pf.general_vfov("pinhole")


def test_camera_errors_hand_computed():
    gt = pf.Pinhole.from_degrees(100, 50, vfov_deg=60, roll_deg=-179, pitch_deg=-5)
    pred = pf.Pinhole.from_degrees(100, 50, vfov_deg=50, roll_deg=179, pitch_deg=10, cx=53.0)
    e = pf.camera_errors(pred, gt)
    assert e.roll_deg == pytest.approx(2.0, abs=1e-12)  # across ±180°
    assert e.pitch_deg == pytest.approx(15.0, abs=1e-12)
    expected_fov = math.degrees(_fov_star_law_of_cosines(pred)) - 60.0
    assert e.general_vfov_deg == pytest.approx(abs(expected_fov), abs=1e-10)
    assert e.rel_cx == pytest.approx(3 / 100, abs=1e-15)
    assert e.rel_cy == 0.0
    assert pf.camera_errors(gt, pred) == e
    assert pf.camera_errors(gt, gt) == pf.CameraErrors(0.0, 0.0, 0.0, 0.0, 0.0)


def test_camera_errors_principal_point_of_any_model():
    base = pf.Pinhole.from_degrees(40, 30, vfov_deg=60)
    moved = pf.Warped(base, [[1, 0, 5.0], [0, 1, -3.0], [0, 0, 1]], 40, 30)
    e = pf.camera_errors(moved, base)
    assert e.rel_cx == pytest.approx(5 / 40, abs=1e-15)
    assert e.rel_cy == pytest.approx(3 / 30, abs=1e-15)
    eq = pf.Equirectangular(40, 30, 10.0, 10.0, 22.0, 15.0)
    assert pf.camera_errors(eq, base).rel_cx == pytest.approx(2 / 40, abs=1e-15)
    # Different sizes: each principal point relative to its own image.
    half = pf.Pinhole.from_degrees(20, 15, vfov_deg=60)
    assert pf.camera_errors(half, base).rel_cx == 0.0
    with pytest.raises(pf.InvalidTypeError, match="gt must be a pfields camera"):
        pf.camera_errors(base, None)


@given(cameras(max_size=16), st.floats(-3.0, 3.0), st.floats(-1.5, 1.5))
def test_general_vfov_ignores_orientation(cam, roll, pitch):
    # FoV* is intrinsic: turning the camera changes no angle between its own rays.
    try:
        fov = pf.general_vfov(cam)
    except pf.InvalidInputError:
        with pytest.raises(pf.InvalidInputError):
            pf.general_vfov(cam.replace(roll=roll, pitch=pitch))
        return
    assert 0.0 <= fov <= math.pi
    assert pf.general_vfov(cam.replace(roll=roll, pitch=pitch)) == pytest.approx(fov, abs=1e-12)


def test_camera_errors_wrap_roll():
    cam = pf.Pinhole.from_degrees(10, 10, vfov_deg=60, roll_deg=-5)
    turned = cam.replace(roll=cam.roll + 2 * math.pi)
    assert pf.camera_errors(turned, cam).roll_deg == pytest.approx(0.0, abs=1e-12)
    flipped = cam.replace(roll=cam.roll + math.pi)
    assert pf.camera_errors(flipped, cam).roll_deg == pytest.approx(180.0, abs=1e-12)


@given(field_pairs(invalid_fraction=0.1), st.floats(0.5, 30.0))
def test_field_errors_summaries(pair, threshold_deg):
    a, b = pair
    if not (a.valid & b.valid).any():
        return
    e = pf.field_errors(a, b, threshold_deg=threshold_deg)
    both = a.valid & b.valid
    up = pf.up_error(a, b)[both]
    lat = pf.latitude_error(a, b)[both]
    assert e.pixel_count == both.sum()
    assert e.up_mean_deg == pytest.approx(math.degrees(np.mean(up)), rel=1e-12, abs=1e-12)
    assert e.latitude_median_deg == pytest.approx(
        math.degrees(np.median(lat)), rel=1e-12, abs=1e-12
    )
    # The fraction below the threshold, counted the other way round.
    below = np.sort(np.degrees(up)) < threshold_deg
    assert e.up_within == below.sum() / below.size
    assert 0.0 <= e.latitude_within <= 1.0
    np.testing.assert_array_equal(np.sort(e.up_errors), np.sort(up))


def test_point_sets_and_batches():
    # Any shape works: an (N,) point set and an (B, H, W) stack of fields.
    pred, gt = field_with_errors([1, 2, 4], [0, 0, 3])
    flat_pred, flat_gt = pred[0], gt[0]
    assert flat_pred.shape == (3,)
    np.testing.assert_allclose(np.degrees(pf.up_error(flat_pred, flat_gt)), [1, 2, 4])
    assert pf.apfd(flat_pred, flat_gt) == pytest.approx(pf.apfd(pred, gt), rel=1e-15)
    cam = pf.Pinhole.from_degrees(6, 4, vfov_deg=60, pitch_deg=10)
    f = pf.perspective_field(cam)
    stack = pf.PerspectiveField(np.stack([f.up, f.up]), np.stack([f.latitude, f.latitude + 0.01]))
    level = pf.PerspectiveField(np.stack([f.up, f.up]), np.stack([f.latitude, f.latitude]))
    assert pf.apfd(stack, level) == pytest.approx(0.5 * 0.5 * 0.01, abs=1e-15)


@given(
    st.integers(0, 2**32 - 1),
    st.sampled_from(["random", "close", "same", "opposite", "nan", "strided"]),
)
def test_float32_up_errors_take_the_complex_route_bit_for_bit(seed, kind):
    """Two float32 fields: the up error from one complex product (float64) has the bits of
    the real formula on the float64 widening — the products of float32 numbers are exact."""
    from pfields.metrics.per_pixel import _up_angle, _up_angle_of_float32

    rng = np.random.default_rng(seed)
    angle = rng.uniform(-np.pi, np.pi, (9, 11))
    other = {
        "random": rng.uniform(-np.pi, np.pi, angle.shape),
        "close": angle + 1e-7,
        "same": angle,
        "opposite": angle + np.pi,
        "nan": angle,
        "strided": angle + 0.3,
    }
    a = np.stack([np.cos(angle), np.sin(angle)], -1).astype(np.float32)
    b = np.stack([np.cos(other[kind]), np.sin(other[kind])], -1).astype(np.float32)
    if kind != "same":  # not unit: any 2-vector
        b *= rng.uniform(0.5, 2.0, angle.shape)[..., None].astype(np.float32)
    if kind == "nan":
        a[rng.random(angle.shape) < 0.3] = np.nan
    if kind == "strided":
        a, b = a[:, ::2], np.asfortranarray(b[:, ::2])
    fast = _up_angle_of_float32(a, b)
    real = _up_angle(a.astype(np.float64), b.astype(np.float64))
    assert fast.dtype == np.float64
    assert np.array_equal(fast, real, equal_nan=True)
    if kind == "same":
        assert (fast == 0.0).all()  # a × a is exactly 0
    assert np.array_equal(_up_angle_of_float32(b, a), fast, equal_nan=True)  # symmetric


def test_float32_up_errors_in_blocks_equal_the_real_formula():
    """Fields larger than one block of ``_up_angle_of_float32`` (and a short last block)."""
    from pfields.metrics.per_pixel import _BLOCK, _up_angle, _up_angle_of_float32

    rng = np.random.default_rng(7)
    shape = (3, _BLOCK // 100 + 1, 100)  # three items of a batch, > 3 blocks in all
    a = rng.normal(size=(*shape, 2)).astype(np.float32)
    b = rng.normal(size=(*shape, 2)).astype(np.float32)
    fast = _up_angle_of_float32(a, b)
    assert fast.shape == shape
    assert np.array_equal(fast, _up_angle(a.astype(np.float64), b.astype(np.float64)))
    one = _up_angle_of_float32(a[0, 0, 0], b[0, 0, 0])
    assert one.shape == ()
    assert one == fast[0, 0, 0]
