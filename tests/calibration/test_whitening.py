"""GLS whitening of correlated residuals (``calibrate(..., whiten=True)``)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import toeplitz

import pfields as pf
from pfields.calibration import perturb_field
from pfields.calibration.noise import noise_correlation
from pfields.calibration.prepare import Setup
from pfields.calibration.whitening import Channel, Whitening, estimate_whitening

from .conftest import setup_of

ROWS, COLS = 9, 11
SMOOTH = 0.9


def _model() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A separable correlation (σ = 1.5 grid steps, 10 % white): ``kx``, ``ky``, ``Σ``."""
    kx, ky = noise_correlation(1.5, COLS), noise_correlation(1.5, ROWS)
    sigma = SMOOTH * np.kron(toeplitz(ky), toeplitz(kx)) + (1 - SMOOTH) * np.eye(ROWS * COLS)
    return kx, ky, sigma


def _whitening(holes: np.ndarray) -> Whitening:
    kx, ky, _ = _model()
    channel = Channel.separable(kx, ky, SMOOTH, holes)
    keep_pixel = np.ones(ROWS * COLS)
    keep_pixel[holes] = 0.0
    flat = np.arange(ROWS * COLS)
    return Whitening((channel, None), flat, (ROWS, COLS), np.tile(keep_pixel, 2))


def test_the_separable_whitening_is_the_inverse_square_root() -> None:
    _, _, sigma = _model()
    whitening = _whitening(np.zeros(0, dtype=np.intp))
    n = ROWS * COLS
    units = np.vstack([np.eye(n), np.zeros((n, n))])
    w = whitening.apply(units)[:n]  # the up channel's matrix
    np.testing.assert_allclose(w, w.T, atol=1e-12)
    np.testing.assert_allclose(w @ sigma @ w, np.eye(n), atol=1e-9)
    # the latitude channel (no model) is left as it is
    r = np.random.default_rng(0).standard_normal(2 * n)
    np.testing.assert_array_equal(whitening.apply(r)[n:], r[n:])


def test_imputed_holes_give_the_gls_form_of_the_kept_residuals() -> None:
    """``‖ε‖² = r_oᵀ Σ_oo⁻¹ r_o``: the holes' residuals neither count nor leak."""
    _, _, sigma = _model()
    n = ROWS * COLS
    rng = np.random.default_rng(1)
    holes = np.sort(rng.choice(n, 12, replace=False))
    whitening = _whitening(holes)
    kept = np.setdiff1d(np.arange(n), holes)
    inverse = np.linalg.inv(sigma[np.ix_(kept, kept)])
    for _ in range(3):
        r = rng.standard_normal(2 * n)
        r[holes] = 1e3 * rng.standard_normal(holes.size)  # gross: must not matter
        eps = whitening.apply(r)[:n]
        gls = r[kept] @ inverse @ r[kept]
        assert abs(eps @ eps - gls) <= 1e-9 * gls
    # a Jacobian's columns go through the same operator
    columns = rng.standard_normal((2 * n, 3))
    np.testing.assert_allclose(
        whitening.apply(columns)[:, 1], whitening.apply(columns[:, 1]), atol=1e-12
    )


def _setup(field: pf.PerspectiveField) -> Setup:
    return setup_of(field, max_iterations=50)


def test_independent_residuals_are_not_whitened() -> None:
    """White noise: the fit's lag-1 correlation is ~0 (±0.02 at 2,000 pixels), below 0.05."""
    cam = pf.Pinhole.from_degrees(96, 72, vfov_deg=60, roll_deg=5, pitch_deg=-10)
    field = perturb_field(pf.perspective_field(cam), 3, sigma_px=0, white_fraction=1)
    fit = pf.calibrate(field, check_model=False)
    setup = _setup(field)
    theta = setup.problem.pack_camera(fit.camera)
    residuals = setup.plugin.residuals(setup.problem, setup.samples, theta)[0]
    assert estimate_whitening(setup.samples, residuals, reject=True) is None
    white = pf.calibrate(field, check_model=False, whiten=True)
    assert "whitened" not in white.message
    assert white.camera == fit.camera
    np.testing.assert_array_equal(white.covariance, fit.covariance)


def test_whiten_is_exact_on_clean_fields() -> None:
    cam = pf.Pinhole.from_degrees(96, 72, vfov_deg=70, roll_deg=8, pitch_deg=-20, cx=40.0, cy=30.0)
    res = pf.calibrate(pf.perspective_field(cam), whiten=True)
    assert res.success
    assert abs(res.camera.roll - cam.roll) < 1e-10
    assert abs(res.camera.cx - cam.cx) < 1e-8


