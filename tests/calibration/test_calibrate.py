"""Tests of pfields.calibration: round trips, equivariance, noise, degenerate and bad inputs.

Tolerances: clean float64 fields are fitted to zero residual, so parameters come back to
~1e-9 rad / 1e-7 px (the solver stops at relative steps of 1e-10); the stated bounds of
the noisy tests are derived in their docstrings.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import pfields as pf
from pfields import testing as pft
from pfields.calibration import CalibrationResult, calibrate, perturb_field
from pfields.calibration.equirectangular import equirectangular_residuals
from pfields.calibration.pinhole import pinhole_residuals
from pfields.calibration.problem import Problem, Samples, generic_residuals, normalise_angles
from pfields.calibration.unified import unified_residuals
from pfields.testing.assertions import angle_difference

ANGLE_TOL = 1e-8  # rad, clean fields
PIXEL_TOL = 1e-6  # px, clean fields (relative to the size below)


def field_of(cam: pf.Camera, **kwargs: object) -> pf.PerspectiveField:
    """``perspective_field``, silencing a foundation overflow warning at subnormal pitch.

    (``fields._mark_pinhole_zenith`` divides by ``az = sin(pitch)`` when it is tiny but
    non-zero; the result is right, only the warning is spurious.)
    """
    with np.errstate(over="ignore"):
        return pf.perspective_field(cam, **kwargs)  # type: ignore[arg-type]


def angle_error(a: float, b: float) -> float:
    return abs(float(angle_difference(a, b)))


def assert_pinhole_close(est: pf.Camera, cam: pf.Camera, angle: float, pixel: float) -> None:
    assert type(est) is type(cam)
    assert angle_error(est.roll, cam.roll) < angle, (est, cam)
    assert angle_error(est.pitch, cam.pitch) < angle, (est, cam)
    size = max(cam.width, cam.height)
    for name in ("fx", "fy", "cx", "cy"):
        assert abs(getattr(est, name) - getattr(cam, name)) < pixel * size, (name, est, cam)


# -- clean round trips, every model -----------------------------------------------------


@given(cam=pft.cameras(["pinhole"], min_size=6, max_size=40))
def test_round_trip_pinhole(cam: pf.Pinhole) -> None:
    res = calibrate(field_of(cam))
    assert res.success, res.message
    assert res.camera is not None
    assert_pinhole_close(res.camera, cam, ANGLE_TOL, PIXEL_TOL)
    # scaled covariance: ~0 on an exact field
    assert res.stderr["roll"] < 1e-8
    assert res.stderr["cx"] < 1e-6


@given(cam=pft.cameras(["pinhole"], min_size=8, max_size=32), separate=st.booleans())
def test_round_trip_pinhole_separate_focals(cam: pf.Pinhole, separate: bool) -> None:
    aspect = 1.3
    cam = pf.Pinhole(
        cam.width, cam.height, cam.fx * aspect, cam.fy, cam.cx, cam.cy, cam.roll, cam.pitch
    )
    res = calibrate(field_of(cam), separate_focals=True)
    assert res.success, res.message
    assert res.parameter_names == ("roll", "pitch", "log_fx", "log_fy", "cx", "cy")
    assert_pinhole_close(res.camera, cam, ANGLE_TOL, PIXEL_TOL)


@given(cam=pft.cameras(["pinhole"], min_size=8, max_size=32))
def test_round_trip_fixed_principal_point(cam: pf.Pinhole) -> None:
    # holding the principal point at the true one (from ``initial``) is exact too
    centred = cam.replace(cx=cam.width / 2, cy=cam.height / 2)
    res = calibrate(field_of(centred), estimate_principal_point=False)
    assert res.success, res.message
    assert res.parameter_names == ("roll", "pitch", "log_focal")
    assert_pinhole_close(res.camera, centred, ANGLE_TOL, PIXEL_TOL)


@settings(max_examples=25)
@given(
    cam=pft.cameras(
        ["unified"], min_size=12, max_size=32, vfov=(math.radians(40), math.radians(120))
    )
)
def test_round_trip_unified(cam: pf.UnifiedSpherical) -> None:
    res = calibrate(field_of(cam), model="unified")
    assert res.success, res.message
    est = res.camera
    assert isinstance(est, pf.UnifiedSpherical)
    assert_pinhole_close(est, cam, 1e-7, 1e-6)
    assert abs(est.xi - cam.xi) < 1e-6


def equirectangular_expected(cam: pf.Equirectangular) -> pf.Equirectangular:
    """The same field with ``cx = W/2``: the camera turned about its own y axis.

    Longitudes shift by ``Δ = (cx − W/2)/f``, so rays and world up rotate by ``R_y(Δ)``:
    ``a' = (ax cos Δ + az sin Δ, ay, −ax sin Δ + az cos Δ)``.
    """
    d = (cam.cx - cam.width / 2) / cam.fx
    ax, ay, az = cam.up_direction
    a = (ax * math.cos(d) + az * math.sin(d), ay, -ax * math.sin(d) + az * math.cos(d))
    roll, pitch = pf.roll_pitch_from_up(a)
    return cam.replace(cx=cam.width / 2, roll=roll, pitch=pitch)  # type: ignore[return-value]


@settings(max_examples=30)
@given(cam=pft.cameras(["equirectangular"], min_size=10, max_size=32))
def test_round_trip_equirectangular(cam: pf.Equirectangular) -> None:
    field = field_of(cam)
    res = calibrate(field, model="equirectangular")
    assert res.success, res.message
    assert "cx" not in res.parameter_names
    expected = equirectangular_expected(cam)
    pft.assert_fields_close(
        field_of(expected), field, up_atol=1e-9, latitude_atol=1e-9
    )  # the gauge transform is exact
    assert_pinhole_close(res.camera, expected, 1e-7, 1e-6)


def test_float32_and_float64_agree_on_noisy_fields() -> None:
    """The fit runs in float64: a float32 copy of a noisy field moves the estimate only by
    the field's rounding (~3e-8 rad per value), far below the noise-driven error."""
    cam = pf.Pinhole.from_degrees(96, 72, vfov_deg=65, roll_deg=12, pitch_deg=-25, cx=40.0)
    noisy = perturb_field(field_of(cam), 2)
    a = calibrate(noisy).camera
    b = calibrate(noisy.astype(np.float32)).camera
    assert_pinhole_close(b, a, 1e-5, 1e-5)


