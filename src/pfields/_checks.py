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
import os
import warnings
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, DTypeLike, NDArray

from .errors import InvalidInputError, InvalidTypeError
from .limits import COORDINATE_LIMIT, HOMOGRAPHY_CONDITION_LIMIT, MAX_PIXELS, MAX_SIZE

__all__ = [
    "IMAGE_DTYPES",
    "as_float_array",
    "as_list",
    "check_angle",
    "check_box",
    "check_count",
    "check_finite",
    "check_homography",
    "check_image",
    "check_image_size",
    "check_mask",
    "check_pair",
    "check_path",
    "check_positive",
    "check_rng",
    "check_size",
    "check_unit_interval",
    "float_dtype",
    "inside_coordinate_limit",
    "is_choice",
    "points",
    "whole_number",
]

#: Pixel types of the images pfields reads, transforms and renders.
IMAGE_DTYPES = (np.dtype(np.uint8), np.dtype(np.uint16), np.dtype(np.float32), np.dtype(np.float64))


def _is_real_scalar(value: object) -> bool:
    if isinstance(value, bool | np.bool_):
        return False
    if isinstance(value, numbers.Real | np.integer | np.floating):
        return True
    return isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf"


def _describe(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 60 else f"{text[:57]}..."


def check_finite(name: str, value: Any) -> float:
    """Return ``value`` as a finite Python float, or raise naming ``name``.

    Accepts Python and NumPy real numbers (and 0-d real arrays); refuses bools, strings,
    complex numbers and arrays of other shapes.
    """
    if type(value) is float and math.isfinite(value):  # the common case, without the ABCs
        return value
    if not _is_real_scalar(value):
        raise InvalidTypeError(f"{name} must be a real number; got {type(value).__name__}")
    try:
        out = float(value)
    except OverflowError:
        out = math.inf if value > 0 else -math.inf
    if not math.isfinite(out):
        raise InvalidInputError(f"{name} must be finite; got {_describe(value)}")
    return out


def check_positive(name: str, value: Any) -> float:
    """Return ``value`` as a finite float > 0."""
    out = check_finite(name, value)
    if out <= 0:
        raise InvalidInputError(f"{name} must be > 0; got {out:g}")
    return out


def whole_number(value: Any) -> int | None:
    """``value`` as an int if it is an integer or a whole-valued real number (not a bool)."""
    if isinstance(value, bool | np.bool_):
        return None
    if isinstance(value, numbers.Integral | np.integer):
        return int(value)
    if isinstance(value, numbers.Real | np.floating):
        try:
            f = float(value)
        except OverflowError:
            return None
        if math.isfinite(f) and f.is_integer():
            return int(f)
    return None


def check_size(name: str, value: Any, maximum: int = MAX_SIZE) -> int:
    """Return ``value`` as an int in ``[1, maximum]`` (an image width or height in pixels).

    Integers and whole-valued floats are accepted; ``True`` is not a size.
    """
    out = whole_number(value)
    if out is None or not 1 <= out <= maximum:
        raise InvalidInputError(
            f"{name} must be a whole number of pixels in [1, {maximum}]; got {_describe(value)}"
        )
    return out


def check_bool(name: str, value: Any) -> bool:
    """Return ``value`` as a bool: ``True`` or ``False`` (or NumPy's), nothing else."""
    if not isinstance(value, bool | np.bool_):
        raise InvalidTypeError(f"{name} must be True or False; got {_describe(value)}")
    return bool(value)


def check_count(name: str, value: Any, low: int, high: int) -> int:
    """Return ``value`` as an int in ``[low, high]`` (a number of items, workers, …).

    Integers and whole-valued floats are accepted; bools are not.
    """
    out = whole_number(value)
    if out is None or not low <= out <= high:
        raise InvalidInputError(
            f"{name} must be a whole number in [{low}, {high}]; got {_describe(value)}"
        )
    return out


def check_image_size(
    width: Any, height: Any, names: tuple[str, str] = ("width", "height")
) -> tuple[int, int]:
    """``(width, height)``, each in ``[1, MAX_SIZE]``, with ``width · height ≤ MAX_PIXELS``."""
    w = check_size(names[0], width)
    h = check_size(names[1], height)
    if w * h > MAX_PIXELS:
        raise InvalidInputError(
            f"{names[0]} × {names[1]} = {w} × {h} = {w * h} pixels exceeds the limit of "
            f"{MAX_PIXELS} pixels (pfields.limits.MAX_PIXELS)"
        )
    return w, h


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
    except Exception as error:  # numpy raises TypeError, ValueError, ...
        raise InvalidTypeError(
            f"{name} must be float32 or float64; got {_describe(dtype)}"
        ) from error
    if out not in (np.dtype(np.float32), np.dtype(np.float64)):
        raise InvalidInputError(f"{name} must be float32 or float64; got {out}")
    return out  # type: ignore[return-value]


def as_float_array(name: str, value: ArrayLike) -> NDArray[np.floating[Any]]:
    """Return ``value`` as a float array without copying float32/float64 input.

    float16 becomes float64 (so do integers and bools); complex, string, object and
    ragged input is refused, and so are NumPy masked arrays (NumPy's arithmetic would
    carry the mask through the kernels and give another answer than the data's: the
    caller says what a masked value means, with ``.filled(np.nan)`` for "undefined").
    Other ndarray subclasses are read as plain arrays of their data. The caller's array is
    never written to: copy before writing.
    """
    if isinstance(value, np.ma.MaskedArray):
        raise InvalidTypeError(
            f"{name} must be a plain array, not a numpy masked array: pass "
            f"{name}.filled(np.nan) (masked values undefined) or {name}.data"
        )
    if isinstance(value, np.ndarray):
        arr = np.asarray(value)
    else:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                arr = np.asarray(value)
        except Exception as error:  # ragged lists, objects numpy cannot convert
            raise InvalidTypeError(
                f"{name} must be an array of real numbers; got {type(value).__name__}"
            ) from error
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


def inside_coordinate_limit(xy: NDArray[np.floating[Any]]) -> NDArray[np.bool_]:
    """Where both coordinates of ``xy (..., 2)`` lie within ``±COORDINATE_LIMIT`` (NaN: not)."""
    with np.errstate(invalid="ignore"):
        inside: NDArray[np.bool_] = np.abs(xy[..., 0]) <= COORDINATE_LIMIT
        inside &= np.abs(xy[..., 1]) <= COORDINATE_LIMIT
    return inside


def check_homography(
    name: str,
    value: ArrayLike,
    output_size: tuple[int, int],
    input_size: tuple[int, int] | None = None,
) -> NDArray[np.float64]:
    """A finite, well-conditioned 3×3 homography, normalised in scale and sign (a new array).

    Parameters
    ----------
    name : str
        The argument's name, for messages.
    value : array_like, shape (3, 3)
        Maps input pixel coordinates to output pixel coordinates (homogeneous).
    output_size, input_size : (int, int)
        ``(width, height)`` of the output and input images (default: the output's).

    Returns
    -------
    ndarray, shape (3, 3)
        The same map, scaled so that ``|H[2, 2]| = 1`` (or, when ``H[2, 2]`` is below
        ``1e-8`` of the largest entry, so that the largest entry is ``±1``) and signed so
        that the output image's centre comes from a point in front of the map (its
        preimage has a positive homogeneous coordinate): ``H`` and ``c·H`` give the same
        matrix for every ``c ≠ 0`` (to rounding; exactly when ``c`` is a power of two).

    Raises
    ------
    InvalidInputError
        For a matrix that is not 3×3 and finite, or whose condition number in image units
        (pixel coordinates divided by the image's longer side) exceeds
        ``HOMOGRAPHY_CONDITION_LIMIT`` (1e8), singular ones included.
    """
    h = np.array(as_float_array(name, value), dtype=np.float64)
    if h.shape != (3, 3):
        raise InvalidInputError(f"{name} must have shape (3, 3); got {h.shape}")
    if not np.isfinite(h).all():
        raise InvalidInputError(f"{name} must be finite; got {h.tolist()}")
    largest = float(np.abs(h).max())
    if largest == 0:
        raise InvalidInputError(f"{name} must be invertible; got the zero matrix")
    if not 2.0**-500 <= largest <= 2.0**500:
        h = np.ldexp(h, -math.frexp(largest)[1])  # exact (a power of two) into a safe range
    corner = abs(float(h[2, 2]))
    h /= corner if corner >= 1e-8 * float(np.abs(h).max()) else float(np.abs(h).max())
    w_out, h_out = output_size
    w_in, h_in = input_size if input_size is not None else output_size
    scale_in, scale_out = float(max(w_in, h_in)), float(max(w_out, h_out))
    unit = h * np.array([[scale_in / scale_out] * 2 + [1 / scale_out]] * 2 + [[scale_in] * 2 + [1]])
    singular = np.linalg.svd(unit, compute_uv=False)
    if not (singular[-1] > 0 and singular[0] <= HOMOGRAPHY_CONDITION_LIMIT * singular[-1]):
        smallest = float(singular[-1])  # Python floats: a huge ratio is inf, not a warning
        condition = float(singular[0]) / smallest if smallest > 0 else math.inf
        raise InvalidInputError(
            f"{name} must be an invertible, well-conditioned homography: its condition "
            f"number in image units is {condition:.3g}, above the limit of "
            f"{HOMOGRAPHY_CONDITION_LIMIT:g} (pfields.limits.HOMOGRAPHY_CONDITION_LIMIT)"
        )
    inverse = np.linalg.inv(h)
    for x, y in ((w_out / 2, h_out / 2), (0, 0), (w_out, 0), (0, h_out), (w_out, h_out)):
        w = float(inverse[2, 0] * x + inverse[2, 1] * y + inverse[2, 2])
        if w != 0:
            if w < 0:
                h = -h
            break
    return h


def check_unit_interval(name: str, value: Any) -> float:
    """Return ``value`` as a float in ``[0, 1]`` (a weight, a probability, a fraction)."""
    out = check_finite(name, value)
    if not 0.0 <= out <= 1.0:
        raise InvalidInputError(f"{name} must lie in [0, 1]; got {out:g}")
    return out


def check_mask(name: str, value: ArrayLike, shape: tuple[int, ...]) -> NDArray[np.bool_]:
    """Return ``value`` as a bool array of ``shape`` (True = use the pixel)."""
    try:
        m = np.asarray(value)
    except Exception as error:
        raise InvalidTypeError(
            f"{name} must be a bool array (True = use the pixel); got {type(value).__name__}"
        ) from error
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
    if value is None or (
        not isinstance(value, bool | np.bool_) and isinstance(value, numbers.Integral | np.integer)
    ):
        if value is not None and int(value) < 0:
            raise InvalidInputError(f"{name} seed must be ≥ 0; got {value}")
        return np.random.default_rng(None if value is None else int(value))
    raise InvalidTypeError(
        f"{name} must be a numpy.random.Generator, an int seed or None; got {type(value).__name__}"
    )


def is_choice(value: object, choices: Any) -> bool:
    """Whether ``value`` is one of the ``choices`` strings (False for non-strings, arrays)."""
    return isinstance(value, str) and value in choices


def as_list(name: str, value: object) -> list[Any]:
    """``value`` as a list: a sequence or iterable of items (not a str, bytes or 0-d array)."""
    if isinstance(value, str | bytes) or (isinstance(value, np.ndarray) and value.ndim == 0):
        raise InvalidTypeError(f"{name} must be a sequence; got {type(value).__name__}")
    try:
        out: list[Any] = list(value)  # type: ignore[call-overload]
    except TypeError as error:
        raise InvalidTypeError(f"{name} must be a sequence; got {type(value).__name__}") from error
    return out


def check_pair(name: str, value: object) -> tuple[Any, Any]:
    """``value`` as a 2-tuple (a tuple, list or 1-D array of two items), items unchecked."""
    if isinstance(value, np.ndarray) and value.ndim == 1:
        value = tuple(value.tolist())
    if not isinstance(value, tuple | list) or len(value) != 2:
        raise InvalidInputError(f"{name} must be a pair of two numbers; got {_describe(value)}")
    return value[0], value[1]


def check_box(name: str, box: Any, width: int, height: int) -> tuple[int, int, int, int]:
    """A box ``(x0, y0, width, height)`` of whole pixels inside a ``width × height`` image."""
    if isinstance(box, np.ndarray) and box.ndim == 1:
        box = box.tolist()
    if not isinstance(box, tuple | list):
        raise InvalidTypeError(f"{name} must be (x0, y0, width, height) in pixels; got {box!r}")
    values = [whole_number(v) for v in box]
    if len(values) != 4 or any(v is None for v in values):
        raise InvalidInputError(
            f"{name} must be four whole numbers (x0, y0, width, height); got {_describe(box)}"
        )
    x0, y0, w, h = (int(v) for v in values)  # type: ignore[arg-type]
    if w <= 0 or h <= 0 or x0 < 0 or y0 < 0 or x0 + w > width or y0 + h > height:
        raise InvalidInputError(
            f"{name} (x0, y0, width, height) must lie inside the {width}×{height} image with "
            f"a positive size; got {(x0, y0, w, h)}"
        )
    return x0, y0, w, h


def check_image(name: str, image: object) -> NDArray[Any]:
    """An image: an ndarray ``(H, W)`` or ``(H, W, C)`` of an image pixel type.

    ``0 < H, W ≤ MAX_SIZE`` and ``C > 0``.
    """
    if not isinstance(image, np.ndarray):
        raise InvalidTypeError(f"{name} must be a numpy array; got {type(image).__name__}")
    if isinstance(image, np.ma.MaskedArray):  # OpenCV would read the data, ignoring the mask
        raise InvalidTypeError(
            f"{name} must be a plain array, not a numpy masked array: pass "
            f"{name}.filled(value) or {name}.data"
        )
    if image.ndim not in (2, 3) or image.shape[0] == 0 or image.shape[1] == 0:
        hint = " — is this a batch? Transform each image" if image.ndim == 4 else ""
        raise InvalidInputError(
            f"{name} must have shape (H, W) or (H, W, C) with H, W > 0; got {image.shape}{hint}"
        )
    if image.ndim == 3 and image.shape[2] == 0:
        raise InvalidInputError(f"{name} must have at least one channel; got {image.shape}")
    if max(image.shape[:2]) > MAX_SIZE:
        raise InvalidInputError(
            f"{name} must be at most {MAX_SIZE} pixels on a side (pfields.limits.MAX_SIZE); "
            f"got {image.shape[1]}×{image.shape[0]}"
        )
    if image.dtype not in IMAGE_DTYPES:
        hint = " — use .astype(np.uint8) for masks" if image.dtype == np.bool_ else ""
        raise InvalidTypeError(
            f"{name} dtype must be uint8, uint16, float32 or float64; got {image.dtype}{hint}"
        )
    return image


def check_path(name: str, value: object) -> Path:
    """``value`` as a ``Path``: a non-empty ``str`` or ``os.PathLike`` without NUL bytes."""
    if isinstance(value, str):
        text = value
    elif isinstance(value, os.PathLike):
        raw = os.fspath(value)
        if not isinstance(raw, str):
            raise InvalidTypeError(f"{name} must be a str path; got a {type(raw).__name__} path")
        text = raw
    else:
        raise InvalidTypeError(
            f"{name} must be a path (str or os.PathLike); got {type(value).__name__}"
        )
    if not text or "\x00" in text:
        raise InvalidInputError(f"{name} must be a non-empty path without NUL bytes; got {text!r}")
    return Path(text)
