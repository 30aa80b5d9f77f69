"""Helpers the models' grid fast paths (``_fill_grid``) share: row blocks and pole pixels.

A grid fast path writes a whole field into preallocated outputs, one block of rows at a
time (the per-pixel temporaries stay in cache), in the outputs' dtype. It returns the
flat indices of the pixels it cannot compute to its stated accuracy, which
``perspective_field`` recomputes with the generic float64 kernel: at least the pixels
next to the image of the zenith and the nadir, where the up vector is undefined within
``ZENITH_TOLERANCE`` (only the generic kernel decides validity there, in float64).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import _blocks as blocks
from .._compiled import Kernels

__all__ = [
    "BLOCK",
    "KERNELS",
    "MAX_ASPECT",
    "NO_PIXELS",
    "pixels_around",
    "row_blocks",
    "working_dtype",
]

#: The cameras' compiled kernels (``pfields[fast]``): the pinhole and warped-pinhole field,
#: the Brown–Conrady and Kannala–Brandt undistortion maps.
KERNELS = Kernels("pfields.cameras._compiled_kernels")
#: Pixels per block of rows (bounds the temporaries and keeps them in cache).
BLOCK = 1 << 14
#: An empty index array (no pixel left to the generic kernel).
NO_PIXELS: NDArray[np.intp] = np.zeros(0, dtype=np.intp)
NO_PIXELS.setflags(write=False)


#: float32 grid paths whose up vector mixes terms with absolute errors compute in float64
#: when the pixel aspect ratio ``max(fx/fy, fy/fx)`` exceeds this (the error grows with it).
MAX_ASPECT = 4.0


def working_dtype(dtype: np.dtype[Any], fx: float, fy: float) -> np.dtype[Any]:
    """The dtype a grid path computes in: the output's, or float64 for very unequal focals."""
    if dtype == np.float32 and max(fx / fy, fy / fx) > MAX_ASPECT:
        return np.dtype(np.float64)
    return dtype


def row_blocks(height: int, width: int) -> Iterator[tuple[int, int]]:
    """``(i0, i1)`` row ranges of about ``BLOCK`` pixels covering ``height`` rows."""
    return blocks.row_blocks(height, width, BLOCK)


def pixels_around(points: list[tuple[float, float]], width: int, height: int) -> NDArray[np.intp]:
    """Flat indices of the pixels whose centres surround each image point ``(x, y)``.

    The 2 × 2 pixel centres around a point include every centre closer than one pixel
    in both axes. Points that are not finite or lie more than a pixel outside the image
    contribute nothing.
    """
    found: list[int] = []
    for x, y in points:
        if not (math.isfinite(x) and math.isfinite(y)):
            continue
        if not (-1.0 <= x <= width + 1.0 and -1.0 <= y <= height + 1.0):
            continue
        j0, i0 = math.floor(x - 0.5), math.floor(y - 0.5)
        for i in (i0, i0 + 1):
            for j in (j0, j0 + 1):
                if 0 <= i < height and 0 <= j < width:
                    found.append(i * width + j)
    return np.unique(np.array(found, dtype=np.intp)) if found else NO_PIXELS