def test_float32_field() -> None:
    cam = pf.Pinhole.from_degrees(96, 72, vfov_deg=65, roll_deg=12, pitch_deg=-25, cx=40.0)
    res = calibrate(field_of(cam, dtype=np.float32))
    # float32 field values carry ~3e-8 rad of rounding; the fit averages it
    assert res.success
    assert_pinhole_close(res.camera, cam, 1e-5, 1e-5)


# -- sign conventions and hard geometry ---------------------------------------------------


@pytest.mark.parametrize(
    ("roll_deg", "pitch_deg"),
    [
        (0.0, 0.0),  # vanishing point at infinity
        (30.0, 0.0),
        (170.0, 10.0),  # upside down
        (-135.0, -40.0),
        (180.0, 0.0),
        (5.0, 88.0),  # vanishing point inside the image
        (-60.0, -89.0),
    ],
)
def test_hard_orientations(roll_deg: float, pitch_deg: float) -> None:
    cam = pf.Pinhole.from_degrees(
        80, 60, vfov_deg=70, roll_deg=roll_deg, pitch_deg=pitch_deg, cx=44.0, cy=27.0
    )
    res = calibrate(field_of(cam))
    assert res.success, res.message
    # near ±90° pitch the roll is nearly a rotation about the optical axis; still exact here
    assert_pinhole_close(res.camera, cam, 1e-7, 1e-6)


@pytest.mark.parametrize(("cx", "cy"), [(-150.0, 30.0), (260.0, -90.0), (40.0, 400.0)])
def test_principal_point_outside_image(cx: float, cy: float) -> None:
    cam = pf.Pinhole.from_degrees(100, 80, vfov_deg=50, roll_deg=-8, pitch_deg=15, cx=cx, cy=cy)
    res = calibrate(field_of(cam))
    assert res.success, res.message
    assert_pinhole_close(res.camera, cam, 1e-7, 1e-6)


def test_normalise_angles() -> None:
    for roll, pitch in [(0.3, 2.0), (-1.0, -2.5), (7.0, 4.0), (0.0, -math.pi)]:
        r, p = normalise_angles(roll, pitch)
        assert -math.pi / 2 <= p <= math.pi / 2
        assert -math.pi < r <= math.pi
        # the world-up formula itself: up_direction takes only a camera's angles
        raw = [
            -math.sin(roll) * math.cos(pitch),
            -math.cos(roll) * math.cos(pitch),
            math.sin(pitch),
        ]
        np.testing.assert_allclose(pf.up_direction(r, p), raw, atol=1e-15)


# -- equivariance: crop and flips ------------------------------------------------------------


def crop_field(field: pf.PerspectiveField, x0: int, y0: int, w: int, h: int) -> pf.PerspectiveField:
    return field[y0 : y0 + h, x0 : x0 + w]


def hflip_field(field: pf.PerspectiveField) -> pf.PerspectiveField:
    up = field.up[:, ::-1].copy()
    up[..., 0] *= -1
    return pf.PerspectiveField(up, field.latitude[:, ::-1], field.valid[:, ::-1])


def vflip_field(field: pf.PerspectiveField) -> pf.PerspectiveField:
    up = field.up[::-1].copy()
    up[..., 1] *= -1
    return pf.PerspectiveField(up, field.latitude[::-1], field.valid[::-1])


def hflip_camera(cam: pf.Pinhole) -> pf.Pinhole:
    return cam.replace(cx=cam.width - cam.cx, roll=-cam.roll)  # type: ignore[return-value]


def vflip_camera(cam: pf.Pinhole) -> pf.Pinhole:
    roll, pitch = normalise_angles(math.pi - cam.roll, cam.pitch)
    return cam.replace(cy=cam.height - cam.cy, roll=roll, pitch=pitch)  # type: ignore[return-value]


