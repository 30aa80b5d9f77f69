"""The honest covariance: the FFT routes against brute force, and coverage by simulation.

``score_covariance`` and the kernel estimate are checked against direct double sums over
the samples; the sandwich against the spread of estimates on white noise; the coverage of
the reported standard errors statistically, with a fixed seed, on smooth noise with
outliers — where the textbook independent-residual formula covers a fifth of the errors
at 1σ.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import pfields as pf
from pfields.calibration import calibrate, perturb_field
from pfields.calibration.noise import noise_correlation
from pfields.calibration.prepare import best_starts, solve_image
from pfields.calibration.problem import Samples
from pfields.calibration.result import standard_errors
from pfields.calibration.uncertainty import (
    ResidualCorrelation,
    condition_number,
    correlation_matrix,
    estimate_correlation,
    independent_covariance,
    sandwich,
    score_covariance,
)
from pfields.cameras import centered_vfov

from .conftest import setup_of

NAMES = ("roll", "pitch", "vfov", "cx", "cy")


def grid_samples(rows: int, cols: int, keep: np.ndarray | None = None) -> Samples:
    """Samples on a full ``rows × cols`` grid (stride 1), optionally only where ``keep``."""
    r, c = np.mgrid[0:rows, 0:cols]
    r, c = r.ravel(), c.ravel()
    if keep is not None:
        r, c = r[keep.ravel()], c[keep.ravel()]
    n = r.size
    one = np.ones(n)
    xy = np.stack([c + 0.5, r + 0.5], axis=1).astype(float)
    up = np.tile([0.0, -1.0], (n, 1))
    return Samples(xy, up, np.zeros(n), one, one, one, np.stack([r, c], axis=1), (rows, cols), 1)


def brute_force_b(kernel: np.ndarray, samples: Samples, columns: np.ndarray) -> np.ndarray:
    """``Σ_ij V_i K(g_i − g_j) V_jᵀ`` by a double sum over the samples (both channels)."""
    n = samples.count
    lags = (kernel.shape[-1] - 1) // 2
    g = samples.grid
    b = np.zeros((columns.shape[1], columns.shape[1]))
    for i in range(n):
        d = g - g[i]  # (n, 2): g_j − g_i
        inside = (np.abs(d) <= lags).all(axis=1)
        for c in range(2):
            for c2 in range(2):
                k = np.zeros(n)
                k[inside] = kernel[c, c2, d[inside, 0] + lags, d[inside, 1] + lags]
                b += np.outer(columns[c * n + i], k @ columns[c2 * n : (c2 + 1) * n])
    return b


def valid_kernel(rng: np.random.Generator, lags: int, scale: float) -> np.ndarray:
    """A cross-covariance kernel ``K_cc'(d) = K_c'c(−d)`` with a positive lag-0 block."""
    raw = scale * rng.normal(size=(2, 2, 2 * lags + 1, 2 * lags + 1))
    kernel = 0.5 * (raw + np.transpose(raw, (1, 0, 2, 3))[:, :, ::-1, ::-1])
    kernel[:, :, lags, lags] = [[2.0, 0.3], [0.3, 1.5]]
    return kernel


def test_score_covariance_equals_the_double_sum() -> None:
    """The FFT route of ``B`` equals the direct double sum (1e-10), holes included."""
    rng = np.random.default_rng(0)
    keep = rng.random((9, 11)) < 0.8
    samples = grid_samples(9, 11, keep)
    kernel = valid_kernel(rng, 3, 0.05)
    columns = rng.normal(size=(2 * samples.count, 3))
    correlation = ResidualCorrelation(kernel, 2, 1, 1, float(samples.count), False)
    got = score_covariance(correlation, samples, columns)
    expected = brute_force_b(kernel, samples, columns)
    np.testing.assert_allclose(got, 0.5 * (expected + expected.T), rtol=1e-10, atol=1e-10)


def test_score_covariance_floor() -> None:
    """A kernel whose long-run variance is nearly 0 (strong negative correlation at lag 1)
    gives ``B`` no smaller than a tenth of the independent-residual ``B`` in any direction."""
    rng = np.random.default_rng(5)
    samples = grid_samples(30, 30)
    kernel = np.zeros((2, 2, 3, 3))
    for c in range(2):
        kernel[c, c, 1, 1] = 1.0
        kernel[c, c, 1, 0] = kernel[c, c, 1, 2] = kernel[c, c, 0, 1] = kernel[c, c, 2, 1] = -0.249
    columns = np.ones((2 * samples.count, 1)) + 0.01 * rng.normal(size=(2 * samples.count, 1))
    correlation = ResidualCorrelation(kernel, 1, 1, 1, float(samples.count), False)
    got = float(score_covariance(correlation, samples, columns)[0, 0])
    independent = float((columns.T @ columns)[0, 0])
    direct = float(brute_force_b(kernel, samples, columns)[0, 0])
    assert direct < 0.1 * independent  # the raw estimate would fall below the floor
    assert got == pytest.approx(0.1 * independent, rel=1e-9)


def test_binned_score_covariance_matches_the_pixel_sum() -> None:
    """Cells of 3 × 3 (the all-pixel route) change ``B`` only by the Jacobian's variation
    within a cell: for a smooth Jacobian and a smooth kernel, within 2 %."""
    rows = cols = 48
    samples = grid_samples(rows, cols)
    n = samples.count
    y, x = samples.grid[:, 0] / rows, samples.grid[:, 1] / cols
    columns = np.stack(
        [np.concatenate([1 + x, 0.5 - y]), np.concatenate([x * y, np.cos(2 * x)])], axis=1
    )
    d = np.arange(-12, 13)
    smooth = np.exp(-(d[:, None] ** 2 + d[None, :] ** 2) / 18.0)
    pixel = np.zeros((2, 2, 25, 25))
    pixel[0, 0] = pixel[1, 1] = smooth
    pixel[0, 0, 12, 12] += 0.2  # a white floor
    pixel[1, 1, 12, 12] += 0.2
    exact = brute_force_b(pixel, samples, columns)
    # the same kernel for cell sums of 3 × 3 pixels: K_cell(D) = Σ_{i∈I, j∈J} K(i − j)
    cell = np.zeros((2, 2, 9, 9))
    for a in range(-4, 5):
        for b in range(-4, 5):
            total = 0.0
            for i in range(3):
                for j in range(3):
                    for k in range(3):
                        for m in range(3):
                            dy, dx = 3 * a + k - i, 3 * b + m - j
                            if abs(dy) <= 12 and abs(dx) <= 12:
                                total += pixel[0, 0, dy + 12, dx + 12]
            cell[0, 0, a + 4, b + 4] = cell[1, 1, a + 4, b + 4] = total
    binned = ResidualCorrelation(cell, 2, 1, 3, float(n), False)
    got = score_covariance(binned, samples, columns)
    np.testing.assert_allclose(got, exact, rtol=0.02)
    del n


@pytest.mark.parametrize("max_pixels", [None, 1500])
def test_cell_sums_equal_the_scatter(max_pixels: int | None) -> None:
    """The cells of every grid point (block sums by ``reduceat``) and of a sparse grid
    (``bincount``) equal a scatter-add of each sample into its cell; the counts too."""
    from pfields.calibration.samples import make_samples
    from pfields.calibration.uncertainty import _cell_index, _cells

    cam = pf.Pinhole.from_degrees(131, 97, vfov_deg=70, roll_deg=5)
    samples = make_samples(pf.perspective_field(cam), None, None, max_pixels, 0.5)
    values = np.random.default_rng(3).normal(size=(3, 2 * samples.count))
    for block in (1, 4, 7):
        sums, counts = _cells(samples, values, block)
        flat, shape = _cell_index(samples, block)
        want = np.zeros((3, 2, shape[0] * shape[1]))
        np.add.at(want, (slice(None), slice(None), flat), values.reshape(3, 2, -1))
        np.testing.assert_allclose(sums, want.reshape(3, 2, *shape), rtol=0, atol=1e-12)
        expected = np.bincount(flat, minlength=shape[0] * shape[1]).reshape(shape)
        np.testing.assert_array_equal(counts, expected)


def test_kernel_estimate_equals_the_lag_products() -> None:
    """``K̂(d) = Σ_i ψ(i) ψ(i + d) / #pairs``, checked at a few lags by direct sums."""
    rng = np.random.default_rng(1)
    keep = rng.random((20, 24)) < 0.9
    samples = grid_samples(20, 24, keep)
    n = samples.count
    psi = rng.normal(size=2 * n)
    correlation = estimate_correlation(samples, psi)
    lags = correlation.lags
    g = samples.grid
    lookup = {(int(a), int(b)): k for k, (a, b) in enumerate(g)}
    d = np.arange(-lags, lags + 1, dtype=float)
    radius = np.hypot(d[:, None], d[None, :])
    window = np.clip(2.0 - radius / max(correlation.length, 1), 0.0, 1.0)
    for dy, dx in [(0, 0), (0, 1), (1, -1), (2, 0)]:
        if max(abs(dy), abs(dx)) > lags:
            continue
        pairs = [
            (i, lookup[(a + dy, b + dx)])
            for i, (a, b) in enumerate(g)
            if (a + dy, b + dx) in lookup
        ]
        for c, c2 in [(0, 0), (1, 1), (0, 1)]:
            direct = np.mean([psi[c * n + i] * psi[c2 * n + j] for i, j in pairs])
            assert correlation.kernel[c, c2, dy + lags, dx + lags] == pytest.approx(
                window[dy + lags, dx + lags] * direct, rel=1e-10, abs=1e-12
            )


