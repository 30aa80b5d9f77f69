"""The separable field of a projective camera: a pinhole, and a pinhole through a homography.

A camera is projective when the ray of pixel ``p = (x, y)`` is ``r ∝ N p̃`` with
``p̃ = (x, y, 1)`` and a 3 × 3 matrix ``N`` ([`Camera._ray_matrix`][pfields.cameras.Camera]).
Then every part of its Perspective Field is linear in ``p̃``, so a sum of a per-column and
a per-row term:

- ``r·a = (Nᵀ a)·p̃`` and ``r × a = P p̃`` with ``P[:, c] = N[:, c] × a``, which give the
  latitude ``φ = atan2(r·a, ‖r × a‖)`` (``r`` need not be unit);
- the up vector points from the pixel toward the vertical vanishing point
  ``V = N⁻¹ a``: the derivative of the projection ``π(M s)`` (``M = N⁻¹``) along
  ``t = a − (a·s) s`` is ``(M t)_{xy} − p (M t)_w = V_{xy} − V_w p`` divided by
  ``(M s)_w > 0``, so ``u ∝ (V_x − V_w x, V_y − V_w y)``: a per-column and a per-row term.

Per pixel there are only additions, squares, one square root, one ``atan2`` and the
normalisation, all in the output dtype. The per-column and per-row terms are computed in
float64 about the image centre and rounded once; the up vector's two terms are exact to
rounding (relative error ~ε of the dtype everywhere, even next to the vanishing point),
the latitude's error is ~ε·cond, the condition number of ``N`` on the image (float32: a
few 1e-7 rad for usual fields of view, 2.3e-6 rad at 170°). The pixels around the
vanishing point go to the generic kernel (validity within ``ZENITH_TOLERANCE``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import _blocks as blocks
from .._fastmath import atan2
from ._base import BoolArray, FloatArray
from ._grid import BLOCK, KERNELS, NO_PIXELS, pixels_around

__all__ = ["fill_projective"]

#: A homography whose homogeneous scale on the image falls below this fraction of its
#: largest value (the line at infinity in or near the image) takes the generic route.
_MIN_SCALE = 1e-9
#: Pixels per block: twice the other grid paths' (``BLOCK``). This kernel's passes are so
#: short that NumPy's per-call overhead is a large part of a 16 Ki block; at 32 Ki its
#: temporaries (≤ 0.7 MiB in float32, with ``atan2``'s) still stay in the core's cache.
_BLOCK = 2 * BLOCK


def fill_projective(
    rays: NDArray[np.float64],
    up_direction: NDArray[np.float64],
    up: FloatArray,
    latitude: FloatArray,
    valid: BoolArray,
) -> NDArray[np.intp] | None:
    """Fill the field of the projective camera with ray matrix ``rays`` (``N``).

    Returns None (nothing written) when the line at infinity ``(N p̃)_z = 0`` comes
    within ``_MIN_SCALE`` of the image (some pixels may be invalid: the generic kernel
    decides them), else the flat indices of the pixels around the vertical vanishing
    point, left to the generic kernel.
    """
    height, width = latitude.shape
    n = np.asarray(rays, dtype=np.float64)
    a = np.asarray(up_direction, dtype=np.float64)
    xs = np.arange(width, dtype=np.float64) + 0.5
    ys = np.arange(height, dtype=np.float64) + 0.5
    corners_w = [
        n[2, 0] * x + n[2, 1] * y + n[2, 2] for x in (xs[0], xs[-1]) for y in (ys[0], ys[-1])
    ]
    if min(corners_w) <= _MIN_SCALE * max(abs(c) for c in corners_w):
        return None
    dt = up.dtype
    x0, y0 = width / 2.0, height / 2.0

    def split(c: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``c·p̃`` as a per-column plus a per-row term, both about the image centre."""
        return c[0] * (xs - x0), c[1] * (ys - y0) + (c[0] * x0 + c[1] * y0 + c[2])

    cross = np.cross(n.T, a).T  # row k: the coefficients of (r × a)_k in p̃
    v = np.linalg.solve(n, a)  # the vertical vanishing point, homogeneous
    ux = v[0] - v[2] * xs
    uy = v[1] - v[2] * ys
    if KERNELS.use(height * width):
        # one pass (``_compiled_kernels.projective_field``): the column and the row parts
        # of the three components of r × a, of r·a and of the up vector, each row ``dt``
        parts = [split(c) for c in (*cross, n.T @ a)]
        column_parts = np.stack([*(col for col, _ in parts), ux, ux * ux]).astype(dt)
        row_parts = np.stack([*(row for _, row in parts), uy, uy * uy]).astype(dt)
        arguments = (column_parts, row_parts, up, latitude, valid)
        # on one thread: into new outputs two bands fault their pages in at once, and
        # at 1080p float32 that took 2.35× the floor's wall time against 1.93× on one
        # (``benchmarks/fields.py --carried``; into reused outputs two bands are faster)
        if KERNELS.run("projective_field", 0, height, *arguments):
            return _around_vanishing_point(v, width, height)
    # ‖r × a‖²: components with both a column and a row part are squared per pixel; the
    # squares of the others are per-column or per-row terms.
    mixed: list[tuple[NDArray[np.floating], NDArray[np.floating]]] = []
    col_sq = np.zeros(width)
    row_sq = np.zeros(height)
    for c in cross:
        col, row = split(c)
        if c[0] != 0 and c[1] != 0:
            mixed.append((col.astype(dt)[None, :], row.astype(dt)[:, None]))
        elif c[1] == 0:
            col_sq += (col + row[0]) ** 2
        else:
            row_sq += (row + col[0]) ** 2
    col_sq_t = col_sq.astype(dt)[None, :]
    row_sq_t = row_sq.astype(dt)[:, None]
    dot_col, dot_row = split(n.T @ a)
    dot_col_t, dot_row_t = dot_col.astype(dt)[None, :], dot_row.astype(dt)[:, None]
    ux_t, uy_t = ux.astype(dt)[None, :], uy.astype(dt)[:, None]
    ux2_t, uy2_t = (ux * ux).astype(dt)[None, :], (uy * uy).astype(dt)[:, None]
    rows = min(height, max(1, _BLOCK // width))
    tmp_full = np.empty((rows, width), dtype=dt)
    tmp2_full = np.empty((rows, width), dtype=dt) if len(mixed) > 1 else tmp_full
    with np.errstate(all="ignore"):
        for i0, i1 in blocks.row_blocks(height, width, _BLOCK):
            tmp = tmp_full[: i1 - i0]
            lat = latitude[i0:i1]
            if mixed:
                first_col, first_row = mixed[0]
                np.add(first_col, first_row[i0:i1], out=tmp)
                np.multiply(tmp, tmp, out=tmp)
                for mixed_col, mixed_row in mixed[1:]:
                    tmp2 = tmp2_full[: i1 - i0]
                    np.add(mixed_col, mixed_row[i0:i1], out=tmp2)
                    np.multiply(tmp2, tmp2, out=tmp2)
                    tmp += tmp2
                tmp += row_sq_t[i0:i1]
                tmp += col_sq_t
            else:
                np.add(col_sq_t, row_sq_t[i0:i1], out=tmp)
            np.sqrt(tmp, out=tmp)
            np.add(dot_col_t, dot_row_t[i0:i1], out=lat)
            atan2(lat, tmp, lat, x_nonnegative=True)  # ‖r × a‖ ≥ 0
            np.add(ux2_t, uy2_t[i0:i1], out=tmp)
            np.sqrt(tmp, out=tmp)
            np.divide(ux_t, tmp, out=up[i0:i1, :, 0])
            np.divide(uy_t[i0:i1], tmp, out=up[i0:i1, :, 1])
    valid[...] = True
    return _around_vanishing_point(v, width, height)


def _around_vanishing_point(
    v: NDArray[np.floating[Any]], width: int, height: int
) -> NDArray[np.intp]:
    """The pixels around the vanishing point ``V = (v_x, v_y) / v_w``; none at infinity."""
    if abs(v[2]) * 4.0 * (width + height) < max(abs(v[0]), abs(v[1])):
        return NO_PIXELS
    return pixels_around([(v[0] / v[2], v[1] / v[2])], width, height)
