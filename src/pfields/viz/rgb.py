"""RGB ``uint8`` pictures: the conversion every drawing starts from, and the shared checks."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import as_list, whole_number
from ..errors import InvalidInputError, InvalidTypeError
from ..limits import MAX_SIZE

__all__ = ["to_rgb8"]

RGB8 = NDArray[np.uint8]
Color = tuple[int, int, int]


def to_rgb8(image: ArrayLike) -> RGB8:
    """Convert an image to RGB ``uint8`` (a new array).

    Parameters
    ----------
    image : array_like, shape (H, W), (H, W, 1), (H, W, 3) or (H, W, 4)
        ``uint8``, ``uint16`` (scaled by 255/65535) or float in ``[0, 1]`` (clipped;
        NaN becomes 0). Grey is repeated into three channels; an alpha channel is
        dropped. Colour channels are taken in RGB order.

    Returns
    -------
    rgb : ndarray of uint8, shape (H, W, 3)
    """
    if isinstance(image, np.ma.MaskedArray):  # np.asarray would drop the mask
        raise InvalidTypeError(
            "image must be a plain array, not a numpy masked array: pass image.filled(value)"
        )
    arr = np.asarray(image)
    if arr.ndim == 3 and arr.shape[2] in (1, 3, 4):
        arr = arr[..., :3] if arr.shape[2] != 1 else arr[..., 0]
    elif arr.ndim != 2:
        hint = " — pass a field to draw_field, not its up array" if arr.shape[-1:] == (2,) else ""
        raise InvalidInputError(
            "image must have shape (H, W), (H, W, 1), (H, W, 3) or (H, W, 4); "
            f"got {arr.shape}{hint}"
        )
    if arr.dtype == np.uint8:
        out = arr
    elif arr.dtype == np.uint16:
        out = ((arr.astype(np.uint32) * 255 + 32767) // 65535).astype(np.uint8)
    elif arr.dtype.kind == "f":
        f = np.nan_to_num(arr.astype(np.float64), nan=0.0, posinf=1.0, neginf=0.0)
        out = np.floor(np.clip(f, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
    else:
        raise InvalidTypeError(f"image must be uint8, uint16 or float in [0, 1]; got {arr.dtype}")
    if out.ndim == 2:
        out = np.repeat(out[..., None], 3, axis=2)
    result: RGB8 = np.array(out, dtype=np.uint8, order="C", copy=True)
    return result


def _check_color(name: str, color: Any) -> Color:
    items = as_list(name, color)
    whole = [whole_number(v) for v in items]
    if any(v is None for v in whole):
        raise InvalidInputError(f"{name} must be three integers in [0, 255]; got {color!r}")
    values = tuple(int(v) for v in whole)  # type: ignore[arg-type]
    if len(values) != 3 or not all(0 <= v <= 255 for v in values):
        raise InvalidInputError(f"{name} must be three integers in [0, 255]; got {color!r}")
    return values[0], values[1], values[2]


def check_canvas(what: str, width: int, height: int, advice: str) -> None:
    """Refuse a picture ``width × height`` with a side above ``MAX_SIZE`` before allocating it.

    Every picture `pfields.viz` composes (sheets, legends, a picture beside its legend)
    checks its size here first, so no argument (a gap, a font scale, a title) can ask for
    more than a 32766-pixel side.
    """
    if max(width, height) > MAX_SIZE:
        raise InvalidInputError(
            f"{what} would be {width}×{height} pixels, above {MAX_SIZE} a side "
            f"(pfields.limits.MAX_SIZE); {advice}"
        )


def ascii_text(text: str) -> str:
    """A label for OpenCV's ASCII fonts: ``°`` → `` deg``, ``×`` → ``x``, others → ``?``."""
    text = text.replace("°", " deg").replace("×", "x").replace("−", "-")
    return "".join(ch if 32 <= ord(ch) < 127 else "?" for ch in text)
