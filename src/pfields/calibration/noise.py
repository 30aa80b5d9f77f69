"""The noisy-field protocol of the calibration benchmark."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._checks import check_finite, check_rng, check_unit_interval
from ..errors import InvalidInputError
from ..fields import PerspectiveField, check_field

__all__ = ["perturb_field"]


def _smooth_noise(
    rng: np.random.Generator, shape: tuple[int, int], sigma_px: float, std: float
) -> NDArray[np.float64]:
    from scipy.ndimage import gaussian_filter

    noise = rng.standard_normal(shape)
    if sigma_px > 0:
        noise = gaussian_filter(noise, sigma_px, mode="reflect")
    spread = float(noise.std())
    out: NDArray[np.float64] = noise * (std / spread) if spread > 0 else noise * 0.0
    return out


def perturb_field(
    field: PerspectiveField,
    rng: np.random.Generator | int | None = None,
    *,
    noise_deg: float = 2.0,
    sigma_px: float = 8.0,
    outlier_fraction: float = 0.05,
) -> PerspectiveField:
    """A field with spatially smooth Gaussian noise and outliers (the benchmark protocol).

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

    Returns
    -------
    PerspectiveField
        Same shape, dtype and validity. Each valid up vector is rotated by an angle and
        each latitude shifted by an amount (clipped to ``[−π/2, π/2]``), both drawn from
        independent smooth noise images: white noise blurred with a Gaussian of
        ``sigma_px`` pixels (``scipy.ndimage.gaussian_filter``, reflecting borders),
        rescaled to a standard deviation of ``noise_deg`` over the image. Then each valid
        pixel becomes an outlier with probability ``outlier_fraction``: its up direction
        uniform on the circle and its latitude uniform in ``[−π/2, π/2]``.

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
    if noise < 0 or sigma < 0:
        raise InvalidInputError(
            f"noise_deg and sigma_px must be ≥ 0; got {noise_deg:g} and {sigma_px:g}"
        )
    generator = check_rng("rng", rng)
    shape = (field.shape[0], field.shape[1])
    angle = _smooth_noise(generator, shape, sigma, noise)
    shift = _smooth_noise(generator, shape, sigma, noise)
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
