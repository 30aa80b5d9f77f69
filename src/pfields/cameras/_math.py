"""Stable pieces of the lens kernels, on the array API (``docs/backends.md``).

Each function takes arrays of one namespace (and numbers that broadcast) and keeps every
intermediate finite, also where a branch is not taken, so that gradients stay finite:
``where`` chooses between two finite operands.
"""

from __future__ import annotations

from typing import Any

from .._backend import Array, namespace

__all__ = ["norm2", "ratio", "series", "sin_cos", "sin_minus_x_cos", "x_over_sin"]

#: Below this angle the small-angle series replace the direct formulas (radians).
SERIES_BELOW = 0.1
#: Taylor coefficients of ``(sin x − x cos x) / sin³ x`` in ``x²`` (through ``x¹²``).
_SIN_MINUS_X_COS = (1 / 3, 2 / 15, 2 / 63, 4 / 675, 2 / 2079, 2764 / 19348875, 4 / 200475)


def series(x2: Array, coefficients: tuple[float, ...]) -> Array:
    """``Σ c_k x2^k`` (Horner)."""
    out: Any = coefficients[-1]
    for c in coefficients[-2::-1]:
        out = out * x2 + c
    return out


def ratio(num: Array, den: Array, limit: Array | float) -> Array:
    """``num / den``, and ``limit`` where ``den == 0`` (a removable 0/0)."""
    xp = namespace(num, den, limit)
    zero = den == 0
    return xp.where(zero, limit, num / xp.where(zero, 1.0, den))


def x_over_sin(x: Array, s: Array) -> Array:
    """``x / sin x`` for ``x ∈ [0, π)`` given ``s = sin x`` (1 at 0)."""
    return ratio(x, s, 1.0)


def sin_minus_x_cos(x: Array, s: Array, c: Array) -> Array:
    """``(sin x − x cos x) / sin³ x`` given ``s = sin x``, ``c = cos x`` (1/3 at 0).

    The direct formula cancels for small ``x``; there the Taylor series (error < 1e-17).
    """
    xp = namespace(x, s, c)
    small = x < SERIES_BELOW
    safe = xp.where(small, 1.0, s)
    return xp.where(small, series(x * x, _SIN_MINUS_X_COS), (s - x * c) / (safe * safe * safe))


def sin_cos(x: Array) -> tuple[Array, Array]:
    """``sin x`` and ``cos x`` from one tangent of the half angle (``|x| < π``)."""
    xp = namespace(x)
    t = xp.tan(0.5 * x)
    t2 = t * t
    inv = 1.0 / (1.0 + t2)
    return 2.0 * t * inv, (1.0 - t2) * inv


def norm2(x: Array, y: Array) -> Array:
    """``√(x² + y²)`` with a finite gradient at the origin (0 there, by symmetry).

    The kernels' functions of a radius are even in it, so the zero gradient of the
    radius at the origin is that of the function.
    """
    xp = namespace(x, y)
    r2 = x * x + y * y
    positive = r2 > 0
    return xp.where(positive, xp.sqrt(xp.where(positive, r2, 1.0)), 0.0)
