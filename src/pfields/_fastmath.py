"""``atan2`` without libm's scalar call: float32 for the grid paths, float64 for the metrics.

NumPy's vectorised ``arctan2`` and ``arcsin`` are its AVX-512 builds; on other machines
(AVX2, e.g. this project's benchmark VM) they cost a scalar libm call an element, 20–50 ns
measured, 100–300 times an addition: the largest part of a float32 field and of
``field_errors`` on float64 fields. Both routines here are polynomials in vectorised NumPy
passes, and the compiled kernels (``cameras/_compiled_kernels.py``) use the same
coefficients, so there is one place for each.

[`atan2`][pfields._fastmath.atan2] (float32, the grid paths) in about 30 passes:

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

[`atan2_float64`][pfields._fastmath.atan2_float64] (float64: the metrics' up angle, the
compiled float64 fields) reduces to ``|u| ≤ tan(π/8)`` and evaluates a degree-9 ``P``
(``_ATAN_P64``), within 1e-15 relative + 1e-16 absolute of NumPy's ``arctan2`` (three ulps
at most seen), in cache-sized blocks.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["atan2", "atan2_float64"]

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


#: ``P`` of ``atan u ≈ u + u z P(z)``, ``z = u²`` on ``|u| ≤ tan(π/8)``: lowest degree first.
#: Fitted here (Lawson's iteration on 600 Chebyshev points, 40 digits) to the minimax
#: relative error of ``atan``: 3.4e-17, a third of float64's half ulp.
_ATAN_P64 = (
    -0.3333333333333022,
    0.1999999999910464,
    -0.14285714196524757,
    0.1111110670347793,
    -0.09090783526753825,
    0.0769008332866185,
    -0.06641246026820945,
    0.05693163689372934,
    -0.043608223023203746,
    0.021280105925749044,
)
_TAN_PI_8 = math.tan(math.pi / 8)
_TINY64 = float(np.finfo(np.float64).smallest_subnormal)
#: Elements per block of ``atan2_float64``: its work arrays (≈ 0.8 MiB) stay in L2.
_BLOCK64 = 1 << 14


def atan2_float64(
    y: FloatArray, x: FloatArray, out: FloatArray, *, y_nonnegative: bool = False
) -> None:
    """``out = atan2(y, x)`` in float64, radians in ``[−π, π]``, without libm's scalar call.

    For the float64 grid and metric paths: NumPy's float64 ``arctan2`` is a scalar libm
    call an element on machines without AVX-512 (20–50 ns measured on the project's VM);
    this is about 40 vectorised passes (≈ 14 ns an element) over blocks of ``_BLOCK64``
    elements that stay in cache:

    - ``lo, hi = min, max(|y|, |x|)``; where ``lo > tan(π/8)·hi``, ``u = (lo − hi) /
      (lo + hi)`` and ``π/4`` is added back, else ``u = lo / hi``: one division, ``|u| ≤
      tan(π/8)``;
    - ``atan u = u + u z P(z)``, ``z = u²``, ``P`` of degree 9 (``_ATAN_P64``, relative
      error 3.4e-17);
    - ``π/2 − r`` where ``|y| > |x|`` and ``π − r`` where ``x`` is negative (or ``−0``), as
      ``|mask·c − r|`` (0/1 masks times constants: NumPy's masked passes are ten times
      slower), then the sign of ``y`` copied;
    - a block that needs no reduction, no ``π/2 − r`` or no ``π − r`` skips those passes
      (the small angles of most up errors need none: about 30 passes).

    Parameters
    ----------
    y, x : ndarray of float64, shape (...)
        Same shape; finite (or NaN).
    out : ndarray of float64, shape (...)
        The result; may be ``y`` or ``x``.
    y_nonnegative : bool, optional
        The caller knows ``y ≥ 0`` (not ``−0``): the result is in ``[0, π]`` and the
        passes for the sign of ``y`` are skipped.

    Notes
    -----
    Within 1e-15 relative + 1e-16 absolute of ``np.arctan2`` for every finite pair (tested
    over random and adversarial draws: zero, ``±π``, nearly antipodal, subnormal angles;
    three ulps at most seen). Signed zeros follow C's ``atan2``; NaN in either argument
    gives NaN; both arguments infinite give NaN (not ``±π/4``).
    """
    yf, xf = y.reshape(-1), x.reshape(-1)  # views where they can be (a strided 1-D one)
    n = yf.size
    direct = out.flags.c_contiguous
    target = out.reshape(-1) if direct else np.empty(n)
    size = max(1, min(n, _BLOCK64))
    lo, hi, u, z, q, w = (np.empty(size) for _ in range(6))
    mask = np.empty(size, dtype=np.bool_)
    for k0 in range(0, n, size):
        k1 = min(n, k0 + size)
        m = k1 - k0
        yb, xb = yf[k0:k1], xf[k0:k1]
        a, b, c, d, r, f, g = lo[:m], hi[:m], u[:m], z[:m], q[:m], w[:m], mask[:m]
        np.abs(xb, out=a)
        if not y_nonnegative:
            np.abs(yb, out=b)
            yb = b
        np.greater(yb, a, out=g)  # |y| > |x|: the angle is π/2 − atan(|x| / |y|)
        swapped = bool(g.any())
        if swapped:
            np.multiply(g, math.pi / 2, out=f)
        np.minimum(a, yb, out=c)
        np.maximum(a, yb, out=b)
        np.maximum(b, _TINY64, out=b)  # 0 / 0 is 0 (atan2(±0, ±0)), a positive max unchanged
        np.multiply(b, _TAN_PI_8, out=d)
        np.greater(c, d, out=g)  # lo / hi > tan(π/8): reduce by π/4
        reduced = bool(g.any())
        if reduced:
            np.copyto(d, g)  # as 0/1
            np.multiply(d, b, out=a)
            np.multiply(d, c, out=r)
            np.subtract(c, a, out=c)  # numerator: lo − hi or lo
            np.add(b, r, out=b)  # denominator: lo + hi or hi
            np.multiply(d, math.pi / 4, out=a)  # what the reduction took away
        np.divide(c, b, out=c)  # u
        np.multiply(c, c, out=d)
        np.multiply(d, _ATAN_P64[-1], out=r)
        for coefficient in _ATAN_P64[-2::-1]:
            r += coefficient
            r *= d
        r *= c
        r += c  # atan u
        if reduced:
            r += a  # atan(lo / hi), in [0, π/4]
        if swapped:  # π/2 − r, as |f − r| with f = π/2 there, 0 elsewhere (r ≤ π/4 ≤ π/2 − r)
            np.subtract(f, r, out=r)
        np.signbit(xb, out=g)  # x < 0 (or −0): π − r, as |g·π − r| with r ≥ 0
        if g.any():
            if swapped:
                np.abs(r, out=r)
            np.multiply(g, math.pi, out=f)
            np.subtract(f, r, out=r)
        if y_nonnegative:
            np.abs(r, out=target[k0:k1])
        else:
            np.abs(r, out=r)
            np.copysign(r, yf[k0:k1], out=target[k0:k1])
    if not direct:
        out[...] = target.reshape(out.shape)
