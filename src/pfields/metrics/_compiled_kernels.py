"""The numba kernel of the metrics: both per-pixel errors of two fields in one pass.

Import only through ``per_pixel.KERNELS`` (``pip install "pfields[fast]"``; importing this
module imports numba). The NumPy route it replaces (``per_pixel.selected_errors``'s up
angle and latitude error, over the whole grid) stays the reference, and the kernel gives
**the same bits**: every operation is the NumPy route's, in its order and rounding —
the dot and the cross of the up vectors (of float32 vectors in float64, where their
products are exact), then [`atan2_float64`][pfields._fastmath.atan2_float64]'s reduction,
polynomial (``_ATAN_P64``) and octant fixes, element by element; the latitude error
``|φa − φb|`` in float64. So it is compiled ``exact``, **without** the fastmath flags of
[`_numba.jit`][pfields._numba.jit] (contraction to FMA or reassociation would change the
last bits and with them the documented float64 results), and with ``nogil``: two
threads (``pfields evaluate``'s reader and evaluator, or a row-banded runner) run it at
once. ``tests/metrics/test_compiled_errors.py`` holds it bit for bit equal to the NumPy
route. The kernel takes a row range ``(start, stop)`` of the ``(rows, columns)`` grid.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .._fastmath import _ATAN_P64, _TAN_PI_8, _TINY64
from .._numba import jit

__all__ = ["errors"]

_P = tuple(float(c) for c in _ATAN_P64)
_QUARTER_PI = math.pi / 4
_HALF_PI = math.pi / 2
_PI = math.pi


def _angle(x: float, y: float) -> float:
    # atan2(y, x) for y = |a × b| ≥ 0 as atan2_float64(y, x, y_nonnegative=True) computes it
    a = abs(x)
    swapped = y > a
    lo = min(a, y)
    hi = max(max(a, y), _TINY64)
    big = lo > hi * _TAN_PI_8
    u = ((lo - hi) if big else lo) / ((hi + lo) if big else hi)
    z = u * u
    r = z * _P[9]
    r = (r + _P[8]) * z
    r = (r + _P[7]) * z
    r = (r + _P[6]) * z
    r = (r + _P[5]) * z
    r = (r + _P[4]) * z
    r = (r + _P[3]) * z
    r = (r + _P[2]) * z
    r = (r + _P[1]) * z
    r = (r + _P[0]) * z
    r = r * u + u
    if big:
        r = r + _QUARTER_PI
    if swapped:
        r = _HALF_PI - r
    if math.copysign(1.0, x) < 0.0:  # signbit: x < 0 or −0
        r = _PI - abs(r)
    return abs(r)


def _errors(
    start: int,
    stop: int,
    up_a: Any,
    up_b: Any,
    latitude_a: Any,
    latitude_b: Any,
    up_error: Any,
    latitude_error: Any,
) -> None:
    # Rows start..stop of (rows, columns) grids; up (rows, 2 columns), interleaved x, y.
    for i in range(start, stop):
        ua, ub, la, lb = up_a[i], up_b[i], latitude_a[i], latitude_b[i]
        out_up, out_latitude = up_error[i], latitude_error[i]
        for j in range(la.shape[0]):
            a0 = np.float64(ua[2 * j])
            a1 = np.float64(ua[2 * j + 1])
            b0 = np.float64(ub[2 * j])
            b1 = np.float64(ub[2 * j + 1])
            cross = abs(a0 * b1 - a1 * b0)
            dot = a0 * b0 + a1 * b1
            out_up[j] = _angle_jit(dot, cross)
            out_latitude[j] = abs(np.float64(la[j]) - np.float64(lb[j]))


_angle_jit = jit(_angle, inline=True, exact=True)
errors = jit(_errors, exact=True)
