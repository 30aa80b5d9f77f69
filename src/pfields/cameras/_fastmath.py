"""``atan2`` for the float32 grid paths: a polynomial in NumPy passes instead of libm.

NumPy's vectorised float32 ``arctan2`` and ``arcsin`` are its AVX-512 builds; on other
machines (AVX2, e.g. this project's benchmark VM) they cost a scalar libm call an element,
20–50 ns measured, 100–300 times an addition and the largest part of a float32 field.
``atan2`` computes it in about 30 vectorised passes:

- ``t = min(|y|, |x|) / max(|y|, |x|)`` in ``[0, 1]``;
- ``atan t = t + t z Q(z)``, ``z = t²``, ``Q`` of degree 7 fitted here to the minimax
  absolute error of ``atan`` on ``[0, 1]`` (Lawson's iteration on 40 000 points; 2.5e-8
  rad with the coefficients rounded to float32, as the passes use them; writing the
  leading ``t`` apart keeps Horner's rounding to the small term);
- the octant from ``|y| > |x|`` (``π/2 − atan t``), the sign of ``x`` (``π − …``) and the
  sign of ``y`` (copied), as sums of 0/1 masks times constants, never a masked write.

Accuracy: within 3e-7 rad of the exact angle for finite inputs (about 2.5 float32 ulps of
``π``; NumPy's own is within one ulp), tested against float64 ``arctan2``. ``NaN`` in
either argument gives ``NaN``; both arguments infinite give ``NaN`` (not ``±π/4``), so the
callers pass finite values. Signed zeros follow C's ``atan2``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["atan2"]

FloatArray = NDArray[np.floating[Any]]

#: ``Q`` of ``atan t ≈ t + t z Q(z)``, ``z = t²`` on ``[0, 1]``: lowest degree first.
_ATAN_Q = (
    -0.33332985639572144,
    0.1999039649963379,
    -0.1418597549200058,
    0.10573933273553848,
    -0.07366708666086197,
    0.04112190008163452,
    -0.015132563188672066,
    0.0026222518645226955,
)
_TINY32 = np.float32(np.finfo(np.float32).smallest_subnormal)
_HALF_PI32 = np.float32(math.pi / 2)
_PI32 = np.float32(math.pi)


def atan2(y: FloatArray, x: FloatArray, out: FloatArray, *, x_nonnegative: bool = False) -> None:
    """``out = atan2(y, x)``, radians in ``[−π, π]``; float32 by polynomial, else NumPy's.

    Parameters
    ----------
    y, x : ndarray, shape (...)
        Same shape and dtype; ``out`` may be either of them.
    out : ndarray, shape (...)
        The result, in the dtype of ``y``.
    x_nonnegative : bool, optional
        The caller knows ``x ≥ 0`` (not ``−0``): the result is in ``[−π/2, π/2]`` and the
        pass for the sign of ``x`` is skipped.

    Notes
    -----
    Only float32 takes the polynomial (module docstring: within 3e-7 rad); float64 and
    anything else call ``np.arctan2``, whose accuracy the float64 fields state.
    """
    if y.dtype != np.float32 or x.dtype != np.float32:
        np.arctan2(y, x, out=out)
        return
    lo = np.abs(x)
    hi = np.abs(y)
    swap = np.greater(hi, lo)
    t = np.minimum(lo, hi)
    np.maximum(lo, hi, out=hi)
    np.maximum(hi, _TINY32, out=hi)  # 0 / 0 is 0 (atan2(±0, ±0)), a positive max unchanged
    np.divide(t, hi, out=t)
    z = np.multiply(t, t, out=lo)
    q = np.multiply(z, _ATAN_Q[-1], out=hi)
    for c in _ATAN_Q[-2:0:-1]:
        q += c
        q *= z
    q += _ATAN_Q[0]
    q *= z
    q *= t
    q += t  # atan(min / max), in [0, π/4]
    # |y| > |x|: π/2 − r, as |swap·π/2 − r| (r ≤ π/4 < π/2 − r).
    np.multiply(swap, _HALF_PI32, out=lo)
    np.subtract(lo, q, out=q)
    np.abs(q, out=q)
    if not x_nonnegative:  # x < 0 (or −0): π − r, as |sign·π − r|
        np.signbit(x, out=swap)
        np.multiply(swap, _PI32, out=lo)
        np.subtract(lo, q, out=q)
        np.abs(q, out=q)
    np.copysign(q, y, out=out)
