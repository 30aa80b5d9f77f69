"""How sure calibration is: a covariance that accounts for spatially correlated residuals.

The errors of a predicted field are smooth: neighbouring pixels err alike, so ``N`` pixels
carry far less information than ``N`` independent measurements, and the textbook covariance
``σ² (JᵀJ)⁻¹`` (independent residuals) is too small — by ~5× in variance for errors
correlated over tens of grid points. pfields uses the *sandwich* of an M-estimator with a
stationary model of the residuals' spatial covariance:

    Cov(θ̂) = H⁻¹ B H⁻¹,    H = Jᵀ diag(ψ') J,    B = Σ_ij J_i K(g_i − g_j) J_jᵀ

where ``ψ_i = ρ'(z_i) r_i`` is each residual's influence (the residual itself for the linear
loss and Huber's inliers, bounded for outliers), ``ψ'`` the curvature weights of the solver
and ``K(d)`` the covariance of the influences of two samples ``d`` grid steps apart (a 2 × 2
matrix over the up and latitude residuals). ``K`` is estimated from the residuals
themselves, on the sampling grid:

1. ``K̂(d) = Σ_i ψ(g_i) ψ(g_i + d)ᵀ / #pairs(d)`` for every lag ``d`` (FFTs of the residual
   images; missing pixels are zeros and not counted);
2. the correlation length ``T`` (grid steps) is the first lag at which the correlation along
   the grid's axes falls below 0.05; the lags enter with the weight ``w(d) = 1`` up to
   ``|d| = T``, falling linearly to 0 at ``2T`` (a flat-top window: no bias from the
   correlation it keeps, little noise from the lags where there is none);
3. the fit takes ``P`` directions out of the residuals, so each lag's estimate is low by
   about ``LRV · t(d) / N(d)`` (``LRV = Σ_d K(d)``, ``t(d) = Σ_i J_iᵀ H⁻¹ J_{i+d}``,
   ``t(0) = P``, ``N(d)`` pairs): that is added back, lag by lag — the analogue of
   ``m − P`` for independent residuals, larger because the window sums many lags (20 % of
   ``B`` for noise correlated over ~4 grid steps, more for the smooth directions);
4. ``B`` is formed by correlating the Jacobian's images with ``w K̂`` (FFTs again), clipped
   to at least a tenth of the independent-residual ``B`` in every direction (a guard
   against the estimate's noise).

On exact fields every influence is ~0, so the covariance is ~0 too (residuals below
``EXACT`` = 1e-10 rad are rounding and count as independent). With independent
residuals the estimate is the usual robust sandwich. Samples that are not on a grid (a
hand-made ``Samples``) count as independent.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import NDArray

from .problem import F64, Samples

__all__ = [
    "CORRELATION_THRESHOLD",
    "EXACT",
    "MAX_CELLS",
    "ResidualCorrelation",
    "axis_profile",
    "condition_number",
    "correlated_score",
    "correlation_matrix",
    "estimate_correlation",
    "independent_covariance",
    "sandwich",
    "score_covariance",
    "unseparated",
]

#: The correlation is estimated on at most about this many grid cells.
MAX_CELLS = 4096
#: The correlation at which the residuals count as uncorrelated (sets the window).
CORRELATION_THRESHOLD = 0.05
#: Residuals below this (radians) are an exact fit's rounding: they count as independent.
EXACT = 1e-10
#: ``B`` is at least this fraction of the independent-residual ``B`` in every direction.
_FLOOR = 0.1
#: Largest correction for the directions the fit takes out of the residuals.
_MAX_CORRECTION = 2.0


@dataclasses.dataclass(frozen=True)
class ResidualCorrelation:
    """The estimated stationary covariance of the residuals' influence on the grid.

    Attributes
    ----------
    kernel : ndarray, shape (2, 2, 2 D + 1, 2 D + 1)
        ``w(d) K̂_cc'(d)`` for lags ``d = (dy, dx)`` in ``[−D, D]²`` (centre ``[D, D]``) of
        channels ``c, c'`` (0 up, 1 latitude), in the residuals' units squared (radians²
        at unit weights).
    length : int
        ``T``: cells to the first lag whose correlation is below
        ``CORRELATION_THRESHOLD`` (0 for independent residuals).
    stride : int
        Pixels per grid step.
    block : int
        Grid steps per cell: grids of more than ``2 · MAX_CELLS`` points are binned into
        cells of ``block × block`` points (the influences summed, the Jacobian averaged),
        which keeps the estimate cheap with every pixel and changes ``B`` only by the
        Jacobian's variation within a cell.
    effective_samples : float
        ``n_eff = N · K(0) / Σ_d K(d)``: how many independent samples the ``N`` correlated
        ones are worth (``N`` for independent residuals).
    limited : bool
        The correlation did not fall below the threshold within half the grid: the
        residuals are correlated over most of the image and the covariance is a lower
        bound.
    """

    kernel: F64
    length: int
    stride: int
    block: int
    effective_samples: float
    limited: bool

    @property
    def lags(self) -> int:
        """``D``, the largest lag kept (grid steps)."""
        return int(self.kernel.shape[-1] - 1) // 2

    @property
    def length_px(self) -> float:
        """The correlation length ``T`` in pixels."""
        return float(self.length * self.stride * self.block)


def _block(samples: Samples) -> int:
    """Grid steps per cell: 1 up to ``2 · MAX_CELLS`` grid points, else ``⌈√(RC/MAX_CELLS)⌉``."""
    assert samples.grid_shape is not None
    points = samples.grid_shape[0] * samples.grid_shape[1]
    return 1 if points <= 2 * MAX_CELLS else math.ceil(math.sqrt(points / MAX_CELLS))


def _cell_shape(samples: Samples, block: int) -> tuple[int, int]:
    """The cells' shape ``(R', C')``."""
    assert samples.grid_shape is not None
    height, width = samples.grid_shape
    return -(-height // block), -(-width // block)


def _every_point(samples: Samples) -> bool:
    """The samples are every grid point, in row-major order (the cells need no index)."""
    assert samples.grid_shape is not None
    return samples.count == samples.grid_shape[0] * samples.grid_shape[1]


#: The cells' index of ``_cells``: each sample's flat cell (None where the samples are every
#: grid point, ``_every_point``: none needed) and the cells' shape.
_Index = tuple[NDArray[np.intp] | None, tuple[int, int]]


def _cell_index(samples: Samples, block: int) -> tuple[NDArray[np.intp], tuple[int, int]]:
    """Each sample's flat cell index and the cells' shape ``(R', C')``."""
    assert samples.grid is not None
    assert samples.grid_shape is not None
    width = samples.grid_shape[1]
    shape = _cell_shape(samples, block)
    rows, cols = samples.grid[:, 0], samples.grid[:, 1]
    if block == 1:
        flat: NDArray[np.intp] = rows * width + cols
    else:
        flat = (rows // block) * shape[1] + cols // block
    return flat, shape


def _cells(
    samples: Samples,
    values: F64,
    block: int,
    index: _Index | None = None,
) -> tuple[F64, F64]:
    """``(..., 2N)`` sample values → sums per cell ``(..., 2, R', C')`` and counts ``(R', C')``.

    A cell is ``block × block`` grid points; cells without samples hold 0. ``index`` is
    ``_cell_index(samples, block)`` when already known (needed only when the samples are
    not every grid point: ``_every_point``).
    """
    n = samples.count
    lead = values.shape[:-1]
    shape = _cell_shape(samples, block)
    size = shape[0] * shape[1]
    pair = values.reshape(-1, n)  # (K, N): every lead index and channel, in order
    assert samples.grid_shape is not None
    height, width = samples.grid_shape
    if _every_point(samples):  # every grid point, in row-major order: no scatter
        if block == 1:
            return pair.reshape(*lead, 2, *shape).copy(), np.ones(shape)
        rows = np.arange(0, height, block)
        cols = np.arange(0, width, block)
        sums = _block_sums(pair.reshape(-1, height, width), block)
        counts = np.outer(np.diff(rows, append=height), np.diff(cols, append=width))
        return sums.reshape(*lead, 2, *shape), counts.astype(np.float64)
    flat = index[0] if index is not None else None
    if flat is None:
        flat = _cell_index(samples, block)[0]
    if block == 1:
        out = np.zeros((pair.shape[0], size))
        present: F64 = np.zeros(size)
        out[:, flat] = pair
        present[flat] = 1.0
        return out.reshape(*lead, 2, *shape), present.reshape(shape)
    sums = np.empty((pair.shape[0], size))
    for k in range(pair.shape[0]):
        sums[k] = np.bincount(flat, weights=pair[k], minlength=size)
    counts = np.bincount(flat, minlength=size).astype(np.float64)
    return sums.reshape(*lead, 2, *shape), counts.reshape(shape)


def _block_sums(full: F64, block: int) -> F64:
    """Sums of ``block × block`` tiles of ``(K, R, C)`` images: ``(K, ⌈R/b⌉, ⌈C/b⌉)``.

    ``block`` strided additions along each axis (the last tile of a row or column may be
    partial): a few times faster than ``np.add.reduceat`` over two axes, the same sums to
    rounding.
    """
    k, height, width = full.shape
    whole_r, whole_c = height // block, width // block
    rows = np.empty((k, -(-height // block), width))
    tiles = full[:, : whole_r * block].reshape(k, whole_r, block, width)
    np.copyto(rows[:, :whole_r], tiles[:, :, 0])
    for j in range(1, block):
        rows[:, :whole_r] += tiles[:, :, j]
    if height % block:
        rows[:, whole_r] = full[:, whole_r * block :].sum(axis=1)
    out = np.empty((k, rows.shape[1], -(-width // block)))
    np.copyto(out[..., :whole_c], rows[..., 0 : whole_c * block : block])
    for j in range(1, block):
        out[..., :whole_c] += rows[..., j : whole_c * block : block]
    if width % block:
        out[..., whole_c] = rows[..., whole_c * block :].sum(axis=-1)
    return out


def axis_profile(images: F64, mask: F64, axis: int, count: int) -> F64:
    """Correlation (the channels pooled) at lags ``0 … count − 1`` along one grid axis.

    ``images`` is ``(K, R, C)`` (``K`` channels: 2 for up and latitude, 1 for one of
    them; missing pixels 0), ``mask`` ``(R, C)`` (1 where present); ``axis`` is −1
    (along rows) or −2. Zeros where no pair is that far apart.
    """
    from scipy import fft

    e_img = np.moveaxis(images, axis, -1)
    m_img = np.moveaxis(mask, axis, -1)
    n = fft.next_fast_len(2 * e_img.shape[-1], real=True)
    e = fft.rfft(e_img, n=n)
    m = fft.rfft(m_img, n=n)
    auto = fft.irfft(e * np.conj(e), n=n).reshape(-1, n).sum(axis=0)[:count]
    pairs = fft.irfft(m * np.conj(m), n=n).reshape(-1, n).sum(axis=0)[:count]
    enough = pairs > 0.5
    cov = np.where(enough, auto / np.where(enough, pairs, 1.0), 0.0)
    out: F64 = cov / cov[0] if cov[0] > 0 else np.zeros(count)
    return out


def estimate_correlation(
    samples: Samples,
    influence: F64,
    jacobian: F64 | None = None,
    curvature_weight: F64 | None = None,
) -> ResidualCorrelation:
    """Estimate the residuals' spatial covariance from their influences ``ψ`` at the fit.

    Parameters
    ----------
    samples : Samples
        The sampled pixels (with their grid; without one, residuals count as independent).
    influence : ndarray, shape (2N,)
        ``ψ_i = ρ'(z_i) r_i``: up residuals, then latitude residuals.
    jacobian : ndarray, shape (2N, P), optional
        The fit's Jacobian, for the correction of what the fit took out of the residuals
        (none without it).
    curvature_weight : ndarray, shape (2N,), optional
        The loss's curvature weights ``ψ'`` (ones if not given).

    Returns
    -------
    ResidualCorrelation
    """
    if jacobian is None:
        return _estimate(samples, influence, None)[0]
    weights = np.ones(jacobian.shape[0]) if curvature_weight is None else curvature_weight
    return _estimate(samples, influence, (jacobian, weights, None))[0]


def correlated_score(
    samples: Samples,
    influence: F64,
    jacobian: F64,
    curvature_weight: F64,
    hessian: F64 | None = None,
) -> tuple[ResidualCorrelation, F64]:
    """The residuals' correlation and the ``B`` of the Jacobian, in one pass.

    ``estimate_correlation`` and then ``score_covariance``, the cells' index shared.
    ``hessian``: ``Jᵀ diag(ψ') J`` when the caller holds it (the fit's point does:
    ``ImagePoint.data_hessian``), else formed here.
    """
    fit = (jacobian, curvature_weight, hessian)
    correlation, index, cells = _estimate(samples, influence, fit)
    if cells is None and index is not None and correlation.lags > 0:
        cells = _cells(samples, jacobian.T, correlation.block, index)
    return correlation, score_covariance(correlation, samples, jacobian, cells)


def _estimate(
    samples: Samples, influence: F64, fit: tuple[F64, F64, F64 | None] | None
) -> tuple[ResidualCorrelation, _Index | None, tuple[F64, F64] | None]:
    """The correlation, the cells' index and the cells of the Jacobian, when computed.

    ``fit``: the Jacobian, the curvature weights and ``Jᵀ diag(ψ') J`` (None: formed here).
    The index is None off the grid (or for independent residuals); the Jacobian's cells
    (its sums per cell and the counts, as ``_cells``) are None without ``fit``.
    """
    n = samples.count
    exact = not bool(np.abs(influence).max(initial=0.0) > EXACT)
    if samples.grid is None or samples.grid_shape is None or n < 4 or exact:
        return _independent(influence, n, samples.stride), None, None
    block = _block(samples)
    index: _Index = (None, _cell_shape(samples, block))
    if not _every_point(samples):
        index = _cell_index(samples, block)
    images, counts = _cells(samples, influence, block, index)
    mask = (counts > 0).astype(np.float64)
    shape = mask.shape
    half = min(shape) // 2
    if half < 2:
        return _independent(influence, n, samples.stride), None, None
    # the window: the first lag at which the pooled axis correlation drops below 0.05
    profile = 0.5 * (
        axis_profile(images, mask, -1, half + 1) + axis_profile(images, mask, -2, half + 1)
    )
    below = np.flatnonzero(profile[1:] < CORRELATION_THRESHOLD)
    limited = below.size == 0
    length = half if limited else int(below[0]) + 1
    lags = min(2 * length, max(shape) - 1)
    kernel = _lag_covariance(images, mask, lags)
    d = np.arange(-lags, lags + 1, dtype=np.float64)
    radius = np.hypot(d[:, None], d[None, :])
    window = np.clip(2.0 - radius / max(length, 1), 0.0, 1.0)
    kernel *= window
    jacobian_cells = None
    if fit is not None:
        jacobian, weights, hessian = fit
        plain, sums, hessian = _jacobian_cells(samples, jacobian, weights, block, index, hessian)
        jacobian_cells = (plain, counts)
        kernel += _projection_correction(samples, sums, hessian, mask, window, kernel)
    # n_eff = N · (variance per sample) / (long-run variance per sample)
    per_sample = float(influence @ influence) / n
    per_cell = n / float(mask.sum())
    total = float(kernel[0, 0].sum() + kernel[1, 1].sum()) / per_cell
    effective = n * per_sample / total if total > 0 and per_sample > 0 else float(n)
    correlation = ResidualCorrelation(
        kernel, length, samples.stride, block, min(effective, float(n)), limited
    )
    return correlation, index, jacobian_cells


def _jacobian_cells(
    samples: Samples,
    jacobian: F64,
    weights: F64,
    block: int,
    index: _Index,
    hessian: F64 | None,
) -> tuple[F64, F64, F64]:
    """The cells' sums of ``J`` and of ``√ψ' J`` (each ``(P, 2, R', C')``), and ``H``.

    ``H = Jᵀ diag(ψ') J``: ``hessian``, or formed here when None. From
    ``solver.MIN_SAMPLES`` samples on, every grid point in cells of more than one, the
    compiled kernel ``cell_rows`` when numba is installed: one pass over ``J`` on the
    kernels' threads (the same sums to rounding, each cell's in another order), instead
    of a weighted copy of ``J`` and two passes of block sums.
    """
    from .solver import KERNELS, MIN_SAMPLES

    jac_t = jacobian.T  # (P, 2N): rows, as the cells take them
    root = np.sqrt(weights)
    big = samples.count >= MIN_SAMPLES and block > 1
    if hessian is not None and big and _every_point(samples):
        assert samples.grid_shape is not None
        height, width = samples.grid_shape
        shape = (jac_t.shape[0], 2, *_cell_shape(samples, block))
        plain, scaled = np.zeros(shape), np.zeros(shape)
        arguments = (jac_t, root, block, height, width, plain, scaled)
        if KERNELS.run_rows("cell_rows", shape[2], *arguments):
            return plain, scaled, hessian
    plain = _cells(samples, jac_t, block, index)[0]
    weighted = jac_t * root
    if hessian is None:
        hessian = weighted @ weighted.T
    return plain, _cells(samples, weighted, block, index)[0], hessian


def _projection_correction(
    samples: Samples,
    jacobian_sums: F64,
    hessian: F64,
    mask: F64,
    window: F64,
    kernel: F64,
) -> F64:
    """What the fit took out of the windowed kernel, to add back: ``w LRV_c t_c(d) / N(d)``.

    The residuals are ``(I − Π) e`` with ``Π = J H⁻¹ Jᵀ Ψ'`` the fit's projection, so for
    noise correlated over less than the Jacobian varies,
    ``E[r_i r_j] ≈ C_ij − LRV · Π_ij`` and each lag's estimate of channel ``c`` is low by
    ``LRV_c · t_c(d) / N(d)``: ``t_c(d) = Σ_i J_ciᵀ H⁻¹ J_c,i+d`` (``Σ_c t_c(0) = P``),
    ``N(d)`` the pairs at lag ``d`` (on cells: the cells' sums of the Jacobian, and ``N``
    counted in samples). ``LRV_c`` is the windowed sum corrected by the same bias,
    ``Σ_d w K̂_cc(d) / (1 − Σ_d w t_c(d) / N(d))``. The correction is per lag, so ``B``
    inherits it direction by direction (the focal, smooth over the image, loses most).
    """
    from scipy import fft

    out = np.zeros_like(kernel)
    try:
        lower = np.linalg.cholesky(hessian)
    except np.linalg.LinAlgError:
        return out
    # cells' sums of the whitened Jacobian L⁻¹ √ψ' J (Σ_i of its outer products is I)
    p = jacobian_sums.shape[0]
    sums = (np.linalg.inv(lower) @ jacobian_sums.reshape(p, -1)).reshape(jacobian_sums.shape)
    lags = (window.shape[0] - 1) // 2
    rows, cols = mask.shape
    size = (fft.next_fast_len(rows + lags, real=True), fft.next_fast_len(cols + lags, real=True))
    index_r = np.arange(-lags, lags + 1) % size[0]
    index_c = np.arange(-lags, lags + 1) % size[1]
    t = fft.irfft2((np.abs(fft.rfft2(sums, s=size)) ** 2).sum(axis=0), s=size)  # (2, ...)
    t = t[:, index_r[:, None], index_c[None, :]]
    m = fft.rfft2(mask, s=size)
    cell_pairs = fft.irfft2(m * np.conj(m), s=size)[index_r[:, None], index_c[None, :]]
    per_cell = samples.count / max(float(mask.sum()), 1.0)
    pairs = np.maximum(cell_pairs, 0.5) * per_cell  # pairs counted in samples
    for c in range(2):
        bias = np.where(cell_pairs > 0.5, window * t[c] / pairs, 0.0)
        shrink = min(float(bias.sum()), 1.0 - 1.0 / _MAX_CORRECTION)
        lrv = float(kernel[c, c].sum()) / (1.0 - shrink)
        out[c, c] = lrv * bias
    return out


def _independent(influence: F64, n: int, stride: int) -> ResidualCorrelation:
    """The kernel of independent residuals: the lag-0 (cross-)covariance only."""
    if n == 0:
        return ResidualCorrelation(np.zeros((2, 2, 1, 1)), 0, stride, 1, 0.0, False)
    pair = np.stack([influence[:n], influence[n:]])
    kernel = (pair @ pair.T / n).reshape(2, 2, 1, 1)
    return ResidualCorrelation(kernel, 0, stride, 1, float(n), False)


def _lag_covariance(images: F64, mask: F64, lags: int) -> F64:
    """``K̂_cc'(d) = Σ_i e_c(i) e_c'(i + d) / #pairs(d)`` for ``d ∈ [−D, D]²``."""
    from scipy import fft

    rows, cols = mask.shape
    size = (fft.next_fast_len(rows + lags, real=True), fft.next_fast_len(cols + lags, real=True))
    e = fft.rfft2(images, s=size)
    m = fft.rfft2(mask, s=size)
    pairs = fft.irfft2(m * np.conj(m), s=size)
    # Σ_i e_c(i) e_c'(i + d) = irfft2(conj(ê_c) ê_c')[d]
    cross = fft.irfft2(np.conj(e)[:, None] * e[None, :], s=size)
    index_r = np.arange(-lags, lags + 1) % size[0]
    index_c = np.arange(-lags, lags + 1) % size[1]
    cross = cross[..., index_r[:, None], index_c[None, :]]
    pairs = pairs[index_r[:, None], index_c[None, :]]
    enough = pairs > 0.5
    out: F64 = np.where(enough, cross / np.where(enough, pairs, 1.0), 0.0)
    return out


def score_covariance(
    correlation: ResidualCorrelation,
    samples: Samples,
    columns: F64,
    cells: tuple[F64, F64] | None = None,
) -> F64:
    """``B = Σ_ij V_i K(g_i − g_j) V_jᵀ``: the covariance of the score ``Vᵀ ψ``.

    Parameters
    ----------
    correlation : ResidualCorrelation
        The residuals' covariance.
    samples : Samples
        The sampled pixels (their grid).
    columns : ndarray, shape (2N, Q)
        ``V``: one column per parameter (the Jacobian of the residuals).
    cells : (ndarray, ndarray), optional
        The cells' sums of ``columns`` and their counts, when already known.

    Returns
    -------
    ndarray, shape (Q, Q)
        Symmetric, at least ``0.1`` times the independent-residual value in every
        direction, scaled by ``n_eff / (n_eff − Q)``.
    """
    n = samples.count
    q = columns.shape[1]
    kernel = correlation.kernel
    lags = correlation.lags
    zero = kernel[:, :, lags, lags]
    if lags == 0 or samples.grid is None or samples.grid_shape is None:
        v_up, v_lat = columns[:n], columns[n:]
        b = (
            zero[0, 0] * (v_up.T @ v_up)
            + zero[1, 1] * (v_lat.T @ v_lat)
            + zero[0, 1] * (v_up.T @ v_lat + v_lat.T @ v_up)
        )
        independent = b
    else:
        sums, counts = cells if cells is not None else _cells(samples, columns.T, correlation.block)
        means = sums / np.maximum(counts, 1.0)  # (Q, 2, R', C'): the Jacobian per cell
        b = _correlated(kernel, means)
        flat = means.reshape(q, 2, -1)
        independent = (
            zero[0, 0] * (flat[:, 0] @ flat[:, 0].T)
            + zero[1, 1] * (flat[:, 1] @ flat[:, 1].T)
            + zero[0, 1] * (flat[:, 0] @ flat[:, 1].T + flat[:, 1] @ flat[:, 0].T)
        )
    b = 0.5 * (b + b.T)
    b = _floor(b, independent)
    return b


def _correlated(kernel: F64, images: F64) -> F64:
    """``Σ_c Σ_i V_c(i) Σ_c' Σ_d K_cc'(d) V_c'(i + d)`` for cell images ``(Q, 2, R, C)``."""
    from scipy import fft

    lags = (kernel.shape[-1] - 1) // 2
    rows, cols = images.shape[-2:]
    size = (fft.next_fast_len(rows + lags, real=True), fft.next_fast_len(cols + lags, real=True))
    v = fft.rfft2(images, s=size)
    placed = np.zeros((2, 2, *size))
    index_r = np.arange(-lags, lags + 1) % size[0]
    index_c = np.arange(-lags, lags + 1) % size[1]
    placed[:, :, index_r[:, None], index_c[None, :]] = kernel
    k = np.conj(fft.rfft2(placed, s=size))
    # Y_c(i) = Σ_c' Σ_d K_cc'(d) V_c'(i + d)  ⇔  Ŷ_c = Σ_c' conj(K̂_cc') V̂_c'
    y_hat = np.stack([k[c, 0] * v[:, 0] + k[c, 1] * v[:, 1] for c in range(2)], axis=1)
    y = fft.irfft2(y_hat, s=size)[..., :rows, :cols]
    q = images.shape[0]
    b: F64 = images.reshape(q, -1) @ y.reshape(q, -1).T
    return b


def _floor(b: F64, independent: F64) -> F64:
    """``B`` with every generalised eigenvalue against ``independent`` at least ``_FLOOR``."""
    try:
        lower = np.linalg.cholesky(independent)
    except np.linalg.LinAlgError:
        values, vectors = np.linalg.eigh(b)
        out: F64 = (vectors * np.maximum(values, 0.0)) @ vectors.T
        return out
    inverse = np.linalg.inv(lower)
    values, vectors = np.linalg.eigh(inverse @ b @ inverse.T)
    values = np.maximum(values, _FLOOR)
    root = lower @ vectors
    floored: F64 = (root * values) @ root.T
    return floored


#: Relative eigenvalue of the Hessian below which a direction counts as undetermined. The
#: eigenvalues of a float64 Hessian built from a Jacobian carry rounding errors of about
#: 1e-16 of the largest, amplified by its assembly: a null direction (up vectors alone
#: fix only the vertical vanishing point, three parameters of the pinhole) shows up as
#: 1e-17 to 1e-15 of the largest; a determined fit is far above (2e-6 for an 80×60
#: pinhole with its principal point free).
SINGULAR_BELOW = 1e-12


def sandwich(hessian: F64, score: F64) -> tuple[F64, bool]:
    """``H⁻¹ B H⁻¹`` and whether ``H`` determines every parameter.

    ``H`` counts as singular when its smallest eigenvalue is below ``SINGULAR_BELOW``
    (1e-12) of its largest; the covariance is then ``inf``.
    """
    size = hessian.shape[0]
    eigenvalues, vectors = np.linalg.eigh(hessian)
    if size == 0 or not eigenvalues[0] > SINGULAR_BELOW * eigenvalues[-1]:
        return np.full((size, size), np.inf), False
    inverse = (vectors / eigenvalues) @ vectors.T
    covariance: F64 = inverse @ score @ inverse
    return 0.5 * (covariance + covariance.T), True


def independent_covariance(hessian: F64, cost: float, residuals: int) -> F64:
    """The textbook covariance ``σ² H⁻¹``, ``σ² = 2 cost / (m − P)``: independent residuals.

    What pfields 0.1 reported (and scipy-based fits usually do); kept as the reference
    that the benchmark's coverage table and the tests compare the sandwich against.
    """
    size = hessian.shape[0]
    values, vectors = np.linalg.eigh(hessian)
    if size == 0 or not values[0] > 1e-20 * values[-1]:
        return np.full((size, size), np.inf)
    variance = 2.0 * cost / max(residuals - size, 1)
    out: F64 = (vectors / values) @ vectors.T * variance
    return out


def correlation_matrix(covariance: F64) -> F64:
    """The correlations ``C_ij / √(C_ii C_jj)`` (NaN where a variance is not > 0 and finite)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        sd = np.sqrt(np.diagonal(covariance))  # a rounding-negative variance gives NaN
        out: F64 = covariance / np.outer(sd, sd)
    ok = np.isfinite(sd) & (sd > 0)
    out[~(ok[:, None] & ok[None, :])] = np.nan
    np.fill_diagonal(out, np.where(ok, 1.0, np.nan))
    return out


def condition_number(hessian: F64) -> float:
    """Condition number of ``H`` scaled to a unit diagonal (``inf`` if singular)."""
    d = np.sqrt(np.maximum(np.diagonal(hessian), 0.0))
    if hessian.size == 0:
        return 1.0
    if not (d > 0).all():
        return math.inf
    values = np.linalg.eigvalsh(hessian / np.outer(d, d))
    return float(values[-1] / values[0]) if values[0] > 0 else math.inf


#: A direction of the unit-diagonal Hessian whose eigenvalue is below this fraction of the
#: largest is not determined by the field (a condition number above 1e10: beyond what a
#: float64 fit of noisy residuals resolves; a determined fit of the zoo is below 1e6).
UNSEPARATED_BELOW = 1e-10
#: A parameter takes part in such a direction when its share of the unit eigenvector is
#: at least this (squared component; the shares sum to 1).
UNSEPARATED_SHARE = 0.05


def unseparated(hessian: F64, names: tuple[str, ...]) -> tuple[str, ...]:
    """The parameters the field cannot separate: those in ``H``'s undetermined directions.

    ``H`` is scaled to a unit diagonal (so the parameters' units drop out); every
    eigenvector whose eigenvalue is below ``UNSEPARATED_BELOW`` of the largest is a
    combination of the parameters that the field does not determine, and the parameters
    with a share of at least ``UNSEPARATED_SHARE`` in one of them are named (in the order
    of ``names``). A parameter the residuals do not depend on at all (a zero column) is
    named too. Empty when every parameter is determined.

    Parameters
    ----------
    hessian : ndarray, shape (P, P)
        ``H = Jᵀ diag(ψ') J`` of the fit (with priors, the posterior's).
    names : tuple of str
        The parameters' names, length ``P``.

    Returns
    -------
    tuple of str
    """
    size = hessian.shape[0]
    if size == 0 or not np.isfinite(hessian).all():
        return ()
    d = np.sqrt(np.maximum(np.diagonal(hessian), 0.0))
    dead = ~(d > 1e-300)
    live = np.flatnonzero(~dead)
    chosen = dead.copy()
    if live.size:
        scaled = hessian[np.ix_(live, live)] / np.outer(d[live], d[live])
        values, vectors = np.linalg.eigh(scaled)
        weak = values < UNSEPARATED_BELOW * values[-1]
        if weak.any():
            share = (vectors[:, weak] ** 2).max(axis=1)
            chosen[live[share >= UNSEPARATED_SHARE]] = True
    return tuple(n for n, c in zip(names, chosen, strict=True) if c)
