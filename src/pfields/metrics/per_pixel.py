"""Per-pixel errors between two fields, and their mean (APFD), in radians."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import check_mask, check_unit_interval
from ..errors import InvalidInputError
from ..fields import PerspectiveField, check_field

__all__ = ["apfd", "latitude_error", "pfd", "up_error"]

FloatArray = NDArray[np.floating[Any]]


def check_pair(
    a: object, b: object, names: tuple[str, str] = ("a", "b")
) -> tuple[PerspectiveField, PerspectiveField]:
    fa, fb = check_field(a, names[0]), check_field(b, names[1])
    if fa.shape != fb.shape:
        raise InvalidInputError(
            f"{names[0]} and {names[1]} must have the same shape; got {fa.shape} and {fb.shape}"
        )
    return fa, fb


def _up_angle(a: FloatArray, b: FloatArray) -> FloatArray:
    """Unsigned angle between 2-vectors ``(..., 2)``, radians in ``[0, π]``."""
    cross = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    dot = a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]
    out: FloatArray = np.arctan2(np.abs(cross), dot)
    return out


def _up_angle_of_float32(a: NDArray[np.float32], b: NDArray[np.float32]) -> NDArray[np.float64]:
    """``_up_angle`` of float32 vectors in float64, bit for bit, in 60 % of the time.

    Widened to float64, ``conj(a)·b = a·b + i (a × b)`` is one complex product instead of
    four strided real ones. The products of float32 numbers are exact in float64, so the
    dot and the cross are each rounded once, fused multiply-add or not: the same bits as
    the real formula (which is why this route is kept to float32 inputs).
    """
    z = a.astype(np.float64, order="C").view(np.complex128)[..., 0]
    np.conjugate(z, out=z)
    z *= b.astype(np.float64, order="C").view(np.complex128)[..., 0]
    cross = np.abs(z.imag, out=np.empty(z.shape))  # an array also when 0-d
    out: NDArray[np.float64] = np.arctan2(cross, z.real, out=cross)
    return out


def _common_dtype(a: PerspectiveField, b: PerspectiveField) -> np.dtype[Any]:
    return np.result_type(a.dtype, b.dtype)


def up_error(a: PerspectiveField, b: PerspectiveField) -> FloatArray:
    """Angle between the up vectors of two fields, per pixel.

    Parameters
    ----------
    a, b : PerspectiveField
        Fields of the same shape ``(...)``.

    Returns
    -------
    error : ndarray, shape (...)
        Radians in ``[0, π]``; NaN where either field is invalid. The dtype is the
        common float type of the two fields.

    Notes
    -----
    ``atan2(|a × b|, a · b)`` is accurate for every angle, unlike ``acos(a · b)``, which
    loses half the digits near 0 and π.

    Examples
    --------
    >>> import numpy as np, pfields as pf
    >>> a = pf.PerspectiveField([[0.0, -1.0]], [0.0])
    >>> b = pf.PerspectiveField([[1.0, -1.0]], [0.0])
    >>> float(np.degrees(pf.up_error(a, b))[0])
    45.0
    """
    fa, fb = check_pair(a, b)
    dt = _common_dtype(fa, fb)
    return _up_angle(fa.up.astype(dt, copy=False), fb.up.astype(dt, copy=False))


def latitude_error(a: PerspectiveField, b: PerspectiveField) -> FloatArray:
    """Absolute difference of the latitudes of two fields, per pixel.

    Parameters
    ----------
    a, b : PerspectiveField
        Fields of the same shape ``(...)``.

    Returns
    -------
    error : ndarray, shape (...)
        ``|φa − φb|`` in radians, in ``[0, π]``; NaN where either field is invalid.

    Notes
    -----
    Latitudes lie in ``[−π/2, π/2]``, so their difference never wraps and the plain
    difference is the exact angle between the two elevations.
    """
    fa, fb = check_pair(a, b)
    dt = _common_dtype(fa, fb)
    out: FloatArray = np.abs(fa.latitude.astype(dt, copy=False) - fb.latitude.astype(dt))
    return out


def pfd(a: PerspectiveField, b: PerspectiveField, up_weight: float = 0.5) -> FloatArray:
    """Perspective Field Discrepancy per pixel (paper Eq. 3 before the mean).

    Parameters
    ----------
    a, b : PerspectiveField
        Fields of the same shape ``(...)``.
    up_weight : float, optional
        ``λ`` in ``[0, 1]``: the weight of the up error (the latitude error gets
        ``1 − λ``). The paper uses 0.5.

    Returns
    -------
    discrepancy : ndarray, shape (...)
        ``λ·up_error + (1 − λ)·latitude_error`` in radians; NaN where either field is
        invalid.
    """
    w = check_unit_interval("up_weight", up_weight)
    up = up_error(a, b)
    latitude = latitude_error(a, b)
    out: FloatArray = w * up + (1.0 - w) * latitude
    return out.astype(up.dtype, copy=False)


def selection(
    a: PerspectiveField, b: PerspectiveField, mask: ArrayLike | None
) -> NDArray[np.bool_]:
    """Pixels valid in both fields and inside ``mask``; raises when there are none."""
    both = a.valid & b.valid
    if mask is not None:
        both = both & check_mask("mask", mask, a.shape)
    if not both.any():
        where = "" if mask is None else " and inside mask"
        raise InvalidInputError(
            f"no pixel is valid in both fields{where} ({a.valid.sum()} valid in the first, "
            f"{b.valid.sum()} in the second, of {a.valid.size}); the error is undefined"
        )
    return both


def selected_errors(
    a: PerspectiveField, b: PerspectiveField, selection: NDArray[np.bool_]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Up and latitude errors (float64, radians) of the selected pixels, flattened."""
    # Errors over the whole grid, then one 1-D selection: indexing (H, W, 2) with an
    # (H, W) mask first would copy three times as much, slowly.
    if a.up.dtype == b.up.dtype == np.float32:
        up = _up_angle_of_float32(a.up, b.up)
    else:
        up = np.asarray(
            _up_angle(a.up.astype(np.float64, copy=False), b.up.astype(np.float64, copy=False)),
            dtype=np.float64,
        )
    latitude: NDArray[np.float64] = np.abs(
        a.latitude.astype(np.float64, copy=False) - b.latitude.astype(np.float64, copy=False)
    )
    if selection.all():
        return up.reshape(-1), latitude.reshape(-1)
    flat = selection.reshape(-1)
    return up.reshape(-1)[flat], latitude.reshape(-1)[flat]


