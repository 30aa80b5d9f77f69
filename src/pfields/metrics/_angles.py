"""``atan2`` in float64 without libm's scalar call: the up angle of the metrics.

NumPy's float64 ``arctan2`` is a scalar libm call an element on machines without AVX-512
(20–50 ns measured on the project's benchmark VM, 2 cores with AVX2): the largest part of
``field_errors`` on float64 fields. [`atan2_float64`][pfields.metrics._angles.atan2_float64]
computes it in about 40 vectorised passes over cache-sized blocks, within 1e-15 relative +
1e-16 absolute of NumPy's (three ulps at most seen). It lives in the metrics because the
architecture keeps ``cameras``' private modules (``cameras/_fastmath.py``, the float32
``atan2`` of the grid paths) at home; a float64 grid path would share it from a core module.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["atan2_float64"]

FloatArray = NDArray[np.floating[Any]]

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