def test_flip_helpers_follow_the_law() -> None:
    cam = pf.Pinhole.from_degrees(30, 20, vfov_deg=60, roll_deg=20, pitch_deg=30, cx=12.0)
    field = field_of(cam)
    for flip_f, flip_c in ((hflip_field, hflip_camera), (vflip_field, vflip_camera)):
        pft.assert_fields_close(
            flip_f(field), field_of(flip_c(cam)), up_atol=1e-12, latitude_atol=1e-12
        )


@given(
    cam=pft.cameras(["pinhole"], min_size=16, max_size=40),
    box=st.tuples(st.floats(0, 0.5), st.floats(0, 0.5), st.floats(0.4, 1), st.floats(0.4, 1)),
)
def test_crop_equivariance(cam: pf.Pinhole, box: tuple[float, float, float, float]) -> None:
    x0, y0 = int(box[0] * cam.width), int(box[1] * cam.height)
    w = max(4, min(cam.width - x0, int(box[2] * cam.width)))
    h = max(4, min(cam.height - y0, int(box[3] * cam.height)))
    if x0 + w > cam.width or y0 + h > cam.height:
        x0, y0 = cam.width - w, cam.height - h
    field = field_of(cam)
    full = calibrate(field).camera
    cropped = calibrate(crop_field(field, x0, y0, w, h)).camera
    expected = pf.Pinhole(w, h, full.fx, full.fy, full.cx - x0, full.cy - y0, full.roll, full.pitch)
    assert_pinhole_close(cropped, expected, 1e-7, 1e-6)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_flip_equivariance_on_noisy_fields(seed: int) -> None:
    """With every pixel used, the robust cost of a flipped field is the flipped cost.

    Same minimum up to the solver's stopping tolerance (relative steps 1e-10).
    """
    rng = np.random.default_rng(seed)
    cam = pf.Pinhole.from_degrees(
        48,
        40,
        vfov_deg=rng.uniform(40, 90),
        roll_deg=rng.uniform(-30, 30),
        pitch_deg=rng.uniform(-50, 50),
        cx=float(rng.uniform(15, 33)),
        cy=float(rng.uniform(12, 28)),
    )
    field = perturb_field(field_of(cam), rng, sigma_px=2.0)
    est = calibrate(field, max_pixels=None).camera
    for flip_f, flip_c in ((hflip_field, hflip_camera), (vflip_field, vflip_camera)):
        flipped = calibrate(flip_f(field), max_pixels=None).camera
        assert_pinhole_close(flipped, flip_c(est), 1e-6, 1e-6)


@pytest.mark.parametrize("which", ["crop", "hflip", "vflip", "rot90-1", "rot90-2", "rot90-3"])
def test_equivariance_with_transforms_module(which: str) -> None:
    """``calibrate(t.field(F)) == t.camera(calibrate(F))`` with pfields.transforms.

    Runs once the transforms module exists (it is written in parallel; the hand-made
    crop and flips above cover the same law until then). Flips and quarter turns permute
    the pixels, so on a noisy field with every pixel used the minimum moves with them
    (solver tolerance); a crop drops pixels, so it is checked on a clean field (exact).
    """
    transforms = pytest.importorskip("pfields.transforms")
    rng = np.random.default_rng(4)
    cam = pf.Pinhole.from_degrees(48, 36, vfov_deg=70, roll_deg=25, pitch_deg=-35, cx=20.0, cy=21.0)
    clean = field_of(cam)
    if which == "crop":
        t, field = transforms.Crop(7, 5, 30, 24), clean
    else:
        field = perturb_field(clean, rng, sigma_px=2.0)
        if which == "hflip":
            t = transforms.HFlip()
        elif which == "vflip":
            t = transforms.VFlip()
        else:
            t = transforms.Rot90(int(which[-1]))
    est = calibrate(field, max_pixels=None)
    moved = calibrate(t.field(field), max_pixels=None)
    assert est.success, est.message
    assert moved.success, moved.message
    assert_pinhole_close(moved.camera, t.camera(est.camera), 1e-6, 1e-6)


# -- noisy fields -------------------------------------------------------------------------


def test_noisy_field_within_bounds() -> None:
    """The benchmark protocol (smooth 2° noise, 5% outliers) on one camera, fixed seed.

    Bounds: over seeds 0–7 of this camera the errors reached 0.73° (roll), 1.19° (pitch),
    1.10° (vfov) and 0.020 / 0.012 of the width (cx / cy); the bounds are 1.5× those. The
    standard errors are honest for this smooth noise (σ = 8 px): 0.48–0.75° for roll over
    those seeds, and every error within 3 of them.
    """
    cam = pf.Pinhole.from_degrees(320, 240, vfov_deg=70, roll_deg=15, pitch_deg=-20, cx=180.0)
    noisy = perturb_field(field_of(cam), np.random.default_rng(7))
    res = calibrate(noisy)
    assert res.success, res.message
    est = res.camera
    errors = {
        "roll": angle_error(est.roll, cam.roll),
        "pitch": angle_error(est.pitch, cam.pitch),
        "vfov": abs(est.vfov - cam.vfov),
    }
    assert math.degrees(errors["roll"]) < 1.1
    assert math.degrees(errors["pitch"]) < 1.8
    assert math.degrees(errors["vfov"]) < 1.65
    assert abs(est.cx - cam.cx) < 0.03 * 320
    assert abs(est.cy - cam.cy) < 0.02 * 320
    for name, error in errors.items():
        assert math.radians(0.3) < res.stderr[name] < math.radians(1.2)
        assert error < 3 * res.stderr[name]
    assert res.correlation_length > 8  # the noise is smooth over ~σ√2 · 3.5 px


