"""Generalised least squares: the residuals whitened by their estimated spatial correlation.

The errors of a predicted field are smooth, and least squares that treats them as
independent weighs every pixel alike; the Cramér–Rao bound of correlated noise is that of
an estimator that knows their covariance ``Σ`` and minimises ``rᵀ Σ⁻¹ r`` (GLS).
``calibrate(..., whiten=True)`` does so with a covariance estimated from the residuals of
the robust fit:

1. **Outliers out.** A pixel whose up or latitude residual is beyond ``OUTLIER_MADS``
   robust standard deviations (``1.4826 · MAD`` of its channel) gets weight 0: whitening
   spreads a residual over its neighbours, and a gross error must not. (With
   ``loss="linear"`` no pixel is rejected.)
2. **A separable model of the correlation.** Per channel (up, latitude), the correlation
   of the kept residuals along the grid's rows ``ρx(d)`` and columns ``ρy(d)`` (FFTs, as
   for the sandwich, [`pfields.calibration.uncertainty`][pfields.calibration.uncertainty])
   gives the model ``Σ ∝ g Ky ⊗ Kx + (1 − g) I``: ``K`` the Toeplitz matrices of
   ``k(d) = ρ(d)/g``, kept up to the correlation length ``T`` and tapered to 0 at ``2T``
   (the sandwich's flat-top window), and ``g`` the smooth part, extrapolated from
   ``ρ(1), ρ(2)`` to lag 0 (``log ρ`` quadratic in ``d``) and held at most
   ``1 − MIN_WHITE`` (a white floor of at least 5 %: a regulariser — too large a floor
   costs little, too small one amplifies noise at the finest scales).
3. **Whitening, the holes imputed.** With ``K = U Λ Uᵀ``,
   ``Σ^{-1/2} = (Uy ⊗ Ux) D^{-1/2} (Uy ⊗ Ux)ᵀ``, ``D = g Λy ⊗ Λx + 1 − g``: four small
   matrix products per image. The grid points without a kept residual (the outliers,
   unsampled pixels; per channel) are filled with their conditional mean under the model
   (``Whitening``), so that ``‖ε‖²`` is the GLS form of the kept residuals — exact for a
   complete grid. The fit minimises ``½ ‖ε‖²`` (its Jacobian whitened alike) from the
   robust fit, and its covariance is the sandwich of the whitened residuals — whose own
   correlation is estimated as for any fit, so the standard errors stay honest when the
   model of ``Σ`` is only approximate (the estimate is consistent for any positive
   weighting; the model only decides how efficient it is).

Linearised, on the correlated-noise protocol (160×120, 2° noise smooth over σ = 4 px with
a 1 % white floor, no outliers; efficiency against the bound of every pixel with the exact
covariance), least squares on the default grid (stride 3) is at 1.16 / 1.14 (roll /
pitch), GLS with the exact covariance on that grid at 1.05 / 1.04, and with its model's
white floor at 5 % at 1.06 / 1.05. Measured with outliers and the estimated model:
1.06 / 1.14 against least squares' 1.18 / 1.24 (docs/calibration.md).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import toeplitz

from .base import ModelCalibration
from .fit import ImagePoint
from .prepare import ROUNDING_FIT, TOLERANCE, Fitted, Setup, usable
from .problem import F64, Problem, Samples
from .uncertainty import CORRELATION_THRESHOLD, axis_profile

__all__ = [
    "MAX_WORK",
    "MIN_WHITE",
    "OUTLIER_MADS",
    "Channel",
    "WhitenedCalibration",
    "Whitening",
    "estimate_whitening",
    "whitened",
]

#: Pixels whose residual is beyond this many robust standard deviations are left out.
OUTLIER_MADS = 4.0
#: Smallest white fraction of the correlation model (a regulariser).
MIN_WHITE = 0.05
#: The imputation of the grid points without a kept residual costs, to set up, one
#: application of the model's precision per hole (``~4 R C (R + C)`` operations each); a
#: fit whose holes would cost more than this many operations is not whitened (its
#: message says so): e.g. every pixel of a 160×120 field with 5 % outliers (960 holes).
MAX_WORK = 1e9
#: MAD to standard deviation for Gaussian residuals.
_MAD_TO_SD = 1.4826


@dataclasses.dataclass(frozen=True)
class Channel:
    """``Σ^{-1/2}`` of one channel's model on the grid, and its holes' imputation.

    Attributes
    ----------
    rows, cols : ndarray
        The eigenvectors ``Uy`` ``(R, R)`` and ``Ux`` ``(C, C)`` of the Toeplitz
        correlation matrices ``Ky``, ``Kx``.
    factor : ndarray, shape (R, C)
        ``D^{-1/2}``, ``D = g Λy ⊗ Λx + 1 − g``.
    holes : ndarray of int
        Flat grid indices without a kept residual.
    inverse : ndarray or None
        ``Q_hh⁻¹`` (``Q = Σ⁻¹``, the holes' rows and columns); None without holes.
    smooth : float
        ``g``.
    """

    rows: F64
    cols: F64
    factor: F64
    holes: NDArray[np.intp]
    inverse: F64 | None
    smooth: float = 0.0

    @property
    def label(self) -> str:
        """``smooth part g``."""
        return f"smooth part {self.smooth:.2f}"

    @classmethod
    def separable(cls, kx: F64, ky: F64, smooth: float, holes: NDArray[np.intp]) -> Channel:
        """The channel of ``Σ = g Ky ⊗ Kx + (1 − g) I``.

        Parameters
        ----------
        kx, ky : ndarray, shapes (C,), (R,)
            The smooth correlation along a row and a column at lags ``0 …``
            (``k(0) = 1``); negative eigenvalues of their Toeplitz matrices are taken as 0.
        smooth : float
            ``g`` in ``(0, 1)``.
        holes : ndarray of int
            Flat indices (row-major on the ``R × C`` grid) to impute.
        """
        lx, ux = np.linalg.eigh(toeplitz(kx))
        ly, uy = np.linalg.eigh(toeplitz(ky))
        spectrum = smooth * np.outer(np.maximum(ly, 0.0), np.maximum(lx, 0.0)) + (1.0 - smooth)
        channel = cls(uy, ux, 1.0 / np.sqrt(spectrum), holes, None, smooth)
        if not holes.size:
            return channel
        shape = (ky.shape[0], kx.shape[0])
        units = np.zeros((holes.size, shape[0] * shape[1]))
        units[np.arange(holes.size), holes] = 1.0
        q = channel.power(units.reshape(-1, *shape), 2).reshape(holes.size, -1)[:, holes]
        return dataclasses.replace(channel, inverse=np.linalg.inv(0.5 * (q + q.T)))

    def power(self, images: F64, exponent: int) -> F64:
        """``Σ^{−exponent/2}`` of ``(q, R, C)`` images (1: whiten, 2: the precision ``Q``)."""
        spectral = self.rows.T @ images @ self.cols
        spectral *= self.factor**exponent
        out: F64 = self.rows @ spectral @ self.cols.T
        return out


@dataclasses.dataclass(frozen=True)
class Whitening:
    """GLS whitening on the sampling grid: per channel a separable stationary model.

    Residuals are placed on the ``R × C`` grid; the grid points without a kept residual
    (outliers left out, pixels not sampled) are *imputed* by their conditional mean under
    the model, ``m = −Q_hh⁻¹ Q_ho r_o`` (``Q = Σ⁻¹``), and the completed image is whitened:
    ``ε = Σ^{-1/2} [r_o; m]``, for which ``‖ε‖² = r_oᵀ Σ_oo⁻¹ r_o`` — the GLS form of the
    kept residuals (a hole left at 0 instead would inject its neighbours' correlated noise,
    amplified by the whitening, into the fit). ``ε`` is read at the samples' grid points:
    exact for a complete grid.

    Attributes
    ----------
    channels : tuple of Channel or None
        Up, latitude (None: that channel is not correlated and is left as it is).
    flat : ndarray of int, shape (N,)
        Each sample's flat index on the grid.
    shape : (int, int)
        ``(R, C)``.
    keep : ndarray, shape (2N,)
        1 for the residuals used, 0 for the pixels left out as outliers (in both channels)
        and for a channel's residuals of weight 0 (``up_weight`` 0 or 1).
    """

    channels: tuple[Channel | None, Channel | None]
    flat: NDArray[np.intp]
    shape: tuple[int, int]
    keep: F64

    def describe(self) -> str:
        """The model in words (for the result's message)."""
        parts = []
        for name, channel in zip(("up", "latitude"), self.channels, strict=True):
            parts.append(f"{name} white" if channel is None else f"{name} {channel.label}")
        n = self.flat.shape[0]
        left = int(np.sum((self.keep[:n] == 0) & (self.keep[n:] == 0)))
        return (
            "GLS on the residuals whitened by a separable model of their correlation ("
            + ", ".join(parts)
            + f"; {left} outlier pixels left out)"
        )

    def apply(self, values: F64) -> F64:
        """The whitened residuals ``(2N,)`` or Jacobian columns ``(2N, Q)``."""
        n = self.flat.shape[0]
        columns = (values * (self.keep if values.ndim == 1 else self.keep[:, None])).reshape(
            2 * n, -1
        )
        q = columns.shape[1]
        out = np.empty_like(columns)
        size = self.shape[0] * self.shape[1]
        for c, channel in enumerate(self.channels):
            part = columns[c * n : (c + 1) * n]
            if channel is None:
                out[c * n : (c + 1) * n] = part
                continue
            images = np.zeros((q, size))
            images[:, self.flat] = part.T
            if channel.inverse is not None:
                precision = channel.power(images.reshape(q, *self.shape), 2).reshape(q, size)
                images[:, channel.holes] = -(precision[:, channel.holes] @ channel.inverse)
            back = channel.power(images.reshape(q, *self.shape), 1).reshape(q, size)
            out[c * n : (c + 1) * n] = back[:, self.flat].T
        result: F64 = out.reshape(values.shape)
        return result


def _smooth_correlation(profile: F64, smooth: float, count: int) -> F64:
    """``k(d) = ρ(d)/g`` at lags ``0 … count − 1``, tapered from ``T`` to 0 at ``2T``."""
    d = np.arange(count, dtype=np.float64)
    k = np.zeros(count)
    m = min(count, profile.shape[0])
    k[:m] = profile[:m] / smooth
    k *= np.clip(2.0 - d / max(_length(profile), 1), 0.0, 1.0)
    k[0] = 1.0
    out: F64 = np.clip(k, -1.0, 1.0)
    return out


def _length(profile: F64) -> int:
    """The first lag at which the correlation falls below ``CORRELATION_THRESHOLD``."""
    below = np.flatnonzero(profile[1:] < CORRELATION_THRESHOLD)
    return int(below[0]) + 1 if below.size else profile.shape[0] - 1


def _smooth_part(profiles: tuple[F64, F64]) -> float:
    """``g``: the correlation's smooth part at lag 0, from ``ρ(1), ρ(2)`` of both axes."""
    parts = []
    for p in profiles:
        if p.shape[0] > 2 and p[1] > CORRELATION_THRESHOLD:
            if p[2] > 0:
                parts.append(math.exp((4.0 * math.log(p[1]) - math.log(p[2])) / 3.0))
            else:
                parts.append(float(p[1]))
    if not parts:
        return 0.0
    return min(float(np.mean(parts)), 1.0)


def estimate_whitening(samples: Samples, residuals: F64, reject: bool) -> Whitening | None:
    """The whitening of a fit's residuals ``(2N,)``; None without a grid or correlation.

    Parameters
    ----------
    samples : Samples
        The sampled pixels, on their grid.
    residuals : ndarray, shape (2N,)
        The residuals of the robust fit (up, then latitude).
    reject : bool
        Leave out the pixels beyond ``OUTLIER_MADS`` robust standard deviations.

    Returns
    -------
    Whitening or None
        None when the samples are not on a grid or neither channel is correlated.

    Raises
    ------
    _TooLarge
        Imputing the holes would cost more than ``MAX_WORK`` operations.
    """
    if samples.grid is None or samples.grid_shape is None:
        return None
    n = samples.count
    rows_n, cols_n = samples.grid_shape
    if n < 4 or min(rows_n, cols_n) < 4:
        return None
    flat: NDArray[np.intp] = samples.grid[:, 0] * cols_n + samples.grid[:, 1]
    used = (samples.sqrt_up > 0, samples.sqrt_latitude > 0)  # up_weight 0 or 1: one channel
    inlier = used[0] | used[1]
    if reject:
        for c in range(2):
            part = residuals[c * n : (c + 1) * n]
            mad = float(np.median(np.abs(part[used[c]]))) if used[c].any() else 0.0
            if mad > 0:
                inlier &= ~used[c] | (np.abs(part) <= OUTLIER_MADS * _MAD_TO_SD * mad)
    kept = (used[0] & inlier, used[1] & inlier)
    keep = np.concatenate(kept).astype(np.float64)
    channels: list[Channel | None] = []
    for c in range(2):
        present = np.zeros(rows_n * cols_n)
        present[flat] = kept[c]
        if not kept[c].any():
            channels.append(None)
            continue
        holes = np.flatnonzero(present == 0)
        if 4.0 * holes.size * rows_n * cols_n * (rows_n + cols_n) > MAX_WORK:
            raise _TooLarge(holes.size)
        mask: F64 = present.reshape(rows_n, cols_n)
        values = np.zeros(rows_n * cols_n)
        values[flat] = residuals[c * n : (c + 1) * n] * keep[c * n : (c + 1) * n]
        image: F64 = values.reshape(1, rows_n, cols_n)
        px = axis_profile(image, mask, -1, cols_n // 2 + 1)
        py = axis_profile(image, mask, -2, rows_n // 2 + 1)
        g = _smooth_part((px, py))
        if g <= 0.0:
            channels.append(None)
            continue
        kx = _smooth_correlation(px, g, cols_n)
        ky = _smooth_correlation(py, g, rows_n)
        channels.append(Channel.separable(kx, ky, min(g, 1.0 - MIN_WHITE), holes))
    if channels[0] is None and channels[1] is None:
        return None
    return Whitening((channels[0], channels[1]), flat, (rows_n, cols_n), keep)


class _TooLarge(Exception):
    """The imputation of this many holes would cost more than ``MAX_WORK``."""


class WhitenedCalibration(ModelCalibration):
    """A model's calibration plugin with its residuals and Jacobian whitened."""

    def __init__(self, inner: ModelCalibration, whitening: Whitening) -> None:
        self.inner = inner
        self.whitening = whitening
        self.model = inner.model  # type: ignore[misc]
        self.analytic = inner.analytic  # type: ignore[misc]
        self.solves = inner.solves  # type: ignore[misc]

    def residuals(
        self, problem: Problem, samples: Samples, theta: F64, *, jacobian: bool = False
    ) -> tuple[F64, F64 | None]:
        """``Σ^{-1/2} r`` and, on request, ``Σ^{-1/2} J``."""
        r, jac = self.inner.residuals(problem, samples, theta, jacobian=jacobian)
        white = self.whitening.apply(r)
        return white, None if jac is None else self.whitening.apply(jac)

    def candidates(self, problem: Problem, samples: Samples, loss: str, scale: float) -> list[F64]:
        """The inner plugin's."""
        return self.inner.candidates(problem, samples, loss, scale)

    def vfov_gradient(self, problem: Problem, theta: F64) -> F64:
        """The inner plugin's."""
        return self.inner.vfov_gradient(problem, theta)


def whitened(setup: Setup, fitted: Fitted) -> Fitted:
    """The GLS refit of a robust fit: whitened residuals, least squares, from its ``θ``.

    The priors are weighted again from the whitened fit's own uncertainty (its residuals
    have another scale per unit of curvature). The returned fit's ``point`` holds the
    plain residuals at the GLS estimate (what the result's cost, residual warning and
    model check read), its ``uncertainty`` the whitened fit's sandwich. ``fitted`` itself
    when there is nothing to whiten (no grid, no correlation, an exact fit), no budget
    left, or a refit that diverges; with a note in its message when the holes are too
    many to impute (``MAX_WORK``).
    """
    fit, budget = setup.fit, setup.budget
    try:
        whitening = estimate_whitening(
            setup.samples, fitted.point.residuals, reject=fit.loss != "linear"
        )
    except _TooLarge as error:
        note = (
            f"not whitened: {error.args[0]} grid points without a kept residual (outliers, "
            "unsampled pixels) are too many to impute on a grid this size; lower max_pixels"
        )
        return dataclasses.replace(fitted, message=f"{fitted.message}; {note}")
    if whitening is None or budget.remaining == 0:
        return fitted
    plugin = WhitenedCalibration(fit.plugin, whitening)
    gls = dataclasses.replace(fit, plugin=plugin, loss="linear", prior_weight=None)
    solution = budget.spend(gls.solve(fitted.theta, budget.remaining, TOLERANCE, ROUNDING_FIT))
    if not usable(setup.problem, solution):
        return fitted
    point = solution.point
    assert isinstance(point, ImagePoint)
    uncertainty = gls.uncertainty(point)
    if gls.priors:
        if budget.remaining == 0:
            return fitted
        gls = gls.with_priors(point, uncertainty)
        solution = budget.spend(
            gls.solve(solution.theta, budget.remaining, TOLERANCE, ROUNDING_FIT)
        )
        if not usable(setup.problem, solution):
            return fitted
        point = solution.point
        assert isinstance(point, ImagePoint)
        uncertainty = gls.uncertainty(point)
    plain = fitted.fit.evaluate(solution.theta, jacobian=True)
    return Fitted(
        gls,
        solution.theta,
        plain,
        uncertainty,
        solution.status,
        f"{solution.message}; whitened: {whitening.describe()}",
        budget.nfev,
        budget.njev,
    )
