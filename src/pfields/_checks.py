"""Validators for the public boundary: each returns the cleaned value or raises.

Private kernels trust their inputs; every public function calls these once.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, DTypeLike, NDArray

from .errors import InvalidInputError, InvalidTypeError

__all__ = [
    "as_float_array",
    "check_angle",
    "check_finite",
    "check_homography",
    "check_positive",
    "check_size",
    "float_dtype",
    "points",
]


def _is_real_scalar(value: object) -> bool:
    if isinstance(value, bool):
        return False
    if isinstance(value, numbers.Real):
        return True
    return isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf"


def check_finite(name: str, value: Any) -> float:
    """Return ``value`` as a finite Python float, or raise naming ``name``."""
    if not _is_real_scalar(value):
        raise InvalidTypeError(f"{name} must be a real number; got {type(value).__name__}")
    out = float(value)
    if not math.isfinite(out):
        raise InvalidInputError(f"{name} must be finite; got {out}")
    return out


def check_positive(name: str, value: Any) -> float:
    """Return ``value`` as a finite float > 0."""
    out = check_finite(name, value)
    if out <= 0:
        raise InvalidInputError(f"{name} must be > 0 pixels; got {out}")
    return out


def check_size(name: str, value: Any) -> int:
    """Return ``value`` as a positive int (an image width or height in pixels)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        if isinstance(value, numbers.Real) and float(value).is_integer() and float(value) > 0:
            return int(float(value))
        raise InvalidInputError(f"{name} must be a positive whole number of pixels; got {value!r}")
    if value <= 0:
        raise InvalidInputError(f"{name} must be a positive whole number of pixels; got {value}")
    return int(value)


def check_angle(name: str, value: Any, low: float, high: float, *, unit_hint: bool = True) -> float:
    """Return ``value`` as a float angle in radians inside ``[low, high]``.

    When the value is out of range but would fit in degrees, the message says so.
    """
    out = check_finite(name, value)
    if not low <= out <= high:
        hint = ""
        far = abs(out) > 2 * max(abs(low), abs(high))
        if unit_hint and far and low <= math.radians(out) <= high:
            hint = f" — is this in degrees? Pass math.radians({out:g})"
        raise InvalidInputError(
            f"{name} must lie in [{low:.6g}, {high:.6g}] radians; got {out:g}{hint}"
        )
    return out


def float_dtype(dtype: DTypeLike, name: str = "dtype") -> np.dtype[np.floating[Any]]:
    """Return float32 or float64, or raise for any other requested dtype."""
    try:
        out = np.dtype(dtype)
    except TypeError as error:
        raise InvalidTypeError(f"{name} must be float32 or float64; got {dtype!r}") from error
    if out not in (np.dtype(np.float32), np.dtype(np.float64)):
        raise InvalidInputError(f"{name} must be float32 or float64; got {out}")
    return out  # type: ignore[return-value]


def as_float_array(name: str, value: ArrayLike) -> NDArray[np.floating[Any]]:
    """Return ``value`` as a float array: float32/float64 kept, integers and bools to float64."""
    try:
        arr = np.asarray(value)
    except Exception as error:  # pragma: no cover - numpy raises many kinds
        raise InvalidTypeError(f"{name} must be array-like; got {type(value).__name__}") from error
    if arr.dtype.kind == "f":
        if arr.dtype not in (np.dtype(np.float32), np.dtype(np.float64)):
            arr = arr.astype(np.float64)
        return arr
    if arr.dtype.kind in "iub":
        return arr.astype(np.float64)
    raise InvalidTypeError(f"{name} must hold real numbers; got dtype {arr.dtype}")


def points(name: str, value: ArrayLike, dim: int) -> NDArray[np.floating[Any]]:
    """Return ``value`` as a float array of shape ``(..., dim)``."""
    arr = as_float_array(name, value)
    if arr.ndim == 0 or arr.shape[-1] != dim:
        what = "pixel coordinates (x, y)" if dim == 2 else "3-D points (x, y, z)"
        raise InvalidInputError(
            f"{name} must have shape (..., {dim}) holding {what}; got {arr.shape}"
        )
    return arr


def check_homography(name: str, value: ArrayLike) -> NDArray[np.float64]:
    """Return a finite, non-singular 3×3 float64 copy of ``value``."""
    h = np.array(as_float_array(name, value), dtype=np.float64)
    if h.shape != (3, 3):
        raise InvalidInputError(f"{name} must have shape (3, 3); got {h.shape}")
    if not np.isfinite(h).all():
        raise InvalidInputError(f"{name} must be finite; got {h.tolist()}")
    singular = np.linalg.svd(h, compute_uv=False)
    if singular[-1] <= 1e-12 * singular[0]:
        raise InvalidInputError(
            f"{name} must be invertible; got singular values {singular.tolist()}"
        )
    return h