def test_kernel_of_the_protocol_noise() -> None:
    """On pure protocol noise the estimated correlation follows ``noise_correlation``.

    A 90×90 image of σ = 2 px smooth noise with its 1 % white floor: the normalised
    kernel along the axes matches ``0.99 c(d)`` to 0.1 at lags 1–3 (8100 pixels correlated
    over ~7 leave ~170 independent patches: a spread of a few hundredths), and the window
    reaches at least the lag where ``c`` falls below 0.05 (7 px).
    """
    cam = pf.Pinhole.from_degrees(90, 90, vfov_deg=60)
    clean = pf.perspective_field(cam)
    noisy = perturb_field(clean, 3, sigma_px=2.0, outlier_fraction=0.0)
    d_lat = (noisy.latitude - clean.latitude).ravel()
    cross = clean.up[..., 0] * noisy.up[..., 1] - clean.up[..., 1] * noisy.up[..., 0]
    d_up = np.arctan2(cross, (clean.up * noisy.up).sum(-1)).ravel()
    correlation = estimate_correlation(grid_samples(90, 90), np.concatenate([d_up, d_lat]))
    assert correlation.block == 1
    c = noise_correlation(2.0, 10)
    first = int(np.flatnonzero(c < 0.05)[0])  # 7 px
    # the estimate's noise (~0.03 at these lags) may keep it above 0.05 a few lags longer
    assert first <= correlation.length <= first + 5
    mid = correlation.lags
    for channel in range(2):
        k = correlation.kernel[channel, channel]
        for lag in (1, 2, 3):
            for value in (k[mid, mid + lag], k[mid + lag, mid]):
                assert value / k[mid, mid] == pytest.approx(0.99 * c[lag], abs=0.1)


