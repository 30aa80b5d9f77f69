"""The numba kernels of the transforms: import only through ``_warps.KERNELS``.

Importing this module imports numba (``pip install "pfields[fast]"``). ``resample_field``
(the fields of ``Resize``, ``Rotate`` and ``Homography``) has one kernel: per output pixel
the inverse map, the exact bilinear sample of latitude and up, the up vector's transport
by the map's Jacobian, its normalisation and the validity, each output written once. The
NumPy route (``_warps._resample_one``: OpenCV's warps) is the reference;
``tests/transforms/test_compiled.py`` holds both against an exact float64 route and the
kernel against the NumPy route. The compilation options are [`_numba`][pfields._numba]'s.

Each output row runs in chunks of ``CHUNK`` pixels through three loops, so that the two
that LLVM can vectorise are vectorised (AVX2: one loop with the table look-ups in it is
not): the source positions (float64: the map, its division, the edge tests, the cell and
its weights), the look-ups of the four taps of latitude and up (scalar loads), and the
finish (validity, Jacobian, normalisation, clip, the stores). What keeps the two loops
vectorised on AVX2 (each measured): array positions are unsigned, so that numba's
negative-index wraparound does not stop the vectorisation; the cell's index is computed in
32 bits (AVX2 has no 64-bit multiply; ``MAX_PIXELS = 2**28`` bounds it); the column ``x``
is a float induction (``x += 1``, exact: integers plus 0.5), not a conversion of ``j`` (no
AVX2 instruction converts 64-bit integers).
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

from .._numba import jit

__all__ = ["CHUNK", "resample_field"]

#: Output pixels per chunk of a row (the chunk's buffers stay in the L1 cache).
CHUNK = 512


def _positions(
    n: int, i: int, j0: int, c: Any, w: int, h: int, cell: Any, tx: Any, ty: Any, inside: Any
) -> None:
    # Pixels j0 … j0 + n − 1 of output row i: q = M⁻¹ p in OpenCV pixels (q − 0.5), inside
    # the source's centres (with the edge tolerance, and in front of the line at infinity),
    # clamped into them; its cell's first tap and the weights, in the output dtype.
    i00, i01, i02, i10, i11, i12, i20, i21, i22 = (
        c[0],
        c[1],
        c[2],
        c[3],
        c[4],
        c[5],
        c[6],
        c[7],
        c[8],
    )
    edge = c[15]
    y = i + 0.5
    xr, yr, wr = i01 * y + i02, i11 * y + i12, i21 * y + i22
    hi_x, hi_y = w - 1.0, h - 1.0
    dtype = tx.dtype.type
    row = np.int32(w)
    x = j0 + 0.5
    for j in range(n):
        wq = i20 * x + wr
        r = 1.0 / wq
        qx = (i00 * x + xr) * r - 0.5
        qy = (i10 * x + yr) * r - 0.5
        ok = (wq > 0.0) & (qx >= -edge) & (qx <= hi_x + edge) & (qy >= -edge) & (qy <= hi_y + edge)
        qx = min(max(qx, 0.0), hi_x) if ok else 0.0
        qy = min(max(qy, 0.0), hi_y) if ok else 0.0
        x0 = np.int32(qx)
        y0 = np.int32(qy)
        cell[j] = y0 * row + x0
        tx[j] = dtype(qx - x0)
        ty[j] = dtype(qy - y0)
        inside[j] = ok
        x += 1.0


def _sample(
    n: int, w: int, lat: Any, up: Any, cell: Any, tx: Any, ty: Any, lat_b: Any, vx_b: Any, vy_b: Any
) -> None:
    # The bilinear taps; a tap of weight 0 is not read (its neighbour is read twice), as
    # OpenCV 5 skips it: a whole-pixel position takes that pixel alone, NaN or not.
    one = tx.dtype.type(1.0)
    zero = tx.dtype.type(0.0)
    row = numba.uint64(w)
    u0, u1 = numba.uint64(0), numba.uint64(1)
    for j in range(n):
        a, b = tx[j], ty[j]
        k00 = numba.uint64(cell[j])
        dx = u1 if a > zero else u0
        k01 = k00 + dx
        k10 = k00 + (row if b > zero else u0)
        k11 = k10 + dx
        sa, sb = one - a, one - b
        lat_b[j] = (lat[k00] * sa + lat[k01] * a) * sb + (lat[k10] * sa + lat[k11] * a) * b
        k00, k01, k10, k11 = k00 + k00, k01 + k01, k10 + k10, k11 + k11
        vx_b[j] = (up[k00] * sa + up[k01] * a) * sb + (up[k10] * sa + up[k11] * a) * b
        k00, k01, k10, k11 = k00 + u1, k01 + u1, k10 + u1, k11 + u1
        vy_b[j] = (up[k00] * sa + up[k01] * a) * sb + (up[k10] * sa + up[k11] * a) * b


def _finish(
    n: int,
    i: int,
    j0: int,
    offset: Any,
    c: Any,
    inside: Any,
    lat_b: Any,
    vx_b: Any,
    vy_b: Any,
    up_out: Any,
    lat_out: Any,
    valid_out: Any,
) -> None:
    # Valid where inside, every tap read is valid (no NaN) and |v| > MIN_UP_NORM; then
    # J·v with J ∝ H[:2, :2] − p ⊗ H[2, :2] (in the output dtype, as the NumPy route),
    # normalised (one division: |up| = 1 within 2 ulp); the latitude clipped to
    # [−π/2, π/2]; NaN where invalid.
    min_norm2 = c[16]
    dtype = lat_out.dtype.type
    m00, m01, m20, m21 = c[9], c[10], c[13], c[14]
    y = i + 0.5
    a10, a11 = dtype(c[11] - y * m20), dtype(c[12] - y * m21)
    nan, one, half_pi = dtype(math.nan), dtype(1.0), dtype(0.5 * math.pi)
    u1 = numba.uint64(1)
    x = j0 + 0.5
    for j in range(n):
        la, vx, vy = lat_b[j], vx_b[j], vy_b[j]
        ok = inside[j] & (vx * vx + vy * vy > min_norm2) & (la == la)
        ux = dtype(m00 - x * m20) * vx + dtype(m01 - x * m21) * vy
        uy = a10 * vx + a11 * vy
        scale = one / math.sqrt(ux * ux + uy * uy)
        q = offset + numba.uint64(j)
        lat_out[q] = min(max(la, -half_pi), half_pi) if ok else nan
        up_out[q + q] = ux * scale if ok else nan
        up_out[q + q + u1] = uy * scale if ok else nan
        valid_out[q] = ok
        x += 1.0


def _resample(
    start: int,
    stop: int,
    latitude: Any,
    up: Any,
    c: Any,
    up_out: Any,
    lat_out: Any,
    valid_out: Any,
) -> None:
    # Output rows [start, stop) (a band of them, for a runner that splits the rows). c:
    # M⁻¹ (9, row-major), H[0:2, 0:2] (4), H[2, 0:2] (2), the edge tolerance, MIN_UP_NORM².
    h, w = latitude.shape
    out_h, out_w = lat_out.shape
    flat_lat = latitude.reshape(h * w)
    flat_up = up.reshape(h * w * 2)
    flat_up_out = up_out.reshape(out_h * out_w * 2)
    flat_lat_out = lat_out.reshape(out_h * out_w)
    flat_valid = valid_out.reshape(out_h * out_w)
    dtype = lat_out.dtype
    cell = np.empty(CHUNK, np.uint32)
    tx, ty = np.empty(CHUNK, dtype), np.empty(CHUNK, dtype)
    inside = np.empty(CHUNK, np.bool_)
    lat_b, vx_b, vy_b = np.empty(CHUNK, dtype), np.empty(CHUNK, dtype), np.empty(CHUNK, dtype)
    for i in range(start, stop):
        for j0 in range(0, out_w, CHUNK):
            n = min(out_w, j0 + CHUNK) - j0
            _positions_jit(n, i, j0, c, w, h, cell, tx, ty, inside)
            _sample_jit(n, w, flat_lat, flat_up, cell, tx, ty, lat_b, vx_b, vy_b)
            offset = numba.uint64(i * out_w + j0)
            _finish_jit(
                n, i, j0, offset, c, inside, lat_b, vx_b, vy_b, flat_up_out, flat_lat_out,
                flat_valid,
            )  # fmt: skip


_positions_jit = jit(_positions)
_sample_jit = jit(_sample)
_finish_jit = jit(_finish)
resample_field = jit(_resample)