def test_robust_loss_resists_outliers() -> None:
    """20% outliers and no other noise: the default (Cauchy) loss stays within 0.1°, Huber
    within 0.75°, plain least squares does not.

    Outliers have latitude U[−90°, 90°] and random up directions: the linear loss averages
    them in (errors of degrees); Huber bounds each one's pull at ``loss_scale`` (3°) but
    the latitude outliers' pulls do not cancel (their residuals are skewed unless the true
    latitude is 0); Cauchy's pull falls off with the error. Over seeds 0–7: Cauchy ≤ 0.046°,
    Huber ≤ 0.49°, linear ≥ 5.5°.
    """
    cam = pf.Pinhole.from_degrees(120, 90, vfov_deg=60, roll_deg=-10, pitch_deg=25, cy=40.0)
    field = perturb_field(
        field_of(cam), np.random.default_rng(3), noise_deg=0.0, outlier_fraction=0.2
    )

    def error(c: pf.Camera) -> float:
        return max(angle_error(c.roll, cam.roll), angle_error(c.pitch, cam.pitch))

    robust = error(calibrate(field).camera)
    huber = error(calibrate(field, loss="huber").camera)
    linear = error(calibrate(field, loss="linear").camera)
    assert math.degrees(robust) < 0.1
    assert math.degrees(huber) < 0.75
    assert linear > 3 * huber


def test_weights_and_mask() -> None:
    """Zero weight or a False mask on the outliers makes the fit exact again."""
    cam = pf.Pinhole.from_degrees(64, 48, vfov_deg=60, roll_deg=5, pitch_deg=10, cx=30.0)
    clean = field_of(cam)
    noisy = perturb_field(clean, 0, noise_deg=0.0, outlier_fraction=0.3)
    good = np.isclose(noisy.latitude, clean.latitude, atol=1e-12)
    for kwargs in ({"mask": good}, {"weights": good.astype(float) * 3.0}):
        res = calibrate(noisy, loss="linear", **kwargs)
        assert res.success, res.message
        assert res.pixel_count == int(good.sum())
        assert_pinhole_close(res.camera, cam, 1e-7, 1e-6)


def test_what_each_half_of_the_field_determines() -> None:
    """Latitudes alone determine a pinhole (the closed form says so); up vectors alone
    give only the vertical vanishing point (2 numbers), so ``weight=1`` is singular."""
    cam = pf.Pinhole.from_degrees(80, 60, vfov_deg=60, roll_deg=20, pitch_deg=30, cx=45.0)
    field = field_of(cam)
    latitude_only = calibrate(field, up_weight=0.0)
    assert latitude_only.success, latitude_only.message
    assert_pinhole_close(latitude_only.camera, cam, 1e-9, 1e-9)
    up_only = calibrate(field, up_weight=1.0)
    assert not up_only.success
    assert "does not determine" in up_only.message


def test_weights_scale_does_not_matter() -> None:
    cam = pf.Pinhole.from_degrees(80, 60, vfov_deg=60, roll_deg=20, pitch_deg=30, cx=45.0)
    noisy = perturb_field(field_of(cam), 3)
    w = np.random.default_rng(0).uniform(0.1, 2.0, noisy.shape)
    a, b = calibrate(noisy, weights=w).camera, calibrate(noisy, weights=7.0 * w).camera
    pft.assert_cameras_close(a, b, angle_atol=1e-12, pixel_atol=1e-9)


# -- cropped cameras: the centred variant is biased, the default is not ----------------------


def test_centred_variant_is_biased_on_crops() -> None:
    cam = pf.Pinhole.from_degrees(400, 300, vfov_deg=60, roll_deg=10, pitch_deg=20)
    field = field_of(cam)
    crop = crop_field(field, 220, 40, 160, 200)  # principal point far left of the crop
    truth = pf.Pinhole(160, 200, cam.fx, cam.fy, cam.cx - 220, cam.cy - 40, cam.roll, cam.pitch)
    default = calibrate(crop).camera
    centred = calibrate(crop, estimate_principal_point=False).camera
    assert_pinhole_close(default, truth, 1e-7, 1e-6)
    assert math.degrees(angle_error(centred.roll, truth.roll)) > 5


# -- analytic Jacobian ---------------------------------------------------------------------


