"""The generic constructor of a Perspective Field: arrays of any array-API library.

[`PerspectiveField`][pfields.PerspectiveField] keeps torch (CuPy, JAX) arrays in their
library, dtype and device and in the autograd graph: the checks run on detached values,
the values are computed with ``where`` and safe operands (``docs/backends.md``).
"""

from __future__ import annotations

import contextlib
import math
from typing import Any

import numpy as np

from .._backend import detach, dtype_name, is_array, namespace, to_numpy
from .._checks import float_dtype
from ..errors import InvalidInputError, InvalidTypeError

__all__ = ["foreign", "itemsize", "namespace_float_dtype", "validated_any"]


def foreign(value: object) -> bool:
    """Whether ``value`` is an array of another library than NumPy (a torch tensor, ...)."""
    return not isinstance(value, np.ndarray) and is_array(value)


def _library(value: object) -> str:
    return f"{type(value).__module__.split('.')[0]}.{type(value).__name__}"


def itemsize(xp: Any, dtype: Any) -> int:
    return 4 if dtype_name(xp, dtype) == "float32" else 8


def namespace_float_dtype(xp: Any, dtype: Any, name: str = "dtype") -> Any:
    """float32 or float64 of namespace ``xp``, named by ``dtype``.

    ``dtype`` may be a name (``"float32"``), a NumPy dtype or type, or ``xp``'s own dtype
    (``torch.float32``).

    Raises
    ------
    InvalidInputError
        For any other dtype.
    """
    found = dtype if isinstance(dtype, str) else dtype_name(xp, dtype)
    if found not in ("float32", "float64"):
        with contextlib.suppress(InvalidInputError, InvalidTypeError):  # NumPy's dtypes
            found = float_dtype(dtype, name).name
    if found not in ("float32", "float64"):
        raise InvalidInputError(f"{name} must be float32 or float64; got {dtype!r}")
    return getattr(xp, found)


def _first_index(bad: Any) -> tuple[int, ...]:
    """The index of the first True of a bool array of any library (on the host)."""
    host = to_numpy(bad)
    return tuple(int(i) for i in np.argwhere(host)[0])


def _check_arrays_any(up: Any, latitude: Any, valid: Any) -> Any:
    """The namespace of a field's arrays of another library; their types, shapes, devices."""
    given = {"up": up, "latitude": latitude}
    if valid is not None:
        given["valid"] = valid
    first = next(n for n, v in given.items() if foreign(v))
    xp = namespace(given[first])
    library = _library(given[first])
    device = str(getattr(given[first], "device", "cpu"))
    for name, value in given.items():
        same = foreign(value)
        if same:
            try:
                same = namespace(given[first], value) is xp
            except TypeError:
                same = False
        if not same:
            raise InvalidTypeError(
                f"{name} must be an array of the library of {first} ({library}); got "
                f"{_library(value)} — a field's arrays share one library (convert with "
                "the library's asarray, or pass NumPy arrays only)"
            )
        found = str(getattr(value, "device", "cpu"))
        if found != device:
            raise InvalidInputError(f"{name} is on {found}; {first} is on {device}")
    for name in ("up", "latitude"):
        kind = dtype_name(xp, given[name].dtype)
        if kind not in ("float32", "float64"):
            raise InvalidTypeError(
                f"{name} must be a float32 or float64 array; got dtype {kind} (arrays of "
                "other libraries than NumPy are not converted)"
            )
    if up.dtype != latitude.dtype:
        raise InvalidInputError(
            f"latitude must have the dtype of up ({dtype_name(xp, up.dtype)}); got "
            f"{dtype_name(xp, latitude.dtype)} — cast one of them (arrays of other "
            "libraries than NumPy are not converted)"
        )
    shape = tuple(int(n) for n in up.shape)
    if not shape or shape[-1] != 2:
        hint = " — is this an RGB image?" if shape and shape[-1] in (3, 4) else ""
        raise InvalidInputError(f"up must have shape (..., H, W, 2); got {shape}{hint}")
    lat_shape = tuple(int(n) for n in latitude.shape)
    if shape[:-1] != lat_shape:
        raise InvalidInputError(
            f"latitude must have shape {shape[:-1]} to match up {shape}; got {lat_shape}"
        )
    if valid is not None:
        kind = dtype_name(xp, valid.dtype)
        if kind != "bool":
            raise InvalidTypeError(f"valid must be a bool array; got dtype {kind}")
        if tuple(int(n) for n in valid.shape) != lat_shape:
            raise InvalidInputError(
                f"valid must have shape {lat_shape}; got {tuple(int(n) for n in valid.shape)}"
            )
    return xp


def validated_any(up: Any, latitude: Any, valid: Any, *, copy: bool) -> tuple[Any, Any, Any]:
    """The constructor's checks and values for arrays of another library, differentiably.

    The checks run on detached values (one reduction each, read on the host only to word
    an error); the values are computed with ``where`` and safe operands from the attached
    arrays, so that gradients reach ``up`` and ``latitude`` and are zero (never NaN) at
    invalid pixels.
    """
    xp = _check_arrays_any(up, latitude, valid)
    u0, u1 = up[..., 0], up[..., 1]
    finite = xp.isfinite(latitude) & xp.isfinite(u0) & xp.isfinite(u1)
    mask = finite if valid is None else xp.asarray(valid, copy=True) if copy else valid
    bad = mask & ~finite
    if bool(xp.any(bad)):
        count = int(xp.sum(xp.astype(bad, xp.int64)))
        raise InvalidInputError(
            f"up and latitude must be finite where valid is True; {count} pixel(s) are not, "
            f"the first at index {_first_index(bad)}"
        )
    lat = detach(latitude)
    magnitude = xp.where(mask, xp.abs(lat), 0.0)
    if bool(xp.any(magnitude > math.pi / 2 * (1 + 1e-7))):
        raise InvalidInputError(
            f"latitude must lie in [-π/2, π/2] radians; got |latitude| up to "
            f"{float(xp.max(magnitude)):g} — is it in degrees? Use radians"
        )
    largest = xp.where(mask, xp.maximum(xp.abs(u0), xp.abs(u1)), 1.0)
    zero = detach(largest) == 0
    if bool(xp.any(zero)):
        count = int(xp.sum(xp.astype(zero, xp.int64)))
        raise InvalidInputError(
            f"up vectors must be non-zero where valid; {count} are zero, the first at "
            f"index {_first_index(zero)}"
        )
    # Scaled by the largest component first (no overflow or underflow in the square),
    # then normalised; the result is independent of the scale, and so is its gradient.
    v0 = xp.where(mask, u0, 1.0) / largest
    v1 = xp.where(mask, u1, 0.0) / largest
    norm = xp.sqrt(v0 * v0 + v1 * v1)
    unit = [xp.where(mask, v0 / norm, xp.nan), xp.where(mask, v1 / norm, xp.nan)]
    clipped = xp.clip(xp.where(mask, latitude, 0.0), -math.pi / 2, math.pi / 2)
    return xp.stack(unit, axis=-1), xp.where(mask, clipped, xp.nan), mask