def test_whitening_a_lens_model_refits_and_reports() -> None:
    cam = pf.BrownConrady(96, 72, 70.0, 70.0, 47.0, 37.0, k1=-0.1, roll=0.1, pitch=-0.2)
    field = perturb_field(pf.perspective_field(cam), 5, sigma_px=3)
    plain = pf.calibrate(field, model="brown_conrady", estimate=("k1",), check_model=False)
    white = pf.calibrate(
        field, model="brown_conrady", estimate=("k1",), check_model=False, whiten=True
    )
    assert white.success
    assert white.nfev > plain.nfev  # the GLS refit ran
    assert "whitened: GLS" in white.message
    assert "whitened" not in plain.message
    assert white.camera.roll != plain.camera.roll
    for k in ("roll", "pitch", "k1"):
        assert 0 < white.stderr[k] < math.inf
    assert abs(white.camera.roll - cam.roll) < 4 * white.stderr["roll"]


@pytest.mark.slow
def test_gls_beats_least_squares_on_correlated_noise_with_honest_errors() -> None:
    """30 cameras 96×72, 2° noise smooth over 3 px, 5 % outliers (fixed seed).

    The GLS errors in units of the least-squares standard errors (roll, pitch, cx, cy
    pooled): over seeds 0–5 their RMS is 0.83–0.94 of least squares' (mean 0.88, spread
    ±0.05), so < 1 fails only for a whitening that does not help (a hole left at 0 gave
    1.3). Coverage of the 120 GLS errors by its own standard errors: within ±3 binomial
    spreads of an honest 68 % / 95 % ([0.55, 0.81] / [0.88, 1]); measured 0.63–0.68 /
    0.93–0.97 over the seeds.
    """
    rng = np.random.default_rng(0)
    size = (96, 72)
    ratio_num, ratio_den, z = [], [], []
    names = ("roll", "pitch", "cx", "cy")
    for _ in range(30):
        cam = pf.Pinhole.from_degrees(
            *size,
            vfov_deg=rng.uniform(40, 100),
            roll_deg=rng.uniform(-30, 30),
            pitch_deg=rng.uniform(-30, 30),
            cx=size[0] / 2 + rng.uniform(-0.2, 0.2) * size[0],
            cy=size[1] / 2 + rng.uniform(-0.2, 0.2) * size[1],
        )
        field = perturb_field(pf.perspective_field(cam), rng, sigma_px=3)
        ols = pf.calibrate(field, check_model=False)
        gls = pf.calibrate(field, check_model=False, whiten=True)
        assert gls.success
        for name in names:
            scale = ols.stderr[name]
            e_gls = getattr(gls.camera, name) - getattr(cam, name)
            e_ols = getattr(ols.camera, name) - getattr(cam, name)
            ratio_num.append((e_gls / scale) ** 2)
            ratio_den.append((e_ols / scale) ** 2)
            z.append(abs(e_gls) / gls.stderr[name])
    assert math.sqrt(sum(ratio_num) / sum(ratio_den)) < 1.0
    cover = np.array(z)
    assert 0.55 <= (cover <= 1).mean() <= 0.81
    assert 0.88 <= (cover <= 2).mean() <= 1.0


def test_too_many_holes_to_impute_are_said_not_whitened() -> None:
    """Every pixel of 160×120 with 5 % outliers: ~960 holes, beyond ``MAX_WORK``."""
    cam = pf.Pinhole.from_degrees(160, 120, vfov_deg=60, roll_deg=5, pitch_deg=-10)
    field = perturb_field(pf.perspective_field(cam), 1, sigma_px=4)
    plain = pf.calibrate(field, check_model=False, max_pixels=None)
    white = pf.calibrate(field, check_model=False, max_pixels=None, whiten=True)
    assert "not whitened" in white.message
    assert "not whitened" not in plain.message
    assert white.camera == plain.camera


def test_latitudes_alone_are_whitened_alone() -> None:
    """``up_weight=0``: the up residuals have weight 0, so only the latitude channel has a
    model (a pixel without an up residual is not a hole of the latitude channel)."""
    cam = pf.Pinhole.from_degrees(96, 72, vfov_deg=60, roll_deg=5, pitch_deg=-10)
    field = perturb_field(pf.perspective_field(cam), 2, sigma_px=3)
    res = pf.calibrate(field, up_weight=0.0, check_model=False, whiten=True)
    assert res.success
    assert "whitened: GLS" in res.message
    assert "up white" in res.message
    assert abs(res.camera.roll - cam.roll) < 4 * res.stderr["roll"]