@pytest.mark.parametrize("separate", [False, True])
@pytest.mark.parametrize("estimate_pp", [False, True])
@given(cam=pft.cameras(["pinhole"], min_size=8, max_size=24), seed=st.integers(0, 2**16))
@settings(max_examples=20)
def test_pinhole_jacobian_matches_finite_differences(
    cam: pf.Pinhole, seed: int, separate: bool, estimate_pp: bool
) -> None:
    """Analytic Jacobian vs central differences (step 1e-6: error ~1e-12/1e-6 + h²)."""
    rng = np.random.default_rng(seed)
    problem = Problem(
        pf.Pinhole, cam.width, cam.height, separate, estimate_pp, estimate_pp, cam.cx, cam.cy
    )
    xy = rng.uniform(0, 1, (50, 2)) * [cam.width, cam.height]
    field = pf.perspective_at(cam, xy)
    keep = field.valid & (np.abs(field.latitude) < math.radians(85))
    # observations from a slightly different camera so residuals are non-zero but small
    other = cam.replace(roll=cam.roll + 0.05, fx=cam.fx * 1.1, fy=cam.fy * 1.1)
    obs = pf.perspective_at(other, xy[keep])
    ok = obs.valid
    n = int(ok.sum())
    w = rng.uniform(0.5, 2.0, n)
    samples = Samples(xy[keep][ok], obs.up[ok], obs.latitude[ok], np.sqrt(w), np.sqrt(w * 0.5), w)
    theta = problem.pack_camera(cam)
    _, jac = pinhole_residuals(problem, samples, theta, jacobian=True)
    assert jac is not None
    h = 1e-6
    numeric = np.empty_like(jac)
    for k in range(problem.size):
        step = np.zeros(problem.size)
        step[k] = h * max(1.0, abs(theta[k]))
        plus = pinhole_residuals(problem, samples, theta + step)[0]
        minus = pinhole_residuals(problem, samples, theta - step)[0]
        numeric[:, k] = (plus - minus) / (2 * step[k])
    scale = np.abs(numeric).max(axis=0) + 1e-3
    np.testing.assert_array_less(np.abs(jac - numeric).max(axis=0) / scale, 1e-5)


# -- the closed-form start on its own -------------------------------------------------------


