"""The conventions of pfields, as code.

One set of conventions holds everywhere in the library (and each row below has a test
that pins it, see ``tests/test_conventions.py``):

==========================  ==============================================================
pixel coordinates           ``(x, y)``, x right, y down. Pixel (row ``i``, column ``j``) has
                            its centre at ``(j + 0.5, i + 0.5)``; the image is
                            ``[0, W] × [0, H]``; a centred principal point is ``(W/2, H/2)``.
                            OpenCV's integer centres differ by 0.5 (``OPENCV_OFFSET``).
camera frame                x right, y down, z forward (the optical axis).
angles                      radians everywhere; degrees only in names ending in ``_deg``.
world up (camera frame)     ``a(roll, pitch) = (−sin r·cos p, −cos r·cos p, sin p)``.
pitch                       ``> 0`` looks up; the latitude at the principal point is the pitch.
roll                        ``> 0`` tilts the up vectors to the image left: at the principal
                            point ``up = (−sin r, −cos r)``.
yaw                         panoramas only: the longitude of the optical axis, ``> 0`` turns
                            right (toward world +x).
up vector                   unit 2-vector in pixel axes; an upright camera gives ``(0, −1)``.
latitude                    angle between the viewing ray and the horizontal plane, in
                            ``[−π/2, π/2]``, positive above the horizon.
vfov                        pinhole: ``2·atan(H / (2 fy))`` (centred principal point).
general vfov (FoV*)         any camera: the angle between the rays through ``(W/2, 0)`` and
                            ``(W/2, H)``.
relative units (interop)    ``rel_focal = f / H``; ``rel_cx = cx / W − 0.5``,
                            ``rel_cy = cy / H − 0.5``.
==========================  ==============================================================
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._checks import check_image_size, float_dtype, points

__all__ = [
    "CONVENTIONS_ID",
    "OPENCV_OFFSET",
    "ZENITH_TOLERANCE",
    "opencv_from_pixels",
    "pixel_centers",
    "pixels_from_opencv",
]

#: Identifier written into field files; a file with another id is refused on load.
CONVENTIONS_ID = (
    "pfields-1: x right, y down, centres +0.5, radians, up (-sin r cos p, -cos r cos p, sin p)"
)

#: pfields coordinate minus OpenCV coordinate of the same point (pixel centres).
OPENCV_OFFSET = 0.5

#: A pixel's up vector is undefined (the pixel is invalid) when the sine of its ray's angle
#: to the zenith or nadir is at most this.
ZENITH_TOLERANCE = 1e-9


def pixel_centers(width: int, height: int, dtype: type = np.float64) -> NDArray[np.floating[Any]]:
    """Pixel centres of a ``width × height`` image.

    Returns
    -------
    xy : ndarray, shape (height, width, 2)
        ``xy[i, j] = (j + 0.5, i + 0.5)``.
    """
    w, h = check_image_size(width, height)
    xy: NDArray[np.floating[Any]] = np.empty((h, w, 2), dtype=float_dtype(dtype))
    xy[..., 0] = np.arange(w) + 0.5
    xy[..., 1] = (np.arange(h) + 0.5)[:, None]
    return xy


def opencv_from_pixels(xy: ArrayLike) -> NDArray[np.floating[Any]]:
    """Convert pfields pixel coordinates ``(..., 2)`` to OpenCV's (integer centres)."""
    return points("xy", xy, 2) - OPENCV_OFFSET


def pixels_from_opencv(xy: ArrayLike) -> NDArray[np.floating[Any]]:
    """Convert OpenCV pixel coordinates ``(..., 2)`` (integer centres) to pfields'."""
    return points("xy", xy, 2) + OPENCV_OFFSET
