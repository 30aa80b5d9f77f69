"""Whole-image work of the distortion models' NumPy path: the undistortion maps.

A grid shortcut of a [`DistortionLens`][pfields.cameras._distortion_lens.DistortionLens]
(issue 24; the field's is ``_distortion_field``):

- [`pinhole_pixels`][pfields.cameras._distortion_grid.pinhole_pixels]: the undistortion
  maps to a pinhole of the lens' orientation are a projection of the pinhole's rays (no
  inversion): the compiled kernel where numba is installed and the model has one
  (Brown–Conrady, Kannala–Brandt: tables and validity in one pass), else OpenCV's own
  table where the model has one and OpenCV is installed, else the NumPy projection of the
  pinhole's plane in float32; with pfields' validity.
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
from ._grid import KERNELS, row_blocks
from ._math import ratio
from .pinhole import Pinhole

__all__ = ["opencv_matrices", "pinhole_pixels", "written"]


def pinhole_pixels(
    lens: Any, target: Any, i0: int, i1: int, px: FloatArray, py: FloatArray
) -> BoolArray | None:
    """The undistortion maps' block: a projection of the pinhole's rays (no inversion).

    Writes OpenCV's tables (pixel centres at integers: pfields' pixel − 0.5, the tables
    ``RenderMaps`` keeps) into ``px, py``. The ray ``(xn, yn, 1)`` of a pinhole pixel has
    the undistorted point ``(xn, yn)`` (perspective plane) or ``atan(r)/r · (xn, yn)``
    (equidistant, ``r = |(xn, yn)|``), which the distortion moves: the compiled kernel
    with the validity (``_compiled_tables``) where it applies, else OpenCV's own table
    where the model has one and OpenCV is installed (``lens._opencv_table``, float64
    inside), else ``_plane_pixels`` (NumPy, float32).

    Valid (``_project_c``'s rule) inside the fold's disc — ``r`` against a precomputed
    radius (``fold_radius``, or ``tan`` of it on the equidistant plane), per pixel only in
    the rows that reach it — and inside the image: decided from the block's border
    (``_inside_by_border``) when the block lies inside the disc, else by one min/max of
    each table, per pixel only when they leave the image. None for other targets,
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
    rc = lens.fold_radius
    limit = rc  # the disc of the pinhole's plane whose rays lie inside the fold
    if lens.equidistant:
        limit = math.tan(rc) if rc < 0.5 * math.pi else math.inf
    # [0, W] × [0, H] in OpenCV's pixels
    bounds = (-OPENCV_OFFSET, lens.width - OPENCV_OFFSET, lens.height - OPENCV_OFFSET)
    compiled_valid = _compiled_tables(lens, xn, yn, limit, bounds, px, py)
    if compiled_valid is not None:
        return compiled_valid
    cv2 = _cv2()
    if cv2 is None or not lens._opencv_table(cv2, target, i0, i1, px, py):
        for j0, j1 in row_blocks(i1 - i0, target.width):
            _plane_pixels(lens, xn, yn[j0:j1], px[j0:j1], py[j0:j1])
    x2, y2 = xn * xn, yn * yn
    valid = np.ones(px.shape, dtype=bool)
    reach = np.flatnonzero(y2 + max(x2[0], x2[-1]) >= limit * limit)  # rows at the rim
    if reach.size:
        valid[reach] = np.add.outer(y2[reach], x2) < limit * limit
    if reach.size == 0 and _inside_by_border(px, py, *bounds):
        return valid
    lo, w, h = bounds
    # one test of the extent (a NaN fails it), per pixel only when needed
    if not (px.min() >= lo and px.max() <= w and py.min() >= lo and py.max() <= h):
        with np.errstate(invalid="ignore"):
            valid &= (px >= lo) & (px <= w) & (py >= lo) & (py <= h)
    return valid


def _compiled_tables(
    lens: Any,
    xn: NDArray[np.float64],
    yn: NDArray[np.float64],
    limit: float,
    bounds: tuple[float, float, float],
    px: FloatArray,
    py: FloatArray,
) -> BoolArray | None:
    """The tables and their validity in one compiled pass, or None (then the NumPy route).

    The same rules as ``pinhole_pixels``' NumPy route (the fold's disc from ``yn² + xn²``,
    the float32 pixel inside the image: compared with float32 bounds that decide as the
    float64 ones do), the pixels computed in float64 and rounded once to float32:

    - ``_compiled_kernels.distortion_tables``: a distortion on the perspective plane
      acting on the undistorted point (Brown–Conrady; OpenCV's table) with at most three
      coefficients in the numerator and the denominator of its radial factor;
    - ``_compiled_kernels.equidistant_tables``: a radial-only polynomial of the angle on
      the equidistant plane (Kannala–Brandt; at most four coefficients).
    """
    terms = lens._terms
    if not KERNELS.use(px.size) or terms.after_radial:
        return None
    if lens.equidistant:
        if not terms.radial_only or terms.denominator or len(terms.numerator) > 4:
            return None
        kernel = "equidistant_tables"
        radial: tuple[float, ...] = (*terms.numerator, 0.0, 0.0, 0.0, 0.0)[:4]
    elif max(len(terms.numerator), len(terms.denominator)) > 3:
        return None
    else:
        kernel = "distortion_tables"
        radial = (
            *(*terms.numerator, 0.0, 0.0, 0.0)[:3],
            *(*terms.denominator, 0.0, 0.0, 0.0)[:3],
            terms.p1,
            terms.p2,
            *terms.s,
        )
    origin = (lens.fx, lens.fy, lens.cx - OPENCV_OFFSET, lens.cy - OPENCV_OFFSET)
    coefficients = np.array([*origin, *radial], dtype=np.float64)
    lo, w, h = bounds
    bounds32 = np.array(
        [_float32_at_least(lo), _float32_at_most(w), _float32_at_most(h)], dtype=np.float32
    )
    valid = np.empty(px.shape, dtype=bool)
    x2, y2 = xn * xn, yn * yn  # as the NumPy route rounds them
    arguments = (xn, x2, yn, y2, coefficients, limit * limit, bounds32, px, py, valid)
    if not KERNELS.run_rows(kernel, len(yn), *arguments):
        return None
    return valid


def _float32_at_least(bound: float) -> np.float32:
    """The least float32 ≥ ``bound``: ``p ≥ bound`` ⇔ ``p ≥`` it, for every float32 ``p``."""
    f: np.float32 = np.float32(bound)
    if float(f) < bound:  # float64 comparisons (a float32 with a Python float is float32)
        f = np.float32(np.nextafter(f, np.float32(np.inf)))
    return f


def _float32_at_most(bound: float) -> np.float32:
    """The greatest float32 ≤ ``bound``: ``p ≤ bound`` ⇔ ``p ≤`` it, for every float32 ``p``."""
    f: np.float32 = np.float32(bound)
    if float(f) > bound:
        f = np.float32(np.nextafter(f, np.float32(-np.inf)))
    return f


def _inside_by_border(px: FloatArray, py: FloatArray, lo: float, w: float, h: float) -> bool:
    """True when the border of the tables proves every pixel inside ``[lo, w] × [lo, h]``.

    Only for a block inside the fold's disc: there the lens maps the rectangle of the
    pinhole's pixel centres one-to-one with a positive Jacobian (the fold's definition),
    so it maps the rectangle's interior into the region the image of its boundary
    encloses, and no coordinate exceeds its extremes on the boundary. The boundary is
    sampled at the border pixels, 1 target pixel apart: between two samples it lies
    within half the pixel's step (``|F′|/2``) of one of them, and the margin is the
    largest step between neighbouring border samples, twice that (the step is ``|F′|``
    to the curvature's 10⁻³ px). False (decide per pixel) when the margin does not fit,
    or a border value is NaN.
    """
    if min(px.shape) < 2:
        return False  # every pixel is a border pixel: the per-pixel test is as cheap
    ring = np.stack([_ring(px), _ring(py)])  # a closed walk through the border pixels
    step = np.diff(ring, axis=1, append=ring[:, :1])
    margin = math.sqrt(float((step * step).sum(axis=0).max()))  # NaN fails every test
    (x0, y0), (x1, y1) = ring.min(axis=1) - margin, ring.max(axis=1) + margin
    return bool(x0 >= lo and x1 <= w and y0 >= lo and y1 <= h)


def _ring(table: FloatArray) -> FloatArray:
    """The border of ``table`` (at least 2 × 2) clockwise from its first pixel."""
    out: FloatArray = np.concatenate(
        (table[0], table[1:, -1], table[-1, -2::-1], table[-2:0:-1, 0])
    )
    return out


def _plane_pixels(lens: Any, xn: Array, yn: Array, px: FloatArray, py: FloatArray) -> None:
    """OpenCV's pixels ``(fx, fy)·D(m) + (cx, cy) − 0.5`` of the grid ``xn × yn``, float32.

    Into ``px, py`` of shape ``(len(yn), len(xn))``. A radial-only distortion is one
    factor per pixel from the radius (``_radial_factor``); otherwise
    ``Distortion.distort`` on the column and row vectors (the terms broadcast). Errors ≈
    1e-7 of the pixel radius.
    """
    x: Any = xn.astype(np.float32)[None, :]
    y: Any = yn.astype(np.float32)[:, None]
    cx, cy = np.float32(lens.cx - OPENCV_OFFSET), np.float32(lens.cy - OPENCV_OFFSET)
    fx, fy = np.float32(lens.fx), np.float32(lens.fy)
    with np.errstate(all="ignore"):
        if lens._terms.radial_only:  # D(m) = k·m, k a function of |m| alone
            k = _radial_factor(lens, x * x + y * y)
            np.multiply(k, fx * x, out=px)
            np.multiply(k, fy * y, out=py)
        else:
            if lens.equidistant:
                r = np.sqrt(x * x + y * y)
                k = ratio(np.arctan(r), r, 1.0)
                x, y = k * x, k * y
            xd, yd, *_ = lens._terms.distort(x, y, jacobian=False)
            np.multiply(xd, fx, out=px)
            np.multiply(yd, fy, out=py)
        px += cx
        py += cy


def _radial_factor(lens: Any, t: FloatArray) -> FloatArray:
    """``|D(m)| / |(xn, yn)|`` of a radial-only lens from ``t = xn² + yn²`` (in place).

    ``P(t)`` on the perspective plane; ``θ P(θ²) / r`` with ``θ = atan r`` on the
    equidistant one (``r`` kept above float32's smallest normal, where ``atan r = r``:
    the factor is ``P(0) = 1`` at the centre, no 0/0).
    """
    terms = lens._terms
    if not lens.equidistant:
        out: FloatArray = terms.radial_value(t)
        return out
    r = np.sqrt(t, out=t)
    np.maximum(r, np.finfo(r.dtype).tiny, out=r)
    theta = np.arctan(r)
    k: FloatArray = terms.radial_value(theta * theta)
    k *= theta
    k /= r
    return k


def opencv_matrices(
    lens: Any, pinhole: Any, i0: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """OpenCV's camera matrix of the lens and the new one of ``pinhole``'s rows ``i0:``.

    Both principal points in OpenCV's pixels (centres at integers), the pinhole's shifted
    by ``i0`` rows: the table's row 0 is the pinhole's row ``i0``.
    """
    c = OPENCV_OFFSET
    source = np.array([[lens.fx, 0.0, lens.cx - c], [0.0, lens.fy, lens.cy - c], [0.0, 0.0, 1.0]])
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
