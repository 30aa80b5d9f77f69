"""Validators for the public boundary: each returns the cleaned value or raises.

Private kernels trust their inputs; every public function calls these once. This module
is the validation vocabulary of the core layer (numbers, sizes, arrays, masks, boxes,
images, random generators); the checks of pfields' own types live beside the types
([`pfields.cameras.check_camera`][pfields.cameras.check_camera],
[`pfields.fields.check_field`][pfields.fields.check_field]).
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, DTypeLike, NDArray

from .errors import InvalidInputError, InvalidTypeError

__all__ = [
    "IMAGE_DTYPES",
    "as_float_array",
    "check_angle",
    "check_box",
    "check_finite",
    "check_homography",
    "check_image",
    "check_mask",
    "check_positive",
    "check_rng",
    "check_size",
    "check_unit_interval",
    "float_dtype",
    "points",
]

#: Pixel types of the images pfields reads, transforms and renders.
IMAGE_DTYPES = (np.dtype(np.uint8), np.dtype(np.uint16), np.dtype(np.float32), np.dtype(np.float64))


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


def check_unit_interval(name: str, value: Any) -> float:
    """Return ``value`` as a float in ``[0, 1]`` (a weight, a probability, a fraction)."""
    out = check_finite(name, value)
    if not 0.0 <= out <= 1.0:
        raise InvalidInputError(f"{name} must lie in [0, 1]; got {out:g}")
    return out


def check_mask(name: str, value: ArrayLike, shape: tuple[int, ...]) -> NDArray[np.bool_]:
    """Return ``value`` as a bool array of ``shape`` (True = use the pixel)."""
    m = np.asarray(value)
    if m.dtype != np.bool_:
        raise InvalidTypeError(
            f"{name} must be a bool array (True = use the pixel); got dtype {m.dtype}"
            " — use mask != 0 for a 0/1 image"
        )
    if m.shape != shape:
        raise InvalidInputError(f"{name} must have shape {shape}; got {m.shape}")
    return m


def check_rng(name: str, value: object) -> np.random.Generator:
    """A NumPy Generator from ``value``: a Generator, an int seed (≥ 0) or None (fresh)."""
    if isinstance(value, np.random.Generator):
        return value
    if value is None or (not isinstance(value, bool) and isinstance(value, numbers.Integral)):
        if value is not None and int(value) < 0:
            raise InvalidInputError(f"{name} seed must be ≥ 0; got {value}")
        return np.random.default_rng(None if value is None else int(value))
    raise InvalidTypeError(
        f"{name} must be a numpy.random.Generator, an int seed or None; got {type(value).__name__}"
    )


def check_box(name: str, box: Any, width: int, height: int) -> tuple[int, int, int, int]:
    """A box ``(x0, y0, width, height)`` of whole pixels inside a ``width × height`` image."""
    try:
        values = tuple(box)
    except TypeError as error:
        raise InvalidTypeError(
            f"{name} must be (x0, y0, width, height) in pixels; got {box!r}"
        ) from error
    if len(values) != 4 or not all(
        not isinstance(v, bool) and isinstance(v, numbers.Real) and float(v).is_integer()
        for v in values
    ):
        raise InvalidInputError(
            f"{name} must be four whole numbers (x0, y0, width, height); got {box!r}"
        )
    x0, y0, w, h = (int(v) for v in values)
    if w <= 0 or h <= 0 or x0 < 0 or y0 < 0 or x0 + w > width or y0 + h > height:
        raise InvalidInputError(
            f"{name} (x0, y0, width, height) must lie inside the {width}×{height} image with "
            f"a positive size; got {(x0, y0, w, h)}"
        )
    return x0, y0, w, h


def check_image(name: str, image: object) -> NDArray[Any]:
    """An ndarray ``(H, W)`` or ``(H, W, C)`` (``H, W, C > 0``) of an image pixel type."""
    if not isinstance(image, np.ndarray):
        raise InvalidTypeError(f"{name} must be a numpy array; got {type(image).__name__}")
    if image.ndim not in (2, 3) or image.shape[0] == 0 or image.shape[1] == 0:
        hint = " — is this a batch? Transform each image" if image.ndim == 4 else ""
        raise InvalidInputError(
            f"{name} must have shape (H, W) or (H, W, C) with H, W > 0; got {image.shape}{hint}"
        )
    if image.ndim == 3 and image.shape[2] == 0:
        raise InvalidInputError(f"{name} must have at least one channel; got {image.shape}")
    if image.dtype not in IMAGE_DTYPES:
        hint = " — use .astype(np.uint8) for masks" if image.dtype == np.bool_ else ""
        raise InvalidTypeError(
            f"{name} dtype must be uint8, uint16, float32 or float64; got {image.dtype}{hint}"
        )
    return image
