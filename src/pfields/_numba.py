"""What every compiled kernel module shares: the compilation options and ``atan2``.

Imported only by the layers' ``_compiled_kernels`` modules, which [`_compiled`][pfields._compiled]
imports on demand; importing it imports numba (``pip install "pfields[fast]"``).

Kernels are compiled lazily per signature on the first call, without the GIL (``nogil``:
[`Kernels.run_rows`][pfields._compiled.Kernels.run_rows] runs bands of rows on several
Python threads at once; no numba threading layer), and cached on disk (``cache=True``,
next to the module or in numba's user cache; when neither is writable, e.g. a read-only
site-packages and home, each process compiles again: ``jit``).
The fastmath flags allow contraction to FMA, reassociation and ignoring the sign of zero,
and nothing that changes NaN, infinities, validity or the accuracy of a division or square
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

from ._fastmath import _ATAN_P64, _ATAN_Q

__all__ = ["FASTMATH", "atan2_nonnegative_x", "jit"]

F = TypeVar("F", bound=Callable[..., Any])

#: LLVM's fastmath flags the kernels allow (module docstring).
FASTMATH = frozenset({"nsz", "contract", "reassoc"})

_Q32 = tuple(np.float32(c) for c in _ATAN_Q)
_TINY32 = np.float32(np.finfo(np.float32).smallest_subnormal)
_HALF_PI32 = np.float32(math.pi / 2)
_TINY64 = float(np.finfo(np.float64).smallest_subnormal)
_TAN_PI_8 = math.tan(math.pi / 8)


def jit(function: F, *, inline: bool = False, exact: bool = False) -> F:
    """``numba.njit`` without the GIL, cached on disk where numba finds a writable place.

    ``inline``: inlined into its callers in numba's IR (``inline="always"``), so that a
    literal argument removes a branch before LLVM compiles the loop around the call.
    ``exact``: without the fastmath flags, for a kernel that must give its NumPy route's
    bits (every operation in NumPy's order and rounding: no FMA, no reassociation).
    """
    options: dict[str, Any] = {"error_model": "numpy", "nogil": True}
    if not exact:
        options["fastmath"] = set(FASTMATH)
    if inline:
        options["inline"] = "always"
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
