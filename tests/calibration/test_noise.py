"""The noise protocol: stationary smooth noise with a white floor, and its exact correlation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter

import pfields as pf
from pfields.calibration import perturb_field
from pfields.calibration.noise import gaussian_kernel, noise_correlation


def angle_noise(
    clean: pf.PerspectiveField, noisy: pf.PerspectiveField
) -> tuple[np.ndarray, np.ndarray]:
    cross = clean.up[..., 0] * noisy.up[..., 1] - clean.up[..., 1] * noisy.up[..., 0]
    return np.arctan2(cross, (clean.up * noisy.up).sum(-1)), noisy.latitude - clean.latitude


@pytest.mark.parametrize("sigma", [0.7, 2.0, 5.5])
def test_kernel_is_scipys(sigma: float) -> None:
    """The filter equals ``scipy.ndimage.gaussian_filter``'s (its response to a delta)."""
    k = gaussian_kernel(sigma)
    delta = np.zeros(k.size + 6)
    delta[delta.size // 2] = 1.0
    response = gaussian_filter(delta, sigma, mode="constant")
    mid = delta.size // 2
    r = (k.size - 1) // 2
    np.testing.assert_allclose(k, response[mid - r : mid + r + 1], atol=1e-15)
    assert k.sum() == pytest.approx(1.0)


def test_correlation_sequence() -> None:
    c = noise_correlation(3.0, 40)
    assert c[0] == 1.0
    assert np.all(np.diff(c[:20]) < 0)
    assert np.all(c[2 * 12 + 1 :] == 0)  # zero beyond twice the radius ⌊4σ + 0.5⌋ = 12
    # a Gaussian filter of σ makes a Gaussian correlation of √2 σ (to its truncation)
    d = np.arange(10)
    np.testing.assert_allclose(c[:10], np.exp(-(d**2) / (4 * 9.0)), atol=2e-4)
    np.testing.assert_array_equal(noise_correlation(0.0, 4), [1, 0, 0, 0])


def test_perturbed_field_statistics() -> None:
    """Standard deviation, correlation and stationarity of one 240×240 realisation.

    The correlation at lag 1 and 3 matches ``(1 − f) c(d)`` to 0.05 (57 600 pixels
    correlated over ~12 px).
    """
    cam = pf.Pinhole.from_degrees(240, 240, vfov_deg=60, roll_deg=5, pitch_deg=10)
    clean = pf.perspective_field(cam)
    noisy = perturb_field(clean, 11, noise_deg=2.0, sigma_px=3.0, outlier_fraction=0.0)
    c = noise_correlation(3.0, 5)
    for d in angle_noise(clean, noisy):
        assert math.degrees(float(d.std())) == pytest.approx(2.0, rel=0.08)
        z = d / d.std()
        for lag in (1, 3):
            rho = float(np.mean(z[:, :-lag] * z[:, lag:]))
            assert rho == pytest.approx(0.99 * c[lag], abs=0.05)
    again = perturb_field(clean, 11, noise_deg=2.0, sigma_px=3.0, outlier_fraction=0.0)
    np.testing.assert_array_equal(again.up, noisy.up)


def test_noise_is_stationary_at_the_border() -> None:
    """Per-pixel variance over 300 realisations: the border pixels' equals the middle's.

    Filtering with reflecting borders (pfields 0.1) gives the corner pixel of σ = 3 px
    noise ~1.9× the variance of the middle (it sees mirrored copies of the same white
    noise); the padded canvas gives 1 within the estimate's spread (~8 % per pixel, ~3 %
    for a row).
    """
    cam = pf.Pinhole.from_degrees(32, 32, vfov_deg=60)
    clean = pf.perspective_field(cam)
    rng = np.random.default_rng(0)
    samples = np.array(
        [
            angle_noise(clean, perturb_field(clean, rng, sigma_px=3.0, outlier_fraction=0.0))[1]
            for _ in range(300)
        ]
    )
    variance = samples.var(axis=0)
    middle = float(variance[12:20, 12:20].mean())
    for edge in (variance[0], variance[-1], variance[:, 0], variance[:, -1]):
        assert float(edge.mean()) / middle == pytest.approx(1.0, abs=0.1)
    assert float(variance[0, 0]) / middle == pytest.approx(1.0, abs=0.35)
    reflect = np.array([gaussian_filter(rng.standard_normal((32, 32)), 3.0) for _ in range(300)])
    rv = reflect.var(axis=0)
    assert float(rv[0, 0]) / float(rv[12:20, 12:20].mean()) > 1.5  # the artefact


def test_white_floor_and_outliers() -> None:
    cam = pf.Pinhole.from_degrees(200, 150, vfov_deg=60, roll_deg=5, pitch_deg=10)
    clean = pf.perspective_field(cam)
    smooth = perturb_field(clean, 2, sigma_px=4.0, outlier_fraction=0.0, white_fraction=0.0)
    floored = perturb_field(clean, 2, sigma_px=4.0, outlier_fraction=0.0, white_fraction=0.3)
    for field, white in ((smooth, 0.0), (floored, 0.3)):
        _, d = angle_noise(clean, field)
        z = d / d.std()
        # the lag-1 correlation drops by the white fraction
        rho = float(np.mean(z[:, :-1] * z[:, 1:]))
        assert rho == pytest.approx((1 - white) * noise_correlation(4.0, 2)[1], abs=0.04)
    outliers = perturb_field(clean, 5, noise_deg=0.0, outlier_fraction=0.05)
    moved = ~np.isclose(outliers.latitude, clean.latitude, atol=1e-12)
    assert 0.04 < moved.mean() < 0.06
    assert perturb_field(clean.astype(np.float32), 1).dtype == np.float32
    white = perturb_field(clean, 3, sigma_px=0.0, outlier_fraction=0.0)
    _, d = angle_noise(clean, white)
    z = d / d.std()
    assert abs(float(np.mean(z[:, :-1] * z[:, 1:]))) < 0.02


def test_bad_arguments() -> None:
    field = pf.perspective_field(pf.Pinhole.from_degrees(20, 20, vfov_deg=60))
    with pytest.raises(pf.InvalidInputError, match="white_fraction"):
        perturb_field(field, 0, white_fraction=1.5)
    with pytest.raises(pf.InvalidInputError, match="sigma_px"):
        perturb_field(field, 0, sigma_px=-1.0)
