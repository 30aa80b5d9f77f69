"""Checks and OpenCV remap helpers of the panorama views (split out of ``views.py``).

The shape, dtype, interpolation and fill checks that name the argument, the valid range
and what came; the pole strips that let samples near the zenith and nadir interpolate
across the pole; and ``cv2.remap`` for any channel count.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._checks import IMAGE_DTYPES, check_finite, check_size
from .._opencv import opencv
from ..errors import InvalidInputError, InvalidTypeError

#: Rows reflected across each pole for samples near it; two rows cover the four taps of
#: cubic interpolation.
POLE_PAD = 2
#: Rows of the panorama itself in each pole strip (the taps of samples within them).
STRIP_ROWS = 4
#: Samples per row of the pole-strip remap (OpenCV limits image sides to 2¹⁵ − 1).
STRIP_WIDTH = 4096
#: OpenCV's remap addresses the source with 16-bit integers.
MAX_SIDE = 32767 - 2 * POLE_PAD
#: The pole strips need four rows of panorama.
MIN_HEIGHT = STRIP_ROWS
INTERPOLATIONS = ("nearest", "linear", "cubic")
#: How error messages name the array whose shape to pass.
_SHORT = {"panorama": "pano"}


def caller_level() -> int:
    """The ``stacklevel`` naming the first frame outside pfields (the user's call)."""
    frame, level = sys._getframe(1), 1
    while frame is not None and frame.f_globals.get("__name__", "").startswith("pfields."):
        frame, level = frame.f_back, level + 1  # type: ignore[assignment]
    return level


def readonly(a: NDArray[Any]) -> NDArray[Any]:
    a.setflags(write=False)
    return a


def check_shape(
    shape: Sequence[int], name: str = "panorama", min_height: int = MIN_HEIGHT
) -> tuple[int, int]:
    try:
        values = tuple(shape)
    except TypeError as error:
        raise InvalidTypeError(
            f"{name}_shape must be (H, W); got {type(shape).__name__}"
        ) from error
    if len(values) != 2:
        raise InvalidInputError(
            f"{name}_shape must be (H, W) — pass {_SHORT.get(name, name)}.shape[:2]; got {values!r}"
        )
    h = check_size(f"{name} height", values[0])
    w = check_size(f"{name} width", values[1])
    min_width = min(2, min_height)
    if w < min_width or h < min_height or max(h, w) > MAX_SIDE:
        raise InvalidInputError(
            f"{name} height must lie in [{min_height}, {MAX_SIDE}] and width in "
            f"[{min_width}, {MAX_SIDE}] pixels (OpenCV remap); got (H, W) = {(h, w)}"
        )
    return h, w


def check_panorama(
    panorama: object, name: str = "panorama", min_height: int = MIN_HEIGHT
) -> NDArray[Any]:
    if not isinstance(panorama, np.ndarray) or isinstance(panorama, np.ma.MaskedArray):
        kind = "a numpy masked array" if isinstance(panorama, np.ndarray) else None
        raise InvalidTypeError(
            f"{name} must be a numpy array (H, W[, C]), not a masked one: pass "
            f"{name}.filled(value); got {kind or type(panorama).__name__}"
        )
    if panorama.dtype not in IMAGE_DTYPES:
        raise InvalidTypeError(
            f"{name} must be uint8, uint16, float32 or float64; got {panorama.dtype}"
        )
    if panorama.ndim not in (2, 3) or (panorama.ndim == 3 and panorama.shape[2] == 0):
        raise InvalidInputError(f"{name} must have shape (H, W) or (H, W, C); got {panorama.shape}")
    check_shape(panorama.shape[:2], name, min_height)
    return panorama


def interpolation_flag(interpolation: object) -> int:
    cv2 = opencv()
    flags = {"nearest": cv2.INTER_NEAREST, "linear": cv2.INTER_LINEAR, "cubic": cv2.INTER_CUBIC}
    if not isinstance(interpolation, str) or interpolation not in flags:
        raise InvalidInputError(
            f"interpolation must be one of {INTERPOLATIONS}; got {interpolation!r}"
        )
    return int(flags[str(interpolation)])


def check_fill(fill: object, dtype: np.dtype[Any]) -> float:
    if fill is None:
        return math.nan if dtype.kind == "f" else 0.0
    if dtype.kind == "f" and isinstance(fill, float | np.floating) and math.isnan(fill):
        return math.nan
    value = check_finite("fill", fill)
    if dtype.kind == "u":
        top = np.iinfo(dtype).max
        if not (0 <= value <= top and value.is_integer()):
            raise InvalidInputError(
                f"fill must be a whole number in [0, {top}] for a {dtype} panorama; got {value:g}"
            )
    elif not abs(value) <= float(np.finfo(dtype).max):
        # float32 rounds values above its range to inf (fill=1e300 wrote inf pixels).
        raise InvalidInputError(
            f"fill must be representable in the image's {dtype}: finite and at most "
            f"{float(np.finfo(dtype).max):.8g} in magnitude (or NaN); got {value:g}"
        )
    return value


def pole_strips(pano: NDArray[Any]) -> NDArray[Any]:
    """The rows around both poles, ``(2·(POLE_PAD + STRIP_ROWS), W[, C])``.

    Top strip: rows −2, −1 (rows 1, 0 reflected across the zenith, i.e. shifted by half a
    turn of longitude), then rows 0 … 3. Bottom strip: rows H−4 … H−1, then H, H+1 (rows
    H−1, H−2 reflected across the nadir). A sample at OpenCV row ``y`` near the zenith is at
    strip row ``y + 2``; near the nadir at ``y − (H − 4) + 6``.
    """
    shift = pano.shape[1] // 2
    top = np.roll(pano[POLE_PAD - 1 :: -1], shift, axis=1)
    bottom = np.roll(pano[: -POLE_PAD - 1 : -1], shift, axis=1)
    return np.ascontiguousarray(
        np.concatenate([top, pano[:STRIP_ROWS], pano[-STRIP_ROWS:], bottom], axis=0)
    )


def strip_layout(
    x: NDArray[np.float32], y: NDArray[np.float32]
) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Lay out a list of sample positions as remap tables of ``STRIP_WIDTH`` columns."""
    rows = -(-x.size // STRIP_WIDTH)
    out_x = np.zeros(rows * STRIP_WIDTH, dtype=np.float32)
    out_y = np.full(rows * STRIP_WIDTH, float(POLE_PAD), dtype=np.float32)
    out_x[: x.size] = x
    out_y[: y.size] = y
    return out_x.reshape(rows, STRIP_WIDTH), out_y.reshape(rows, STRIP_WIDTH)


def remap_channels(
    src: NDArray[Any], map_x: NDArray[Any], map_y: NDArray[Any], flag: int, border: int
) -> NDArray[Any]:
    """``cv2.remap`` with ``border`` (longitude wrap for panoramas), any channel count.

    Channels go in groups of at most four. ``map_x, map_y`` are float32 positions or the
    fixed-point pair (``CV_16SC2`` positions, uint16 fractions).
    """
    cv2 = opencv()
    if map_y.size == 0:
        return np.empty(map_y.shape + src.shape[2:], dtype=src.dtype)

    def one(channels: NDArray[Any]) -> NDArray[Any]:
        # Views are at most pfields.limits.MAX_SIZE a side: within what cv2.remap accepts.
        out: NDArray[Any] = cv2.remap(channels, map_x, map_y, flag, borderMode=border)
        return out if out.ndim == channels.ndim else out[..., None]

    if src.ndim == 2 or src.shape[2] <= 4:
        return one(src)
    parts = [one(np.ascontiguousarray(src[..., k : k + 4])) for k in range(0, src.shape[2], 4)]
    return np.concatenate(parts, axis=2)
