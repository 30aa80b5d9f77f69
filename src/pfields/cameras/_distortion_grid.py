"""Whole-image work of the distortion models' NumPy path: the undistortion maps.

A grid shortcut of a [`DistortionLens`][pfields.cameras._distortion_lens.DistortionLens]
(issue 24; the field's is ``_distortion_field``):

- [`pinhole_pixels`][pfields.cameras._distortion_grid.pinhole_pixels]: the undistortion
  maps to a pinhole of the lens' orientation are a projection of the pinhole's rays (no
  inversion): OpenCV's own table where the model has one and OpenCV is installed, else the
  NumPy projection of the pinhole's plane in float32; with pfields' validity.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._opencv import opencv
from ..conventions import OPENCV_OFFSET
from ..errors import MissingDependencyError
from ._base import Array, BoolArray, FloatArray
from ._grid import row_blocks
from ._math import ratio
from .pinhole import Pinhole

__all__ = ["opencv_matrices", "pinhole_pixels", "written"]


def pinhole_pixels(
    lens: Any, target: Any, i0: int, i1: int, px: FloatArray, py: FloatArray
) -> BoolArray | None:
    """The undistortion maps' block: a projection of the pinhole's rays (no inversion).

    The ray ``(xn, yn, 1)`` of a pinhole pixel has the undistorted point ``(xn, yn)``
    (perspective plane) or ``atan(r)/r · (xn, yn)`` (equidistant, ``r = |(xn, yn)|``),
    which the distortion moves: OpenCV's own table where the model has one and OpenCV is
    installed (``lens._opencv_table``, float64 inside), else ``_plane_pixels`` (NumPy,
    float32). Valid (``_project_c``'s rule) inside the fold's disc — ``r`` against a
    precomputed radius (``fold_radius``, or ``tan`` of it on the equidistant plane), per
    pixel only in the rows that reach it — and inside the image. None for other targets,
    non-plain cameras and a radial-only rational factor (its projection's bound lives in
    ``_project_c``).
    """
    terms = lens._terms
    if not (
        isinstance(target, Pinhole)
        and (target.roll, target.pitch) == (lens.roll, lens.pitch)
        and lens._plain
        and target._plain
    ) or (terms.radial_only and terms.denominator):
        return None
    xn = ((np.arange(target.width) + 0.5) - target.cx) / target.fx
    yn = ((np.arange(i0, i1) + 0.5) - target.cy) / target.fy
    cv2 = _cv2()
    if cv2 is None or not lens._opencv_table(cv2, target, i0, i1, px, py):
        for j0, j1 in row_blocks(i1 - i0, target.width):
            _plane_pixels(lens, xn, yn[j0:j1], px[j0:j1], py[j0:j1])
    rc = lens.fold_radius
    limit = rc  # the disc of the pinhole's plane whose rays lie inside the fold
    if lens.equidistant:
        limit = math.tan(rc) if rc < 0.5 * math.pi else math.inf
    x2, y2 = xn * xn, yn * yn
    valid = np.ones(px.shape, dtype=bool)
    reach = np.flatnonzero(y2 + max(x2[0], x2[-1]) >= limit * limit)  # rows at the rim
    if reach.size:
        valid[reach] = np.add.outer(y2[reach], x2) < limit * limit
    w, h = lens.width, lens.height
    # one test of the extent (a NaN fails it), per pixel only when needed
    if not (px.min() >= 0.0 and px.max() <= w and py.min() >= 0.0 and py.max() <= h):
        with np.errstate(invalid="ignore"):
            valid &= (px >= 0.0) & (px <= w) & (py >= 0.0) & (py <= h)
    return valid


def _plane_pixels(lens: Any, xn: Array, yn: Array, px: FloatArray, py: FloatArray) -> None:
    """``(fx, fy)·D(m) + (cx, cy)`` of the plane points of the grid ``xn × yn``, in float32.

    Into ``px, py`` of shape ``(len(yn), len(xn))``: ``Distortion.distort`` on the column
    and row vectors (the terms broadcast; errors ≈ 1e-7 of the pixel radius).
    """
    x: Any = xn.astype(np.float32)[None, :]
    y: Any = yn.astype(np.float32)[:, None]
    with np.errstate(all="ignore"):
        if lens.equidistant:
            r = np.hypot(x, y)
            k = ratio(np.arctan(r), r, 1.0)
            x, y = k * x, k * y
        xd, yd, *_ = lens._terms.distort(x, y, jacobian=False)
        np.multiply(xd, np.float32(lens.fx), out=px)
        px += np.float32(lens.cx)
        np.multiply(yd, np.float32(lens.fy), out=py)
        py += np.float32(lens.cy)


def opencv_matrices(
    lens: Any, pinhole: Any, i0: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """OpenCV's camera matrix of the lens and the new one of ``pinhole``'s rows ``i0:``.

    The lens' principal point in pfields pixels (OpenCV's table then holds pfields'
    pixels), the pinhole's in OpenCV's (pixel centres at integers) and shifted by ``i0``
    rows: the table's row 0 is the pinhole's row ``i0``.
    """
    source = np.array([[lens.fx, 0.0, lens.cx], [0.0, lens.fy, lens.cy], [0.0, 0.0, 1.0]])
    target = np.array(
        [
            [pinhole.fx, 0.0, pinhole.cx - OPENCV_OFFSET],
            [0.0, pinhole.fy, pinhole.cy - OPENCV_OFFSET - i0],
            [0.0, 0.0, 1.0],
        ]
    )
    return source, target


@functools.cache
def _cv2() -> Any:
    """OpenCV's module, or None when no OpenCV wheel is installed (looked up once)."""
    try:
        return opencv()
    except MissingDependencyError:
        return None


def written(out: Any, px: FloatArray, py: FloatArray) -> bool:
    """True, once OpenCV's tables ``out`` are in ``px, py`` (copied if it wrote elsewhere)."""
    map1, map2 = out
    for table, into in ((map1, px), (map2, py)):
        if not np.shares_memory(table, into):
            into[...] = table
    return True