def test_exact_fields_have_zero_covariance() -> None:
    cam = pf.Pinhole.from_degrees(80, 60, vfov_deg=60, roll_deg=10, pitch_deg=20, cx=35.0)
    res = calibrate(pf.perspective_field(cam))
    assert res.success
    assert np.abs(res.covariance).max() < 1e-20
    assert res.correlation_length == 0.0


def test_white_noise_sandwich_matches_the_textbook_covariance() -> None:
    """Independent residuals, linear loss: the sandwich is ``σ² H⁻¹`` to within its noise."""
    cam = pf.Pinhole.from_degrees(96, 72, vfov_deg=70, roll_deg=10, pitch_deg=20, cx=40.0)
    noisy = perturb_field(pf.perspective_field(cam), 4, sigma_px=0.0, outlier_fraction=0.0)
    setup = setup_of(noisy, loss="linear", loss_scale=0.05, max_pixels=None)
    start = best_starts(setup)[0]
    fitted = solve_image(setup, [start])[1]
    assert fitted is not None
    textbook = independent_covariance(
        fitted.uncertainty.hessian, fitted.point.data_cost, 2 * setup.samples.count
    )
    ratio = np.diagonal(fitted.uncertainty.covariance) / np.diagonal(textbook)
    # the window's lag-1 terms add noise of ~√(8/N) ≈ 3 % to a variance of independent noise
    np.testing.assert_allclose(ratio, 1.0, atol=0.12)


