"""The numba kernels of [`_compiled`][pfields.cameras._compiled]: import only through it.

Importing this module imports numba (``pip install "pfields[fast]"``). Each kernel is one
pass over the pixels that computes and stores every output once; the NumPy routes they
replace (``_projective.fill_projective``, ``_distortion_grid.pinhole_pixels``) are the
reference, and ``tests/cameras/test_compiled.py`` holds the kernels equal to them.

Compiled for one thread, lazily per signature on the first call, and cached on disk
(``cache=True``, next to this file or in numba's user cache; when neither is writable,
e.g. a read-only site-packages and home, each process compiles again: ``_jit``). The
fastmath flags allow contraction to FMA, reassociation and ignoring the sign of zero, and
nothing that changes NaN, infinities, validity or the accuracy of a division or square
root (no ``nnan``/``ninf``, and no ``afn``/``arcp``: with them LLVM takes ``1/√x`` from
the approximate ``vrsqrtps``).

``atan2`` is not libm's (a scalar call an element on this AVX2 machine, 20–50 ns):

- float32: ``_fastmath``'s polynomial (the same coefficients, ``_ATAN_Q``; within 3e-7 rad);
- float64: ``t = min/max`` of the absolute values, then for ``t > tan(π/8)`` the
  reduction ``atan t = π/4 + atan((t − 1)/(t + 1))`` (one division either way:
  ``(min − max)/(min + max)``), so ``|t'| ≤ tan(π/8)``, and ``atan t' = t' + t' z Q(z)``,
  ``z = t'²``, with ``_fastmath``'s float64 ``P`` of degree 9 (``_ATAN_P64``, relative
  error 3.4e-17). Within a few 1e-16 rad of the exact angle (tested against NumPy's
  ``arctan2``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, TypeVar

import numba
import numpy as np
from numba import types
from numba.extending import overload

from .._fastmath import _ATAN_P64, _ATAN_Q

__all__ = ["distortion_tables", "projective_field"]

F = TypeVar("F", bound=Callable[..., Any])

#: LLVM's fastmath flags the kernels allow (module docstring).
FASTMATH = frozenset({"nsz", "contract", "reassoc"})

_Q32 = tuple(np.float32(c) for c in _ATAN_Q)
_TINY32 = np.float32(np.finfo(np.float32).smallest_subnormal)
_HALF_PI32 = np.float32(math.pi / 2)
_TINY64 = float(np.finfo(np.float64).smallest_subnormal)
_TAN_PI_8 = math.tan(math.pi / 8)


def _jit(function: F) -> F:
    """``numba.njit`` for one thread, cached on disk where numba finds a writable place."""
    options: dict[str, Any] = {"fastmath": set(FASTMATH), "error_model": "numpy"}
    try:
        compiled: F = numba.njit(cache=True, **options)(function)
    except RuntimeError:  # "cannot cache function …: no locator available"
        compiled = numba.njit(**options)(function)
    return compiled


def atan2_nonnegative_x(y: Any, x: Any) -> Any:
    """``atan2(y, x)`` for ``x ≥ 0`` (radians in ``[−π/2, π/2]``), in the dtype of ``y``."""
    raise NotImplementedError("compiled only")  # pragma: no cover


@overload(atan2_nonnegative_x, inline="always")
def _atan2_overload(y: Any, x: Any) -> Any:
    if isinstance(y, types.Float) and y.bitwidth == 32:
        return _atan2_32
    return _atan2_64


def _atan2_32(y: Any, x: Any) -> Any:
    # _fastmath.atan2's passes, per element (x ≥ 0: no pass for its sign)
    ay = abs(y)
    hi = max(max(ay, x), _TINY32)  # 0 / 0 is 0
    t = min(ay, x) / hi
    z = t * t
    q = _Q32[7]
    q = q * z + _Q32[6]
    q = q * z + _Q32[5]
    q = q * z + _Q32[4]
    q = q * z + _Q32[3]
    q = q * z + _Q32[2]
    q = q * z + _Q32[1]
    q = q * z + _Q32[0]
    r = t + t * z * q
    if ay > x:
        r = abs(_HALF_PI32 - r)
    return math.copysign(r, y)


def _atan2_64(y: Any, x: Any) -> Any:
    ay = abs(y)
    lo = min(ay, x)
    hi = max(max(ay, x), _TINY64)
    big = lo > _TAN_PI_8 * hi
    t = ((lo - hi) if big else lo) / ((lo + hi) if big else hi)
    z = t * t
    q = _ATAN_P64[9]
    q = q * z + _ATAN_P64[8]
    q = q * z + _ATAN_P64[7]
    q = q * z + _ATAN_P64[6]
    q = q * z + _ATAN_P64[5]
    q = q * z + _ATAN_P64[4]
    q = q * z + _ATAN_P64[3]
    q = q * z + _ATAN_P64[2]
    q = q * z + _ATAN_P64[1]
    q = q * z + _ATAN_P64[0]
    r = t + t * z * q
    if big:
        r += 0.25 * math.pi
    if ay > x:
        r = 0.5 * math.pi - r
    return math.copysign(r, y)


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


def _projective(columns: Any, rows: Any, up: Any, latitude: Any, valid: Any) -> None:
    height, width = latitude.shape
    flat_up = up.reshape(height, 2 * width)
    for i in range(height):
        _projective_row_jit(columns, rows, i, flat_up[i], latitude[i], valid[i])


_projective_row_jit = _jit(_projective_row)
projective_field = _jit(_projective)


def _distortion_row(
    xn: Any, x2: Any, y: float, y2: float, c: Any, limit2: float, px: Any, py: Any, valid: Any
) -> None:
    # One row of the undistortion maps: D(m) of m = (xn, y) in float64, OpenCV's pixels
    # rounded once to float32, and the validity: inside the fold's disc (``y2 + x2``, as
    # the NumPy route adds them) and the float32 pixel inside [lo, w] × [lo, h].
    fx, fy, cx, cy, k1, k2, k3, d1, d2, d3 = (
        c[0],
        c[1],
        c[2],
        c[3],
        c[4],
        c[5],
        c[6],
        c[7],
        c[8],
        c[9],
    )
    p1, p2, s1, s2, s3, s4, lo, w, h = c[10], c[11], c[12], c[13], c[14], c[15], c[16], c[17], c[18]
    rational = d1 != 0.0 or d2 != 0.0 or d3 != 0.0
    ex0, ey0, py0 = p2 + s1, p1 + s3, 2.0 * p1 * y
    for j in range(px.shape[0]):
        x = xn[j]
        t = y2 + x2[j]
        radial = 1.0 + t * (k1 + t * (k2 + t * k3))
        if rational:
            radial /= 1.0 + t * (d1 + t * (d2 + t * d3))
        a = radial + (2.0 * p2 * x + py0)
        u = np.float32(fx * (x * a + t * (ex0 + s2 * t)) + cx)
        v = np.float32(fy * (y * a + t * (ey0 + s4 * t)) + cy)
        px[j] = u
        py[j] = v
        uu, vv = np.float64(u), np.float64(v)
        valid[j] = (t < limit2) & (uu >= lo) & (uu <= w) & (vv >= lo) & (vv <= h)


def _distortion(
    xn: Any, x2: Any, yn: Any, y2: Any, c: Any, limit2: float, px: Any, py: Any, valid: Any
) -> None:
    # x2, y2 come rounded from the caller (NumPy's xn * xn, yn * yn): no contraction of
    # y² + x² into an FMA can move the fold's test from the NumPy route's
    for i in range(px.shape[0]):
        _distortion_row_jit(xn, x2, yn[i], y2[i], c, limit2, px[i], py[i], valid[i])


_distortion_row_jit = _jit(_distortion_row)
distortion_tables = _jit(_distortion)
