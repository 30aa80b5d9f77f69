"""The numba kernels of the cameras: import only through ``_grid.KERNELS``.

Importing this module imports numba (``pip install "pfields[fast]"``). Each kernel is one
pass over the pixels of the rows ``start … stop − 1`` that computes and stores every output
once, each row from the inputs alone (``KERNELS.run_rows`` runs bands of rows on
threads); the NumPy routes they replace (``_projective.fill_projective``,
``_distortion_grid.pinhole_pixels``) are the reference, and
``tests/cameras/test_compiled.py`` holds the kernels equal to them. The
compilation options and ``atan2`` are [`_numba`][pfields._numba]'s.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .._numba import atan2_nonnegative_x, jit

__all__ = ["distortion_tables", "equidistant_tables", "projective_field"]


def _projective_row(columns: Any, rows: Any, i: int, up: Any, latitude: Any, valid: Any) -> None:
    # One row: ‖r × a‖ from the three components' column + row parts, r·a, the up vector
    # toward the vanishing point (its two parts), written once (up interleaved, flat).
    c0, c1, c2, dot, ux, ux2 = (
        columns[0],
        columns[1],
        columns[2],
        columns[3],
        columns[4],
        columns[5],
    )
    r0, r1, r2, d0, uy, uy2 = rows[0, i], rows[1, i], rows[2, i], rows[3, i], rows[4, i], rows[5, i]
    for j in range(latitude.shape[0]):
        a = c0[j] + r0
        b = c1[j] + r1
        c = c2[j] + r2
        norm = math.sqrt(a * a + b * b + c * c)
        latitude[j] = atan2_nonnegative_x(dot[j] + d0, norm)
        length = math.sqrt(ux2[j] + uy2)
        up[2 * j] = ux[j] / length
        up[2 * j + 1] = uy / length
        valid[j] = True


def _projective(
    start: int, stop: int, columns: Any, rows: Any, up: Any, latitude: Any, valid: Any
) -> None:
    height, width = latitude.shape
    flat_up = up.reshape(height, 2 * width)
    for i in range(start, stop):
        _projective_row_jit(columns, rows, i, flat_up[i], latitude[i], valid[i])


_projective_row_jit = jit(_projective_row)
projective_field = jit(_projective)


def _distortion_pixel(
    x: float, t: float, y: float, c: Any, rational: bool, e: Any, limit2: float, b: Any
) -> tuple[Any, Any, bool]:
    # One pixel of the undistortion maps: D(m) of m = (x, y), t = |m|², in float64,
    # OpenCV's pixels rounded once to float32, and the validity: inside the fold's disc and
    # the float32 pixel inside [lo, w] × [lo, h] (``b``: float32 bounds that give the same
    # answers for float32 pixels). ``e``: the row's constants (p2 + s1, p1 + s3, 2 p1 y);
    # ``rational`` a literal at each call (inlined: one loop each).
    fx, fy, cx, cy, k1, k2, k3 = c[0], c[1], c[2], c[3], c[4], c[5], c[6]
    d1, d2, d3, p2, s2, s4 = c[7], c[8], c[9], c[11], c[13], c[15]
    radial = 1.0 + t * (k1 + t * (k2 + t * k3))
    if rational:
        radial /= 1.0 + t * (d1 + t * (d2 + t * d3))
    a = radial + (2.0 * p2 * x + e[2])
    u = np.float32(fx * (x * a + t * (e[0] + s2 * t)) + cx)
    v = np.float32(fy * (y * a + t * (e[1] + s4 * t)) + cy)
    return u, v, (t < limit2) & (u >= b[0]) & (u <= b[1]) & (v >= b[0]) & (v <= b[2])


def _distortion_row(
    xn: Any,
    x2: Any,
    y: float,
    y2: float,
    c: Any,
    limit2: float,
    b: Any,
    px: Any,
    py: Any,
    valid: Any,
) -> None:
    # One row: the fold's disc from ``y2 + x2`` as the NumPy route adds them; the loop
    # without the rational factor's division where it is 1 (the same bits: x / 1 = x)
    e = (c[11] + c[12], c[10] + c[14], 2.0 * c[10] * y)
    if c[7] != 0.0 or c[8] != 0.0 or c[9] != 0.0:
        for j in range(px.shape[0]):
            px[j], py[j], valid[j] = _pixel(xn[j], y2 + x2[j], y, c, True, e, limit2, b)
    else:
        for j in range(px.shape[0]):
            px[j], py[j], valid[j] = _pixel(xn[j], y2 + x2[j], y, c, False, e, limit2, b)


def _distortion(
    start: int,
    stop: int,
    xn: Any,
    x2: Any,
    yn: Any,
    y2: Any,
    c: Any,
    limit2: float,
    b: Any,
    px: Any,
    py: Any,
    valid: Any,
) -> None:
    # x2, y2 come rounded from the caller (NumPy's xn * xn, yn * yn): no contraction of
    # y² + x² into an FMA can move the fold's test from the NumPy route's
    for i in range(start, stop):
        _distortion_row_jit(xn, x2, yn[i], y2[i], c, limit2, b, px[i], py[i], valid[i])


_pixel = jit(_distortion_pixel, inline=True)
_distortion_row_jit = jit(_distortion_row)
distortion_tables = jit(_distortion)


#: float64's smallest normal: the radius is kept above it (``atan r = r`` there: k = P(0)).
_TINY = float(np.finfo(np.float64).tiny)


def _equidistant_row(
    xn: Any,
    x2: Any,
    y: float,
    y2: float,
    c: Any,
    limit2: float,
    b: Any,
    px: Any,
    py: Any,
    valid: Any,
) -> None:
    # One row of a radial-only equidistant lens' maps (Kannala–Brandt): the factor
    # k = θ P(θ²) / r of r = |m|, θ = atan r, in float64, OpenCV's pixels rounded once to
    # float32, the validity as in ``_distortion_pixel``
    fx, fy, cx, cy, k1, k2, k3, k4 = c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]
    for j in range(px.shape[0]):
        x = xn[j]
        t = y2 + x2[j]
        r = max(math.sqrt(t), _TINY)
        theta = atan2_nonnegative_x(r, 1.0)
        z = theta * theta
        k = theta * (1.0 + z * (k1 + z * (k2 + z * (k3 + z * k4)))) / r
        u = np.float32(fx * (k * x) + cx)
        v = np.float32(fy * (k * y) + cy)
        px[j] = u
        py[j] = v
        valid[j] = (t < limit2) & (u >= b[0]) & (u <= b[1]) & (v >= b[0]) & (v <= b[2])


def _equidistant(
    start: int,
    stop: int,
    xn: Any,
    x2: Any,
    yn: Any,
    y2: Any,
    c: Any,
    limit2: float,
    b: Any,
    px: Any,
    py: Any,
    valid: Any,
) -> None:
    for i in range(start, stop):
        _equidistant_row_jit(xn, x2, yn[i], y2[i], c, limit2, b, px[i], py[i], valid[i])


_equidistant_row_jit = jit(_equidistant_row)
equidistant_tables = jit(_equidistant)
