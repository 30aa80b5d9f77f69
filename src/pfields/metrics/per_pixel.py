"""Per-pixel errors between two fields, and their mean (APFD), in radians.

The per-pixel errors and APFD are computed in the fields' array library (NumPy, or torch
and the other array-API libraries: differentiable, on the fields' device); the summaries
(``pfields.metrics.summaries``) read host NumPy copies and return Python and NumPy numbers.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Literal, TypeVar, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._backend import is_array, namespace, to_numpy
from .._checks import check_bool, check_mask, check_unit_interval
from .._compiled import Kernels
from .._fastmath import atan2_float64
from ..errors import InvalidInputError
from ..fields import PerspectiveField, check_field

__all__ = ["apfd", "latitude_error", "pfd", "up_error"]

FloatArray = NDArray[np.floating[Any]]
T = TypeVar("T")

#: The compiled per-pixel errors (``pfields[fast]``; ``_compiled_kernels``): the same bits
#: as ``_grid_errors``' NumPy passes, in one pass.
KERNELS = Kernels("pfields.metrics._compiled_kernels")


def _library(field: PerspectiveField) -> str:
    return f"{type(field.up).__module__.split('.')[0]} on {field.device}"


def check_pair(
    a: object, b: object, names: tuple[str, str] = ("a", "b")
) -> tuple[PerspectiveField, PerspectiveField]:
    """Two fields of one shape, array library and device."""
    fa, fb = check_field(a, names[0]), check_field(b, names[1])
    if fa.shape != fb.shape:
        raise InvalidInputError(
            f"{names[0]} and {names[1]} must have the same shape; got {fa.shape} and {fb.shape}"
        )
    if fa.xp is not fb.xp or str(fa.device) != str(fb.device):
        raise InvalidInputError(
            f"{names[0]} and {names[1]} must hold arrays of one library on one device; "
            f"{names[0]} is {_library(fa)}, {names[1]} {_library(fb)} (field.to_numpy() "
            "gives the NumPy copy of a field)"
        )
    return fa, fb


def _numpy(field: PerspectiveField) -> bool:
    return isinstance(field.up, np.ndarray)


def _host_mask(mask: ArrayLike) -> ArrayLike:
    """A mask of any array library as a host NumPy array (anything else unchanged)."""
    return to_numpy(mask) if is_array(mask) else mask


def _check_items(field: PerspectiveField) -> None:
    if not field.shape:
        raise InvalidInputError(
            "per_item=True needs fields with a leading item axis, shape (B, ...); got shape ()"
        )


def over_items(
    one: Callable[[PerspectiveField, PerspectiveField, ArrayLike | None], T],
    a: PerspectiveField,
    b: PerspectiveField,
    mask: ArrayLike | None,
) -> list[T]:
    """``one(a[i], b[i], mask[i])`` for each item ``i`` of the first axis of two fields.

    An error of one item is raised again with the item's index in front.
    """
    _check_items(a)
    m = None if mask is None else check_mask("mask", _host_mask(mask), a.shape)
    out = []
    for i in range(a.shape[0]):
        try:
            out.append(one(a[i], b[i], None if m is None else m[i]))
        except InvalidInputError as error:
            raise InvalidInputError(f"item {i} of the batch: {error}") from error
    return out


def _up_angle(a: FloatArray, b: FloatArray) -> FloatArray:
    """Unsigned angle between 2-vectors ``(..., 2)``, radians in ``[0, π]``.

    ``atan2(|a × b|, a · b)``; float64 by ``_up_angle_of_float64`` (no libm call), any
    other dtype by NumPy's ``arctan2`` in that dtype.
    """
    if a.dtype == b.dtype == np.float64:
        return _up_angle_of_float64(a, b)
    cross = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    dot = a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]
    out: FloatArray = np.arctan2(np.abs(cross), dot)
    return out


#: Pixels per block of the up angles (their float64 temporaries stay in cache).
_BLOCK = 1 << 14


def _up_angle_of_float64(a: FloatArray, b: FloatArray) -> NDArray[np.float64]:
    """``_up_angle`` of float64 vectors, in blocks of ``_BLOCK`` that stay in cache.

    The dot and the cross are the real formula's, operation for operation (the same
    bits); the angle is [`atan2_float64`][pfields._fastmath.atan2_float64]'s,
    within 1e-15 relative + 1e-16 absolute of NumPy's ``arctan2`` and about 2× faster where
    that is libm's scalar call (12–14 against 28 ms at 1024×768 on the project's VM).
    """
    shape = a.shape[:-1]
    va, vb = a.reshape(-1, 2), b.reshape(-1, 2)
    n = va.shape[0]
    out: NDArray[np.float64] = np.empty(n)
    size = max(1, min(n, _BLOCK))
    cross, dot, work = (np.empty(size) for _ in range(3))
    for k0 in range(0, n, size):
        k1 = min(n, k0 + size)
        x, y, t = cross[: k1 - k0], dot[: k1 - k0], work[: k1 - k0]
        a0, a1, b0, b1 = va[k0:k1, 0], va[k0:k1, 1], vb[k0:k1, 0], vb[k0:k1, 1]
        np.multiply(a0, b1, out=x)
        np.multiply(a1, b0, out=t)
        np.subtract(x, t, out=x)
        np.abs(x, out=x)
        np.multiply(a0, b0, out=y)
        np.multiply(a1, b1, out=t)
        np.add(y, t, out=y)
        atan2_float64(x, y, out[k0:k1], y_nonnegative=True)
    return out.reshape(shape)


def _up_angle_of_float32(a: NDArray[np.float32], b: NDArray[np.float32]) -> NDArray[np.float64]:
    """``_up_angle`` of float32 vectors in float64: the real formula's dot and cross.

    Widened to float64, ``conj(a)·b = a·b + i (a × b)`` is one complex product instead of
    four strided real ones. The products of float32 numbers are exact in float64, so the
    dot and the cross are each rounded once, fused multiply-add or not: the same bits as
    the real formula (which is why this route is kept to float32 inputs); the angle as in
    ``_up_angle_of_float64``. In blocks of ``_BLOCK`` vectors: the widened copies and the
    product never leave the cache.
    """
    shape = a.shape[:-1]
    va, vb = a.reshape(-1, 2), b.reshape(-1, 2)
    n = va.shape[0]
    out: NDArray[np.float64] = np.empty(n)
    za = np.empty(max(1, min(n, _BLOCK)), dtype=np.complex128)
    zb = np.empty_like(za)
    for k0 in range(0, n, _BLOCK):
        k1 = min(n, k0 + _BLOCK)
        x, y = za[: k1 - k0], zb[: k1 - k0]
        x.view(np.float64).reshape(-1, 2)[...] = va[k0:k1]
        y.view(np.float64).reshape(-1, 2)[...] = vb[k0:k1]
        np.conjugate(x, out=x)
        x *= y
        cross = np.abs(x.imag, out=out[k0:k1])
        atan2_float64(cross, x.real, cross, y_nonnegative=True)
    return out.reshape(shape)


def _common_dtype(a: PerspectiveField, b: PerspectiveField) -> np.dtype[Any]:
    return np.result_type(a.dtype, b.dtype)


def _errors_any(a: PerspectiveField, b: PerspectiveField, dtype: Any = None) -> tuple[Any, Any]:
    """Up and latitude errors of two fields of another library than NumPy, in it.

    Computed in ``dtype`` (default: the fields' common dtype). ``where`` with safe
    operands (the vector ``(−1, −1)`` in both fields, latitude 0) where either field is
    invalid: the errors are NaN there, their gradients zero.
    """
    xp = a.xp
    dt = xp.result_type(a.dtype, b.dtype) if dtype is None else dtype
    both = a.valid & b.valid
    inside = both[..., None]
    ua = xp.where(inside, xp.astype(a.up, dt), -1.0)
    ub = xp.where(inside, xp.astype(b.up, dt), -1.0)
    cross = ua[..., 0] * ub[..., 1] - ua[..., 1] * ub[..., 0]
    dot = ua[..., 0] * ub[..., 0] + ua[..., 1] * ub[..., 1]
    up = xp.where(both, xp.atan2(xp.abs(cross), dot), xp.nan)
    la = xp.where(both, xp.astype(a.latitude, dt), 0.0)
    lb = xp.where(both, xp.astype(b.latitude, dt), 0.0)
    return up, xp.where(both, xp.abs(la - lb), xp.nan)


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
        common float type of the two fields. For fields of another array library
        (torch), an array of that library on their device, differentiable (gradient
        zero where either field is invalid).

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
    if not _numpy(fa):
        return _errors_any(fa, fb)[0]  # type: ignore[no-any-return]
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
        ``|φa − φb|`` in radians, in ``[0, π]``; NaN where either field is invalid. An
        array of the fields' library for fields of another one (as ``up_error``).

    Notes
    -----
    Latitudes lie in ``[−π/2, π/2]``, so their difference never wraps and the plain
    difference is the exact angle between the two elevations.
    """
    fa, fb = check_pair(a, b)
    if not _numpy(fa):
        return _errors_any(fa, fb)[1]  # type: ignore[no-any-return]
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
        invalid. An array of the fields' library for fields of another one
        (differentiable: a training loss is ``pfd(pred, gt)[valid].mean()``).
    """
    w = check_unit_interval("up_weight", up_weight)
    fa, fb = check_pair(a, b)
    if not _numpy(fa):
        up_any, latitude_any = _errors_any(fa, fb)
        return w * up_any + (1.0 - w) * latitude_any  # type: ignore[no-any-return]
    up = up_error(fa, fb)
    latitude = latitude_error(fa, fb)
    out: FloatArray = w * up + (1.0 - w) * latitude
    return out.astype(up.dtype, copy=False)


def selection(
    a: PerspectiveField, b: PerspectiveField, mask: ArrayLike | None
) -> NDArray[np.bool_]:
    """Pixels valid in both fields and inside ``mask``; raises when there are none."""
    both = a.valid & b.valid
    if mask is not None:
        both = both & check_mask("mask", _host_mask(mask), a.shape)
    if not both.any():
        where = "" if mask is None else " and inside mask"
        raise InvalidInputError(
            f"no pixel is valid in both fields{where} ({a.valid.sum()} valid in the first, "
            f"{b.valid.sum()} in the second, of {a.valid.size}); the error is undefined"
        )
    return both


def selected_errors(
    a: PerspectiveField,
    b: PerspectiveField,
    selection: NDArray[np.bool_],
    compiled: bool = True,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Up and latitude errors (float64, radians) of the selected pixels, flattened.

    ``compiled=False``: NumPy's passes even where the kernel would run (the same bits).
    """
    # Errors over the whole grid, then one 1-D selection: indexing (H, W, 2) with an
    # (H, W) mask first would copy three times as much, slowly.
    up, latitude = _grid_errors(a.up, b.up, a.latitude, b.latitude, compiled)
    if selection.all():
        return up.reshape(-1), latitude.reshape(-1)
    flat = selection.reshape(-1)
    return up.reshape(-1)[flat], latitude.reshape(-1)[flat]


def _grid_errors(
    up_a: FloatArray,
    up_b: FloatArray,
    latitude_a: FloatArray,
    latitude_b: FloatArray,
    compiled: bool = True,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Up and latitude errors (float64, radians) at every pixel of two NumPy fields.

    The compiled kernel (``KERNELS``) for two fields of one dtype on a grid large enough
    (and ``compiled``), else NumPy's passes; the same bits either way
    (``_compiled_kernels``).
    """
    shape = latitude_a.shape
    dtypes = {up_a.dtype, up_b.dtype, latitude_a.dtype, latitude_b.dtype}
    one = len(dtypes) == 1 and dtypes <= {np.dtype(np.float32), np.dtype(np.float64)}
    if one and compiled and KERNELS.use(latitude_a.size):
        columns = shape[-1] if shape else 1
        rows = latitude_a.size // max(columns, 1)
        up: NDArray[np.float64] = np.empty(shape)
        latitude: NDArray[np.float64] = np.empty(shape)
        grids = (
            up_a.reshape(rows, 2 * columns),
            up_b.reshape(rows, 2 * columns),
            latitude_a.reshape(rows, columns),
            latitude_b.reshape(rows, columns),
            up.reshape(rows, columns),
            latitude.reshape(rows, columns),
        )
        if KERNELS.run_rows("errors", rows, *grids):
            return up, latitude
    if up_a.dtype == up_b.dtype == np.float32:
        up = _up_angle_of_float32(up_a, up_b)
    else:
        up = np.asarray(
            _up_angle(up_a.astype(np.float64, copy=False), up_b.astype(np.float64, copy=False)),
            dtype=np.float64,
        )
    # In float64 by the ufunc's own casting (no widened copies), then in place.
    latitude = np.empty(shape)  # an array even for 0-d
    np.subtract(latitude_a, latitude_b, out=latitude, dtype=np.float64)
    np.abs(latitude, out=latitude)
    return up, latitude


@overload
def apfd(
    a: PerspectiveField,
    b: PerspectiveField,
    *,
    mask: ArrayLike | None = ...,
    up_weight: float = ...,
    per_item: Literal[False] = ...,
) -> float: ...


@overload
def apfd(
    a: PerspectiveField,
    b: PerspectiveField,
    *,
    mask: ArrayLike | None = ...,
    up_weight: float = ...,
    per_item: Literal[True],
) -> NDArray[np.float64]: ...


def apfd(
    a: PerspectiveField,
    b: PerspectiveField,
    *,
    mask: ArrayLike | None = None,
    up_weight: float = 0.5,
    per_item: bool = False,
) -> float | NDArray[np.float64]:
    """Average Perspective Field Discrepancy (paper Eq. 3), radians.

    Parameters
    ----------
    a, b : PerspectiveField
        Fields of the same shape ``(...)``, of one array library and device.
    mask : array_like of bool, shape (...), optional
        Restrict the mean to these pixels (e.g. an object's mask); NumPy or an array of
        the fields' library.
    up_weight : float, optional
        ``λ`` in ``[0, 1]``, the weight of the up error; default 0.5 as in the paper.
    per_item : bool, optional
        ``False`` (default): one mean over every selected pixel of the fields, whatever
        their shape (a batch ``(B, H, W)`` pools its pixels). ``True``: one APFD per item
        of the first axis, ``apfd(a[i], b[i], mask=mask[i])``.

    Returns
    -------
    float or ndarray of float64, shape (B,)
        The mean of [`pfd`][pfields.metrics.per_pixel.pfd] over the pixels valid in both
        fields and inside ``mask``, in radians (computed in float64); per item with
        ``per_item=True``. For fields of another array library (torch), a float64 array
        of that library on the fields' device, 0-d or ``(B,)``, differentiable (a loss
        per image): the sum of the selected pixels' ``pfd`` over their count.

    Raises
    ------
    InvalidInputError
        When no pixel is selected (the mean would be NaN; with ``per_item``, in any
        item: the message names it), or for a bad weight or mask.

    References
    ----------
    L. Jin et al., "Perspective Fields for Single Image Camera Calibration", CVPR 2023,
    Eq. 3.
    """
    fa, fb = check_pair(a, b)
    w = check_unit_interval("up_weight", up_weight)
    items = check_bool("per_item", per_item)
    if not _numpy(fa):
        out: Any = _apfd_any(fa, fb, mask, w, items)
        return out  # type: ignore[no-any-return]
    return _apfd_numpy(fa, fb, mask, w, items)


def _apfd_numpy(
    a: PerspectiveField, b: PerspectiveField, mask: ArrayLike | None, w: float, per_item: bool
) -> float | NDArray[np.float64]:
    if per_item:

        def one(x: PerspectiveField, y: PerspectiveField, m: ArrayLike | None) -> float:
            return _apfd(x, y, m, w)

        return np.array(over_items(one, a, b, mask), dtype=np.float64)
    return _apfd(a, b, mask, w)


def _apfd(a: PerspectiveField, b: PerspectiveField, mask: ArrayLike | None, w: float) -> float:
    sel = selection(a, b, mask)
    up, latitude = selected_errors(a, b, sel)
    return float(np.mean(w * up + (1.0 - w) * latitude))


def _apfd_any(
    a: PerspectiveField, b: PerspectiveField, mask: ArrayLike | None, w: float, per_item: bool
) -> Any:
    """``apfd`` of two fields of another library than NumPy, in it (differentiable).

    The pixels outside the selection add ``where(selected, pfd, 0)``: zero, and zero
    gradient (``pfd`` is computed with safe operands there). An empty selection is
    reported by the NumPy route, with its message.
    """
    if per_item:
        _check_items(a)
    xp = a.xp
    selected: Any = a.valid & b.valid
    host_mask = None if mask is None else check_mask("mask", _host_mask(mask), a.shape)
    if host_mask is not None:
        inside: Any = mask if is_array(mask) and namespace(mask) is xp else None
        if inside is None or str(getattr(inside, "device", "cpu")) != str(a.device):
            inside = xp.asarray(host_mask, device=a.device)
        selected = selected & inside
    up, latitude = _errors_any(a, b, xp.float64)
    values = xp.where(selected, w * up + (1.0 - w) * latitude, 0.0)
    axes = tuple(range(1, len(a.shape))) if per_item else None
    count = xp.sum(xp.astype(selected, xp.int64), axis=axes)
    if bool(xp.any(count == 0)):  # the NumPy route raises, naming the item
        _apfd_numpy(a.to_numpy(), b.to_numpy(), host_mask, w, per_item)
    return xp.sum(values, axis=axes) / xp.astype(count, xp.float64)
