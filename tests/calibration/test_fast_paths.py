"""The cheap routes of a noisy every-pixel ``calibrate`` (issue 24), each against the plain one.

The robust weights and normal equations in blocks against whole-length ``loss_weights`` and
products; the pinhole's ``atan(s/c)`` against ``arctan2`` (quadrants, signed zeros, NaN) and
its residuals against the camera's own fields; the covariance's tile sums against
``np.add.reduceat``; the complete-grid thinning against the modulo rule; ``residual_warning``
against the median; the model check's declared special case against the evaluated one.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import pfields as pf
from pfields.calibration import calibrate, diagnostics, perturb_field, solver
from pfields.calibration.fit import LARGE_RESIDUAL, ImageFit, residual_warning
from pfields.calibration.pinhole import _angle, pinhole_residuals
from pfields.calibration.plugins import calibration_for
from pfields.calibration.prepare import DEFAULT_LOSS_SCALE, best_starts, solve_image
from pfields.calibration.problem import Problem, Samples, generic_residuals
from pfields.calibration.samples import make_samples, thin_grid
from pfields.calibration.uncertainty import _block_sums
from pfields.cameras import MODELS, IntrinsicCamera

from .conftest import setup_of

LOSSES = ("linear", "huber", "soft_l1", "cauchy", "arctan")


@pytest.mark.parametrize("loss", LOSSES)
@pytest.mark.parametrize("with_jacobian", [False, True])
def test_robust_normal_equals_the_whole_length_products(
    monkeypatch: pytest.MonkeyPatch, loss: str, with_jacobian: bool
) -> None:
    rng = np.random.default_rng(3)
    m, p = 2500, 5
    r = rng.normal(0, 0.08, m)
    r[::97] = 3.0  # outliers: curvature weights clipped at 0
    jac = np.asfortranarray(rng.normal(size=(m, p))) if with_jacobian else None
    cost, d1, curvature = solver.loss_weights(r, loss, 0.05)
    monkeypatch.setattr(solver, "_BLOCK", 300)  # a short last block
    got_cost, got_d1, got_curvature, normal = solver.robust_normal(r, jac, loss, 0.05)
    assert got_cost == pytest.approx(cost, rel=1e-13)
    np.testing.assert_allclose(got_d1, d1, rtol=1e-15)
    np.testing.assert_allclose(got_curvature, curvature, rtol=1e-15, atol=1e-300)
    if jac is None:
        assert normal is None
        return
    assert normal is not None
    hessian, grad = normal
    np.testing.assert_allclose(hessian, (jac * curvature[:, None]).T @ jac, rtol=1e-12)
    np.testing.assert_allclose(grad, jac.T @ (d1 * r), rtol=1e-12, atol=1e-12)


def test_cauchy_curvature_is_the_generic_formula() -> None:
    z = np.concatenate([np.linspace(0.0, 0.99, 50), np.linspace(1.0, 40.0, 50)])
    r = 0.05 * np.sqrt(z)
    _, d1, curvature = solver.loss_weights(r, "cauchy", 0.05)
    z = (r / 0.05) ** 2
    _, e1, e2 = solver.robust_rho(z, "cauchy")
    np.testing.assert_allclose(d1, e1, rtol=1e-15)
    np.testing.assert_allclose(curvature, np.maximum(e1 + 2 * z * e2, 0.0), atol=1e-15)


def test_angle_is_atan2_everywhere() -> None:
    rng = np.random.default_rng(0)
    s = np.concatenate([rng.normal(size=400), rng.normal(size=100) * 1e-300])
    c = np.concatenate([rng.normal(size=400), rng.normal(size=100)])
    zeros = np.array([0.0, -0.0, 0.0, -0.0, 1.0, -1.0, 1.0, -1.0, np.nan, 1.0, np.inf, 0.0])
    partner = np.array([1.0, 1.0, -1.0, -1.0, 0.0, 0.0, -0.0, -0.0, 1.0, np.nan, 1.0, 0.0])
    s, c = np.concatenate([s, zeros]), np.concatenate([c, partner])
    out = np.empty_like(s)
    with np.errstate(divide="ignore", invalid="ignore"):
        _angle(s, c, out)
    expected = np.arctan2(s, c)
    np.testing.assert_array_equal(np.isnan(out), np.isnan(expected))
    ok = ~np.isnan(expected)
    np.testing.assert_allclose(out[ok], expected[ok], rtol=4e-16, atol=0)
    np.testing.assert_array_equal(np.signbit(out[ok]), np.signbit(expected[ok]))


@pytest.mark.parametrize("fy_over_fx", [1.0, 1.3])
def test_pinhole_residuals_are_the_cameras_fields(fy_over_fx: float) -> None:
    """The closed form against ``generic_residuals`` (``perspective_at`` of the camera),
    with observations whose up vectors point every way (the ``atan2`` fallback)."""
    rng = np.random.default_rng(1)
    cam = pf.Pinhole(64, 48, 40.0, 40.0 * fy_over_fx, 30.0, 26.0, roll=0.3, pitch=-0.5)
    problem = Problem(pf.Pinhole, 64, 48, fy_over_fx != 1.0, True, True, 32.0, 24.0)
    xy = rng.uniform(0, 1, (3000, 2)) * [64, 48]
    angle = rng.uniform(-math.pi, math.pi, 3000)
    up = np.stack([np.cos(angle), np.sin(angle)], axis=1)
    latitude = rng.uniform(-1.5, 1.5, 3000)
    w = rng.uniform(0.5, 2.0, 3000)
    samples = Samples(xy, up, latitude, np.sqrt(w), np.sqrt(0.5 * w), w)
    theta = problem.pack_camera(cam)
    fast = pinhole_residuals(problem, samples, theta)[0]
    np.testing.assert_allclose(fast, generic_residuals(problem, samples, theta), atol=2e-14)
    assert np.array_equal(fast, pinhole_residuals(problem, samples, theta, jacobian=True)[0])


@pytest.mark.parametrize(("height", "width", "block"), [(320, 320, 5), (7, 9, 2), (11, 13, 4)])
def test_block_sums_are_reduceat(height: int, width: int, block: int) -> None:
    images = np.random.default_rng(2).normal(size=(3, height, width))
    rows, cols = np.arange(0, height, block), np.arange(0, width, block)
    expected = np.add.reduceat(np.add.reduceat(images, rows, axis=1), cols, axis=2)
    np.testing.assert_allclose(_block_sums(images, block), expected, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize(("height", "width", "most"), [(320, 320, 4096), (61, 97, 500)])
def test_thinning_a_complete_grid_is_the_modulo_rule(height: int, width: int, most: int) -> None:
    cam = pf.Pinhole.from_degrees(width, height, vfov_deg=60)
    samples = make_samples(pf.perspective_field(cam), None, None, None, 0.5)
    assert samples.grid is not None
    thinned, index = thin_grid(samples, most)
    # the general route: the same grid with its first sample dropped (no longer complete)
    rest = dataclasses.replace(
        samples,
        xy=samples.xy[1:],
        up=samples.up[1:],
        latitude=samples.latitude[1:],
        sqrt_up=samples.sqrt_up[1:],
        sqrt_latitude=samples.sqrt_latitude[1:],
        weight=samples.weight[1:],
        grid=samples.grid[1:],
    )
    _, general = thin_grid(rest, most)
    np.testing.assert_array_equal(index[index > 0], general + 1)
    assert thinned.count <= most
    assert thinned.grid is not None
    assert thinned.grid_shape is not None
    assert np.array_equal(thinned.grid, np.argwhere(np.ones(thinned.grid_shape, bool)))


def test_make_samples_normalises_and_weighs_as_before() -> None:
    cam = pf.Pinhole.from_degrees(40, 30, vfov_deg=60, roll_deg=20, pitch_deg=-10)
    field = pf.perspective_field(cam, dtype=np.float32)
    samples = make_samples(field, None, None, None, 0.3)
    up = field.up.reshape(-1, 2).astype(np.float64)
    np.testing.assert_allclose(samples.up, up / np.hypot(up[:, :1], up[:, 1:]), rtol=3e-16)
    np.testing.assert_array_equal(samples.sqrt_up, np.sqrt(2 * 0.3 * np.ones(1200)))
    np.testing.assert_array_equal(samples.sqrt_latitude, np.sqrt(2 * 0.7 * np.ones(1200)))
    np.testing.assert_array_equal(samples.grid, np.argwhere(np.ones((30, 40), bool)))


def _median_warning(samples: Samples, residuals: np.ndarray) -> bool:
    weights = np.concatenate([samples.sqrt_up, samples.sqrt_latitude])
    used = weights > 0
    return bool(used.any()) and np.median(np.abs(residuals[used] / weights[used])) > LARGE_RESIDUAL


def test_residual_warning_is_the_median_rule() -> None:
    rng = np.random.default_rng(4)
    for trial in range(300):
        n = int(rng.integers(1, 12))
        w = rng.choice([0.0, 0.5, 1.0, 2.0], size=n)
        samples = Samples(np.zeros((n, 2)), np.ones((n, 2)), np.zeros(n), np.sqrt(w), np.sqrt(w), w)
        errors = rng.choice([0.5, 0.9, 1.0, 1.1, 2.0], size=2 * n) * LARGE_RESIDUAL
        if trial % 3 == 0:  # exactly half above: the mean of the middle two decides
            errors = np.where(np.arange(2 * n) % 2 == 0, 0.9, 1.3) * LARGE_RESIDUAL
        residuals = errors * np.concatenate([samples.sqrt_up, samples.sqrt_latitude])
        got = residual_warning(samples, residuals) is not None
        assert got == _median_warning(samples, residuals), (w, errors)


@pytest.mark.parametrize("which", ["noisy pinhole", "fisheye"])
def test_declared_special_case_gives_the_evaluated_score(which: str) -> None:
    """The pinhole fit's residuals as every extended model's at its defaults: the score
    tests' reductions are the evaluated ones (far below the threshold or far above)."""
    cam: pf.Camera
    if which == "fisheye":
        cam = pf.UnifiedSpherical.from_fov(96, 72, math.radians(110), xi=0.6, roll=0.1, pitch=0.2)
    else:
        cam = pf.Pinhole.from_degrees(96, 72, vfov_deg=80, roll_deg=-10, pitch_deg=15, cx=40.0)
    field = perturb_field(pf.perspective_field(cam), 2, sigma_px=2.0)
    setup = setup_of(field, max_pixels=None)
    fitted = solve_image(setup, best_starts(setup))[1]
    assert fitted is not None
    restricted = diagnostics._restricted(setup, fitted)
    assert restricted is not None
    assert restricted.samples.count <= diagnostics.SCORE_PIXELS
    checked = 0
    for cls in MODELS.values():
        if not issubclass(cls, IntrinsicCamera) or "pinhole" not in cls.special_cases:
            continue
        problem, extra = diagnostics._extended(setup.problem, cls)
        test = ImageFit(
            problem, calibration_for(cls), restricted.samples, "cauchy", DEFAULT_LOSS_SCALE
        )
        theta = diagnostics._embed(setup.problem, problem, fitted.point.theta)
        evaluated = diagnostics._score_test(restricted, test, theta, extra)
        declared = diagnostics._score_test(restricted, test, theta, extra, declared=True)
        assert evaluated is not None
        assert declared is not None
        # the forward differences' base differs by rounding (4e-16 rad): a secant of 1e-6
        # moves by ~1e-9, which matters only where the effect is of second order
        tolerance = 1e-4 * diagnostics.MODEL_CHECK_REDUCTION
        assert declared.reduction == pytest.approx(evaluated.reduction, rel=1e-3, abs=tolerance)
        checked += 1
    assert checked >= 6


def test_noisy_every_pixel_fit_is_the_default_grids_neighbour() -> None:
    """Every pixel of a noisy 320² field: converged, and within its standard errors of the
    default grid's fit of the same field (the coarse pass starts it)."""
    cam = pf.Pinhole.from_degrees(320, 320, vfov_deg=70, roll_deg=10, pitch_deg=-20, cx=144.0)
    noisy = perturb_field(pf.perspective_field(cam), 0, sigma_px=8.0)
    full = calibrate(noisy, max_pixels=None)
    grid = calibrate(noisy)
    assert full.success, full.message
    assert not full.warnings
    for name in ("roll", "pitch", "cx", "cy"):
        delta = abs(getattr(full.camera, name) - getattr(grid.camera, name))
        assert delta < full.stderr[name], name
