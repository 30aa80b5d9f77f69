"""The noisy-field protocol of the calibration benchmark: stationary smooth noise and outliers.

The smooth noise is white Gaussian noise filtered with a Gaussian of ``sigma_px`` pixels on
a canvas larger than the image by the filter's radius on every side, then cropped: every
pixel of the image sees a full filter window, so the noise is *stationary* — its covariance
depends only on the offset between two pixels, at the border as in the middle. (Filtering
the image itself with reflecting borders, as pfields 0.1 did, makes the noise mirror-
symmetric across the border, so it is smooth *across* the border while the field has a
kink there; an estimator whitened with that covariance can exploit the artefact and reach
errors no real prediction allows.) A small white floor (``white_fraction`` of the variance)
keeps the covariance well conditioned, as every real prediction has some pixel noise.

[`noise_correlation`][pfields.calibration.noise.noise_correlation] gives the exact
correlation of the smooth part, so the Cramér–Rao bound of the protocol can be computed
(``benchmarks/calibrate.py``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._checks import check_finite, check_rng, check_unit_interval
from ..errors import InvalidInputError
from ..fields import PerspectiveField, check_field

__all__ = ["gaussian_kernel", "noise_correlation", "perturb_field"]

#: The Gaussian filter is cut at this many standard deviations (scipy's ``truncate``).
TRUNCATE = 4.0


def gaussian_kernel(sigma_px: float) -> NDArray[np.float64]:
    """The normalised 1-D Gaussian filter of the smooth noise, radius ``⌊4σ + 0.5⌋``.

    Parameters
    ----------
    sigma_px : float
        Standard deviation in pixels, ``> 0``.

    Returns
    -------
    ndarray, shape (2 r + 1,)
        ``exp(−x²/2σ²)`` for ``x = −r … r``, summing to 1 (the kernel of
        ``scipy.ndimage.gaussian_filter`` with ``truncate=4``).
    """
    radius = int(TRUNCATE * sigma_px + 0.5)
    x = np.arange(-radius, radius + 1, dtype=np.float64)
    k = np.exp(-0.5 * (x / sigma_px) ** 2)
    out: NDArray[np.float64] = k / k.sum()
    return out


def noise_correlation(sigma_px: float, length: int) -> NDArray[np.float64]:
    """Correlation of the smooth noise along one axis at lags ``0 … length − 1`` pixels.

    The smooth noise of [`perturb_field`][pfields.calibration.perturb_field] is separable: the
    correlation between pixels ``(i, j)`` and ``(i', j')`` is
    ``c(|i − i'|) · c(|j − j'|)`` with ``c`` this sequence, and the whole noise (with its
    white floor ``f``) has correlation ``(1 − f) · c(Δi) c(Δj) + f · [Δi = Δj = 0]``.

    Parameters
    ----------
    sigma_px : float
        The filter's standard deviation in pixels (``0``: white noise, ``c = (1, 0, …)``).
    length : int
        Number of lags, ``≥ 1``.

    Returns
    -------
    ndarray, shape (length,)
        ``c(d) = Σ_x k(x) k(x + d) / Σ_x k(x)²`` for the kernel ``k`` of
        [`gaussian_kernel`][pfields.calibration.noise.gaussian_kernel]; ``c(0) = 1``, zero
        beyond twice the kernel's radius.
    """
    out = np.zeros(length)
    if sigma_px <= 0:
        out[0] = 1.0
        return out
    k = gaussian_kernel(sigma_px)
    full = np.correlate(k, k, mode="full")[k.size - 1 :]
    n = min(length, full.size)
    out[:n] = full[:n] / full[0]
    return out


def _smooth_noise(
    rng: np.random.Generator,
    shape: tuple[int, int],
    sigma_px: float,
    std: float,
    white_fraction: float,
) -> NDArray[np.float64]:
    """Stationary noise of standard deviation ``std``: smooth part plus a white floor."""
    h, w = shape
    if sigma_px <= 0:
        out: NDArray[np.float64] = std * rng.standard_normal(shape)
        return out
    from scipy.ndimage import correlate1d

    k = gaussian_kernel(sigma_px)
    r = (k.size - 1) // 2
    canvas = rng.standard_normal((h + 2 * r, w + 2 * r))
    # "valid" filtering: every kept pixel sees the whole window (the border mode is unused)
    smooth = correlate1d(canvas, k, axis=0, mode="constant")[r : r + h]
    smooth = correlate1d(smooth, k, axis=1, mode="constant")[:, r : r + w]
    smooth *= 1.0 / float(k @ k)  # unit variance: Var = (Σ k²)² for the separable filter
    out = std * math.sqrt(1.0 - white_fraction) * smooth
    if white_fraction > 0:
        out += std * math.sqrt(white_fraction) * rng.standard_normal(shape)
    return out


def perturb_field(
    field: PerspectiveField,
    rng: np.random.Generator | int | None = None,
    *,
    noise_deg: float = 2.0,
    sigma_px: float = 8.0,
    outlier_fraction: float = 0.05,
    white_fraction: float = 0.01,
) -> PerspectiveField:
    """A field with stationary smooth Gaussian noise and outliers (the benchmark protocol).

    Parameters
    ----------
    field : PerspectiveField
        An image field, ``up (H, W, 2)``, ``latitude (H, W)``.
    rng : numpy.random.Generator or int or None, optional
        Random generator or seed (``numpy.random.default_rng(rng)``).
    noise_deg : float, optional
        Standard deviation in degrees of the noise, ``≥ 0``.
    sigma_px : float, optional
        Standard deviation in pixels of the Gaussian that smooths the white noise
        (``0``: white noise).
    outlier_fraction : float, optional
        Fraction in ``[0, 1]`` of the valid pixels replaced by outliers.
    white_fraction : float, optional
        Fraction in ``[0, 1]`` of the noise variance that is white (independent per pixel;
        default 1 %), the rest smooth.

    Returns
    -------
    PerspectiveField
        Same shape, dtype and validity. Each valid up vector is rotated by an angle and
        each latitude shifted by an amount (clipped to ``[−π/2, π/2]``), both drawn from
        independent stationary Gaussian noise images of standard deviation
        ``noise_deg``: white noise filtered with a Gaussian of ``sigma_px`` pixels on a
        canvas padded by the filter's radius (``⌊4σ + 0.5⌋``) and cropped, scaled by the
        filter's exact gain, plus the white floor. The correlation is
        [`noise_correlation`][pfields.calibration.noise.noise_correlation]'s. Then each
        valid pixel becomes an outlier with probability ``outlier_fraction``: its up
        direction uniform on the circle and its latitude uniform in ``[−π/2, π/2]``.

    Examples
    --------
    >>> import pfields as pf
    >>> from pfields.calibration import perturb_field
    >>> field = pf.perspective_field(pf.Pinhole.from_degrees(64, 48, vfov_deg=60))
    >>> noisy = perturb_field(field, 0)
    >>> noisy.shape == field.shape
    True
    """
    check_field(field, image=True)
    noise = math.radians(check_finite("noise_deg", noise_deg))
    sigma = check_finite("sigma_px", sigma_px)
    fraction = check_unit_interval("outlier_fraction", outlier_fraction)
    white = check_unit_interval("white_fraction", white_fraction)
    if noise < 0 or sigma < 0:
        raise InvalidInputError(
            f"noise_deg and sigma_px must be ≥ 0; got {noise_deg:g} and {sigma_px:g}"
        )
    generator = check_rng("rng", rng)
    shape = (field.shape[0], field.shape[1])
    angle = _smooth_noise(generator, shape, sigma, noise, white)
    shift = _smooth_noise(generator, shape, sigma, noise, white)
    up: NDArray[Any] = field.up.astype(np.float64)
    c, s = np.cos(angle), np.sin(angle)
    ux, uy = up[..., 0], up[..., 1]
    up = np.stack([c * ux - s * uy, s * ux + c * uy], axis=-1)
    latitude = np.clip(field.latitude + shift, -math.pi / 2, math.pi / 2)
    outlier = field.valid & (generator.random(shape) < fraction)
    count = int(outlier.sum())
    direction = generator.uniform(-math.pi, math.pi, count)
    up[outlier] = np.stack([np.cos(direction), np.sin(direction)], axis=-1)
    latitude[outlier] = generator.uniform(-math.pi / 2, math.pi / 2, count)
    dtype = field.dtype
    up_out = up.astype(dtype)
    latitude_out = latitude.astype(dtype)
    valid = field.valid.copy()
    up_out[~valid] = np.nan
    latitude_out[~valid] = np.nan
    return PerspectiveField.unchecked(up_out, latitude_out, valid)