def samples_of(field: pf.PerspectiveField) -> Samples:
    w = field.shape[1]
    idx = np.flatnonzero(field.valid)
    xy = np.stack([idx % w + 0.5, idx // w + 0.5], axis=1)
    one = np.ones(idx.size)
    return Samples(xy, field.up.reshape(-1, 2)[idx], field.latitude.reshape(-1)[idx], one, one, one)


@given(cam=pft.cameras(["pinhole"], min_size=8, max_size=32))
def test_closed_forms_are_exact(cam: pf.Pinhole) -> None:
    """The latitude closed form recovers K and a; the vanishing point is K·a with its sign.

    Independent of the solver: exact fields in, exact values out (the null vector comes
    from a Gram matrix, so ~1e-7 relative rather than 1e-15).
    """
    from pfields.calibration import initial as _initial

    field = field_of(cam)
    samples = samples_of(field)
    problem = Problem(
        pf.Pinhole, cam.width, cam.height, False, True, True, cam.width / 2, cam.height / 2
    )
    frame = _initial._frame(problem, samples)
    solution = _initial.conic(problem, samples, frame)
    assert solution is not None
    fx, fy, cx, cy, a = solution
    s = frame.scale
    assert abs(fx * s - cam.fx) < 1e-6 * cam.fx
    assert fy == fx
    assert abs(cx * s + frame.ox - cam.cx) < 1e-6 * s
    assert abs(cy * s + frame.oy - cam.cy) < 1e-6 * s
    np.testing.assert_allclose(a, cam.up_direction, atol=1e-6)
    # the vanishing point: K a in normalised coordinates, same sign (roll never flipped)
    v = _initial.vanishing_point(samples, frame)
    assert v is not None
    k = np.array(
        [
            [cam.fx / s, 0, (cam.cx - frame.ox) / s],
            [0, cam.fy / s, (cam.cy - frame.oy) / s],
            [0, 0, 1],
        ]
    )
    expected = k @ cam.up_direction
    expected /= np.linalg.norm(expected)
    np.testing.assert_allclose(v / np.linalg.norm(v), expected, atol=1e-6)


def test_centred_vfov_matches_each_model() -> None:
    from pfields.cameras import centered_vfov

    pin = pf.Pinhole.from_degrees(90, 60, vfov_deg=73, cx=10.0, cy=50.0)
    assert abs(centered_vfov(pin) - pin.vfov) < 1e-14
    uni = pf.UnifiedSpherical.from_fov(90, 60, math.radians(150), xi=1.2, cx=40.0)
    assert abs(centered_vfov(uni) - math.radians(150)) < 1e-12
    equ = pf.Equirectangular(90, 60, 20.0, 25.0, 45.0, 30.0)
    assert abs(centered_vfov(equ) - 60 / 25.0) < 1e-14
    with pytest.raises(pf.InvalidTypeError):
        centered_vfov("pinhole")  # type: ignore[arg-type]


def test_standard_errors_match_the_spread_on_white_noise() -> None:
    """With white noise and the linear loss the scaled covariance is the right one.

    40 fields of 1° white noise (no outliers, every pixel used): the empirical standard
    deviation of each estimate over the seeds divided by the median reported stderr lies
    in [0.7, 1.4] (the sample standard deviation of 40 draws is within ±11% at 1σ).
    """
    cam = pf.Pinhole.from_degrees(64, 48, vfov_deg=70, roll_deg=10, pitch_deg=20, cx=30.0, cy=26.0)
    clean = field_of(cam)
    names = ("roll", "pitch", "focal", "cx", "cy")
    estimates, stderrs = [], []
    for seed in range(40):
        noisy = perturb_field(clean, seed, noise_deg=1.0, sigma_px=0.0, outlier_fraction=0.0)
        res = calibrate(noisy, loss="linear", max_pixels=None)
        est = res.camera
        estimates.append([est.roll, est.pitch, est.fx, est.cx, est.cy])
        stderrs.append([res.stderr[n] for n in names])
    ratio = np.std(estimates, axis=0, ddof=1) / np.median(stderrs, axis=0)
    assert np.all((ratio > 0.7) & (ratio < 1.4)), dict(zip(names, ratio, strict=True))


def test_inputs_are_not_modified() -> None:
    cam = pf.Pinhole.from_degrees(40, 30, vfov_deg=60, roll_deg=5)
    field = perturb_field(field_of(cam), 0)
    weights = np.random.default_rng(0).uniform(0, 1, field.shape)
    mask = np.ones(field.shape, bool)
    copies = (field.up.copy(), field.latitude.copy(), weights.copy(), mask.copy())
    calibrate(field, weights=weights, mask=mask)
    for before, after in zip(copies, (field.up, field.latitude, weights, mask), strict=True):
        np.testing.assert_array_equal(before, after)


@pytest.mark.parametrize("separate", [False, True])
@pytest.mark.parametrize("estimate_pp", [False, True])
@given(
    cam=pft.cameras(["unified"], min_size=8, max_size=24, parameters={"xi": (0.05, 2.0)}),
    seed=st.integers(0, 2**16),
)
@settings(max_examples=20)
def test_unified_jacobian_matches_finite_differences(
    cam: pf.UnifiedSpherical, seed: int, separate: bool, estimate_pp: bool
) -> None:
    """The unified closed form equals the generic kernel path (1e-12) and its analytic
    Jacobian matches central differences (step 1e-6, relative 1e-5)."""
    rng = np.random.default_rng(seed)
    problem = Problem(
        pf.UnifiedSpherical,
        cam.width,
        cam.height,
        separate,
        estimate_pp,
        estimate_pp,
        cam.cx,
        cam.cy,
        own=("xi",),
    )
    xy = rng.uniform(0, 1, (50, 2)) * [cam.width, cam.height]
    other = cam.replace(roll=cam.roll + 0.05, fx=cam.fx * 1.05, fy=cam.fy * 1.05, xi=cam.xi * 0.9)
    obs = pf.perspective_at(other, xy)
    truth = pf.perspective_at(cam, xy)
    ok = obs.valid & truth.valid & (np.abs(truth.latitude) < math.radians(85))
    n = int(ok.sum())
    w = rng.uniform(0.5, 2.0, n)
    samples = Samples(xy[ok], obs.up[ok], obs.latitude[ok], np.sqrt(w), np.sqrt(w * 0.5), w)
    theta = problem.pack_camera(cam)
    values, jac = unified_residuals(problem, samples, theta, jacobian=True)
    assert jac is not None
    np.testing.assert_allclose(values, generic_residuals(problem, samples, theta), atol=1e-12)
    numeric = np.empty_like(jac)
    for k in range(problem.size):
        step = np.zeros(problem.size)
        step[k] = 1e-6 * max(1.0, abs(theta[k]))
        plus = unified_residuals(problem, samples, theta + step)[0]
        minus = unified_residuals(problem, samples, theta - step)[0]
        numeric[:, k] = (plus - minus) / (2 * step[k])
    scale = np.abs(numeric).max(axis=0) + 1e-3
    np.testing.assert_array_less(np.abs(jac - numeric).max(axis=0) / scale, 1e-5)


@pytest.mark.parametrize("separate", [False, True])
@pytest.mark.parametrize("estimate_cy", [False, True])
@given(cam=pft.cameras(["equirectangular"], min_size=8, max_size=24), seed=st.integers(0, 2**16))
@settings(max_examples=20)
def test_equirectangular_jacobian_matches_finite_differences(
    cam: pf.Equirectangular, seed: int, separate: bool, estimate_cy: bool
) -> None:
    """As for the unified model: kernel path to 1e-12, central differences to 1e-5."""
    rng = np.random.default_rng(seed)
    cam = cam.replace(fx=cam.fx * 1.2)  # type: ignore[assignment]
    problem = Problem(
        pf.Equirectangular, cam.width, cam.height, separate, False, estimate_cy, cam.cx, cam.cy
    )
    xy = rng.uniform(0, 1, (50, 2)) * [cam.width, cam.height]
    other = cam.replace(roll=cam.roll + 0.05, fx=cam.fx * 1.05, fy=cam.fy * 1.05)
    obs = pf.perspective_at(other, xy)
    truth = pf.perspective_at(cam, xy)
    ok = obs.valid & truth.valid & (np.abs(truth.latitude) < math.radians(85))
    n = int(ok.sum())
    w = rng.uniform(0.5, 2.0, n)
    samples = Samples(xy[ok], obs.up[ok], obs.latitude[ok], np.sqrt(w), np.sqrt(w * 0.5), w)
    theta = problem.pack_camera(cam)
    values, jac = equirectangular_residuals(problem, samples, theta, jacobian=True)
    assert jac is not None
    np.testing.assert_allclose(values, generic_residuals(problem, samples, theta), atol=1e-12)
    numeric = np.empty_like(jac)
    for k in range(problem.size):
        step = np.zeros(problem.size)
        step[k] = 1e-6 * max(1.0, abs(theta[k]))
        plus = equirectangular_residuals(problem, samples, theta + step)[0]
        minus = equirectangular_residuals(problem, samples, theta - step)[0]
        numeric[:, k] = (plus - minus) / (2 * step[k])
    scale = np.abs(numeric).max(axis=0) + 1e-3
    np.testing.assert_array_less(np.abs(jac - numeric).max(axis=0) / scale, 1e-5)


# -- degenerate and bad inputs --------------------------------------------------------------


def invalid_field(h: int = 20, w: int = 30) -> pf.PerspectiveField:
    return pf.PerspectiveField(np.full((h, w, 2), np.nan), np.full((h, w), np.nan))


def test_all_invalid_field_fails_softly() -> None:
    res = calibrate(invalid_field())
    assert isinstance(res, CalibrationResult)
    assert not res.success
    assert "no usable pixels" in res.message
    assert res.camera is None
    assert math.isnan(res.cost)
    assert np.isinf(res.covariance).all()


@pytest.mark.parametrize("model", ["pinhole", "unified", "equirectangular"])
def test_degenerate_inputs_fail_softly(model: str) -> None:
    cam = pf.Pinhole.from_degrees(30, 20, vfov_deg=60, pitch_deg=10)
    field = field_of(cam)
    # everything masked / zero weight
    assert not calibrate(field, model=model, mask=np.zeros(field.shape, bool)).success
    assert not calibrate(field, model=model, weights=np.zeros(field.shape)).success
    # a single usable pixel
    one = np.zeros(field.shape, bool)
    one[3, 4] = True
    res = calibrate(field, model=model, mask=one)
    assert not res.success
    assert "too few" in res.message
    # a constant field is no camera's field; pinhole and unified fits run to its limit
    # (an infinite focal), where the Jacobian is singular; the equirectangular fit stops
    # in a poor local minimum instead, which its standard errors flag (tens of degrees)
    flat = pf.PerspectiveField(np.tile([0.0, -1.0], (20, 30, 1)), np.full((20, 30), 0.2))
    res = calibrate(flat, model=model)
    if model == "equirectangular":
        assert max(res.stderr["roll"], res.stderr["pitch"]) > math.radians(5), res.stderr
    else:
        assert not res.success, res.message


def test_non_convergence_is_reported() -> None:
    cam = pf.Pinhole.from_degrees(60, 40, vfov_deg=60, roll_deg=20, pitch_deg=30)
    field = perturb_field(field_of(cam), 0)
    start = pf.Pinhole.from_degrees(60, 40, vfov_deg=100, roll_deg=-20)
    res = calibrate(field, initial=start, max_iterations=1)
    assert not res.success
    assert "did not converge" in res.message
    assert res.camera is not None


def test_result_fields_and_initial() -> None:
    cam = pf.UnifiedSpherical.from_fov(40, 30, math.radians(100), xi=0.8, roll=0.2, pitch=-0.3)
    field = field_of(cam)
    start = pf.Pinhole(40, 30, 20.0, 20.0, 20.0, 15.0, roll=0.1, pitch=-0.2)
    res = calibrate(field, model="unified", initial=start)
    assert res.success, res.message
    pft.assert_cameras_close(
        res.initial_camera, pf.UnifiedSpherical(40, 30, 20.0, 20.0, 20.0, 15.0, 0.0, 0.1, -0.2)
    )
    assert res.parameter_names == ("roll", "pitch", "log_focal", "cx", "cy", "xi")
    assert set(res.stderr) == {"roll", "pitch", "vfov", "focal", "cx", "cy", "xi"}
    assert res.covariance.shape == (6, 6)
    assert res.iterations >= 1
    assert res.nfev >= res.iterations
    assert res.elapsed > 0
    assert_pinhole_close(res.camera, cam, 1e-7, 1e-6)


def test_bad_inputs_raise() -> None:
    cam = pf.Pinhole.from_degrees(30, 20, vfov_deg=60)
    field = field_of(cam)
    with pytest.raises(pf.InvalidTypeError, match="PerspectiveField"):
        calibrate(np.zeros((20, 30, 2)))  # type: ignore[arg-type]
    with pytest.raises(pf.InvalidInputError, match="image field"):
        calibrate(pf.perspective_at(cam, np.ones((5, 2))))
    with pytest.raises(pf.InvalidInputError, match="model must be one of"):
        calibrate(field, model="fisheye")  # type: ignore[arg-type]
    with pytest.raises(pf.InvalidInputError, match="loss must be one of"):
        calibrate(field, loss="l2")  # type: ignore[arg-type]
    with pytest.raises(pf.InvalidInputError, match=r"weights must have the field's shape"):
        calibrate(field, weights=np.ones((20, 31)))
    with pytest.raises(pf.InvalidInputError, match="weights must be ≥ 0"):
        calibrate(field, weights=-np.ones((20, 30)))
    with pytest.raises(pf.InvalidInputError, match="weights must be finite"):
        calibrate(field, weights=np.full((20, 30), np.nan))
    with pytest.raises(pf.InvalidTypeError, match="mask must be a bool"):
        calibrate(field, mask=np.ones((20, 30)))
    with pytest.raises(pf.InvalidInputError, match="mask must have"):
        calibrate(field, mask=np.ones((2, 3), bool))
    with pytest.raises(pf.InvalidInputError, match=r"weight must lie in \[0, 1\]"):
        calibrate(field, up_weight=1.5)
    with pytest.raises(pf.InvalidInputError, match="max_pixels"):
        calibrate(field, max_pixels=0)
    with pytest.raises(pf.InvalidInputError, match="loss_scale"):
        calibrate(field, loss_scale=0.0)
    with pytest.raises(pf.InvalidInputError, match="initial camera is"):
        calibrate(field, initial=pf.Pinhole.from_degrees(31, 20, vfov_deg=60))
    with pytest.raises(pf.InvalidTypeError, match="initial must be"):
        calibrate(field, initial="pinhole")  # type: ignore[arg-type]
    with pytest.raises(pf.InvalidInputError, match="Equirectangular"):
        calibrate(field, model="equirectangular", initial=cam)
    with pytest.raises(pf.InvalidInputError, match="outlier_fraction"):
        perturb_field(field, 0, outlier_fraction=2.0)
    with pytest.raises(pf.InvalidInputError, match="noise_deg"):
        perturb_field(field, 0, noise_deg=-1.0)
    with pytest.raises(pf.InvalidTypeError, match="PerspectiveField"):
        perturb_field(np.zeros((4, 4)), 0)  # type: ignore[arg-type]
    with pytest.raises(pf.InvalidInputError, match="image field"):
        perturb_field(pf.perspective_at(cam, np.ones((5, 2))), 0)


def test_subsample_grid() -> None:
    cam = pf.Pinhole.from_degrees(100, 80, vfov_deg=60)
    field = field_of(cam)
    assert calibrate(field, max_pixels=None).pixel_count == 8000
    for limit in (1, 7, 500, 2000, 7999):
        n = calibrate(field, max_pixels=limit).pixel_count
        assert 0 < n <= limit
    assert calibrate(field, max_pixels=2000).pixel_count == 50 * 40  # stride 2


# -- command line ---------------------------------------------------------------------------


def test_cli_text_and_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import json

    from pfields.cli import main

    cam = pf.Pinhole.from_degrees(64, 48, vfov_deg=55, roll_deg=-12, pitch_deg=8, cx=30.0)
    path = pf.save_field(tmp_path / "field.npz", field_of(cam))
    assert main(["calibrate", str(path)]) == 0
    text = capsys.readouterr().out
    assert "roll_deg" in text
    assert "-12.000000" in text
    assert main(["calibrate", str(path), "--json", "--max-pixels", "0"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["success"] is True
    assert report["pixel_count"] == 64 * 48
    assert abs(report["values"]["pitch_deg"] - 8.0) < 1e-7
    assert abs(report["values"]["vfov_deg"] - 55.0) < 1e-7
    assert abs(report["values"]["cx"] - 30.0) < 1e-6
    assert report["stderr"]["roll_deg"] < 1e-6
    pf.Pinhole(**{k: v for k, v in report["camera"].items() if k != "model"})
    assert main(["calibrate", str(path), "--model", "unified", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert abs(report["values"]["xi"]) < 1e-6
    assert main(["calibrate", str(path), "--fixed-principal-point"]) == 0
    assert "(fixed)" in capsys.readouterr().out
    assert main(["calibrate", str(path), "--separate-focals", "--loss", "cauchy", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert set(report["values"]) >= {"fx", "fy"}
    assert abs(report["values"]["fx"] - cam.fx) < 1e-6


def test_cli_failure_status(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from pfields.cli import main

    path = pf.save_field(tmp_path / "bad.npz", invalid_field())
    assert main(["calibrate", str(path)]) == 1
    assert "FAILED" in capsys.readouterr().out
    assert main(["calibrate", str(tmp_path / "missing.npz")]) == 2
    assert "error" in capsys.readouterr().err