def coverage(count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """|error| / stderr of roll, pitch, vfov, cx, cy: the sandwich's and the textbook's."""
    rng = np.random.default_rng(seed)
    sandwich_z, textbook_z = [], []
    for _ in range(count):
        w, h = 64, 48
        cam = pf.Pinhole.from_degrees(
            w,
            h,
            vfov_deg=rng.uniform(50, 100),
            roll_deg=rng.uniform(-30, 30),
            pitch_deg=rng.uniform(-30, 30),
            cx=w / 2 + rng.uniform(-0.2, 0.2) * w,
            cy=h / 2 + rng.uniform(-0.2, 0.2) * h,
        )
        field = perturb_field(pf.perspective_field(cam), rng, sigma_px=2.0)
        setup = setup_of(field)
        start = best_starts(setup)[0]
        fitted = solve_image(setup, [start])[1]
        assert fitted is not None
        est = setup.problem.camera(fitted.theta)
        error = np.array(
            [
                math.remainder(est.roll - cam.roll, 2 * math.pi),
                est.pitch - cam.pitch,
                centered_vfov(est) - centered_vfov(cam),
                est.cx - cam.cx,
                est.cy - cam.cy,
            ]
        )
        se = standard_errors(
            setup.plugin, setup.problem, fitted.theta, fitted.uncertainty.covariance
        )
        textbook = independent_covariance(
            fitted.uncertainty.hessian, fitted.point.data_cost, 2 * setup.samples.count
        )
        st = standard_errors(setup.plugin, setup.problem, fitted.theta, textbook)
        sandwich_z.append(np.abs(error) / np.array([se[n] for n in NAMES]))
        textbook_z.append(np.abs(error) / np.array([st[n] for n in NAMES]))
    return np.array(sandwich_z), np.array(textbook_z)


def test_coverage_on_smooth_noise_with_outliers() -> None:
    """The reported stderr covers 68 % / 95 % of the errors; the textbook formula does not.

    50 random 64×48 cameras, the protocol's noise at σ = 2 px (smooth over ~7 px) with 5 %
    outliers, every pixel, fixed seed: 250 normalised errors. A correct estimator's
    coverage has a spread of ~3 % here (seeds 0–5 gave 0.60–0.69 and 0.92–0.96); the band
    is [0.58, 0.78] at 1σ and [0.88, 0.99] at 2σ. The independent-residual formula covers
    ~0.2 and ~0.35 (seeds 0–5: at most 0.21 and 0.40), far outside.
    """
    z, z_textbook = coverage(50, 1)
    assert 0.58 <= float((z < 1).mean()) <= 0.78
    assert 0.88 <= float((z < 2).mean()) <= 0.99
    assert float((z_textbook < 1).mean()) < 0.45
    assert float((z_textbook < 2).mean()) < 0.7


@pytest.mark.slow
def test_coverage_per_parameter_at_every_grid() -> None:
    """The bigger version: 120 cameras, each parameter on its own.

    One parameter's coverage over 120 cameras has a spread of 4.3 % (1σ) and 2 % (2σ);
    the bands [0.55, 0.81] and [0.89, 0.99] are ±3 spreads about 68 % and 95 %. (Seed 2
    gives 0.57–0.72 and 0.92–0.95; the textbook formula 0.1–0.3.)
    """
    z, z_textbook = coverage(120, 2)
    one, two = (z < 1).mean(axis=0), (z < 2).mean(axis=0)
    assert ((one >= 0.55) & (one <= 0.81)).all(), dict(zip(NAMES, one, strict=True))
    assert ((two >= 0.89) & (two <= 0.99)).all(), dict(zip(NAMES, two, strict=True))
    assert ((z_textbook < 1).mean(axis=0) < 0.45).all()


def test_sandwich_singular_and_helpers() -> None:
    h = np.diag([1.0, 1e-30])
    cov, determined = sandwich(h, np.eye(2))
    assert not determined
    assert np.isinf(cov).all()
    cov, determined = sandwich(np.diag([4.0, 1.0]), np.diag([4.0, 1.0]))
    assert determined
    np.testing.assert_allclose(cov, np.diag([0.25, 1.0]))
    c = np.array([[4.0, 2.0], [2.0, 9.0]])
    np.testing.assert_allclose(correlation_matrix(c), [[1.0, 1 / 3], [1 / 3, 1.0]])
    with warnings.catch_warnings():  # a rounding-negative variance: NaN, no warning
        warnings.simplefilter("error")
        r = correlation_matrix(np.array([[4.0, 1e-18], [1e-18, -1e-17]]))
    np.testing.assert_array_equal(r, [[1.0, np.nan], [np.nan, np.nan]])
    assert condition_number(np.diag([2.0, 50.0])) == pytest.approx(1.0)
    assert condition_number(np.array([[1.0, 0.99], [0.99, 1.0]])) == pytest.approx(199.0)
    assert math.isinf(condition_number(np.diag([1.0, 0.0])))