def apfd(
    a: PerspectiveField,
    b: PerspectiveField,
    *,
    mask: ArrayLike | None = None,
    up_weight: float = 0.5,
) -> float:
    """Average Perspective Field Discrepancy (paper Eq. 3), radians.

    Parameters
    ----------
    a, b : PerspectiveField
        Fields of the same shape ``(...)``.
    mask : array_like of bool, shape (...), optional
        Restrict the mean to these pixels (e.g. an object's mask).
    up_weight : float, optional
        ``λ`` in ``[0, 1]``, the weight of the up error; default 0.5 as in the paper.

    Returns
    -------
    float
        The mean of [`pfd`][pfields.metrics.per_pixel.pfd] over the pixels valid in both fields and
        inside
        ``mask``, in radians (computed in float64).

    Raises
    ------
    InvalidInputError
        When no pixel is selected (the mean would be NaN), or for a bad weight or mask.

    References
    ----------
    L. Jin et al., "Perspective Fields for Single Image Camera Calibration", CVPR 2023,
    Eq. 3.
    """
    fa, fb = check_pair(a, b)
    w = check_unit_interval("up_weight", up_weight)
    sel = selection(fa, fb, mask)
    up, latitude = selected_errors(fa, fb, sel)
    return float(np.mean(w * up + (1.0 - w) * latitude))
