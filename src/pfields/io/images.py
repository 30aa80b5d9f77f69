"""Image files: read and write RGB(A) or grey images with their bit depth kept."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._opencv import opencv
from ..errors import FileFormatError, InvalidInputError, InvalidTypeError

__all__ = ["read_image", "write_image"]

PathLike = str | os.PathLike[str]


def read_image(path: PathLike) -> NDArray[Any]:
    """Read an image file as RGB (or grey, or RGBA) with its bit depth kept.

    Returns
    -------
    image : ndarray, shape (H, W) or (H, W, C)
        ``uint8`` or ``uint16``; colour channels in RGB order.
    """
    cv2 = opencv()
    p = Path(path)
    image = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise FileFormatError(f"{p}: not a readable image")
    if image.ndim == 3 and image.shape[2] == 3:
        image = cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
    elif image.ndim == 3 and image.shape[2] == 4:
        image = cv2.cvtColor(image, cv2.COLOR_BGRA2RGBA)
    return np.asarray(image)


def write_image(path: PathLike, image: NDArray[Any]) -> Path:
    """Write an RGB, RGBA or grey ``uint8``/``uint16`` image (format from the suffix)."""
    cv2 = opencv()
    arr = np.asarray(image)
    if arr.dtype not in (np.uint8, np.uint16):
        raise InvalidTypeError(f"image must be uint8 or uint16; got {arr.dtype}")
    if arr.ndim == 3 and arr.shape[2] == 3:
        arr = cv2.cvtColor(arr, cv2.COLOR_RGB2BGR)
    elif arr.ndim == 3 and arr.shape[2] == 4:
        arr = cv2.cvtColor(arr, cv2.COLOR_RGBA2BGRA)
    elif arr.ndim != 2 and not (arr.ndim == 3 and arr.shape[2] == 1):
        raise InvalidInputError(
            f"image must have shape (H, W), (H, W, 3) or (H, W, 4); got {arr.shape}"
        )
    p = Path(path)
    if not cv2.imwrite(str(p), arr):
        raise FileFormatError(f"{p}: could not write an image with this suffix")
    return p
