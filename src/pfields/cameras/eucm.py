"""The enhanced unified camera model (EUCM, Khomutenko et al. 2016)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from .._backend import is_array, namespace
from ._base import Array, BoolArray, FloatArray, override
from ._intrinsic import Parameter
from ._lens import SharedLift

__all__ = ["EnhancedUnified"]


@dataclasses.dataclass(frozen=True)
class EnhancedUnified(SharedLift):
    """EUCM: ``m = (sx, sy) / (α d + (1 − α) sz)`` with ``d = √(β (sx² + sy²) + sz²)``.

    The unified model generalised to an ellipsoid: ``β = 1`` is the unified spherical
    camera with ``ξ = α / (1 − α)`` and focal lengths ``(1 − α)`` times the unified ones;
    ``α = 0`` is the pinhole. COLMAP's ``EUCM`` (``fx, fy, cx, cy, alpha, beta``) is this
    model.

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    fx, fy : float
        Focal lengths in pixels, ``> 0``.
    cx, cy : float
        Principal point in pixels (pixel centres at ``+0.5``).
    alpha : float, optional
        ``α ∈ [0, 1]`` (default 0: the pinhole).
    beta : float, optional
        ``β ≥ 0`` (default 1: the unified model).
    roll, pitch : float, optional
        Orientation to gravity in radians.

    Notes
    -----
    ``dρ/dθ ∝ (1 − α) + α cos θ / d``, so a unit ray is valid where both
    ``α d + (1 − α) sz > 0`` (in front of the projection centre) and
    ``(1 − α) d + α sz > 0`` (before the fold). For ``α > 1/2`` the image is the disc
    ``r² < 1 / ((2α − 1) β)``. Unprojection is closed-form (Khomutenko et al.); unlike
    COLMAP's, it returns the rays behind the camera of an ``α > 1/2`` lens too.

    References
    ----------
    B. Khomutenko, G. Garcia and P. Martinet, "An Enhanced Unified Camera Model", IEEE
    Robotics and Automation Letters, 2016.
    """

    model = "eucm"
    parameters = (
        Parameter("alpha", low=0.0, high=1.0, typical=(0.3, 0.75), starts=(0.6, 0.3)),
        Parameter("beta", low=0.0, default=1.0, typical=(0.7, 1.5), starts=(1.0,)),
    )
    special_cases = ("pinhole",)
    _f32_closed_form = True

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    alpha: float = 0.0
    beta: float = 1.0
    roll: float = 0.0
    pitch: float = 0.0

    @classmethod
    def max_vfov(cls, parameters: Mapping[str, Any] | None = None) -> float:
        """``2θmax``, ``θmax = π − atan2(√(1 − w²), w√β)``, ``w = min(α, 1−α)/max(α, 1−α)``."""
        values = cls.parameter_values(parameters)
        a, b = values["alpha"], values["beta"]
        w = min(a, 1 - a) / max(a, 1 - a)
        return 2 * (math.pi - math.atan2(math.sqrt(1 - w * w), w * math.sqrt(b)))

    def _ellipsoid(self, s: Array, c: Array) -> tuple[Array, BoolArray, Array]:
        """``d = √(β s² + c²)``, whether ``α d + (1 − α) c > 0``, and its inverse ``g``.

        ``g`` is finite everywhere (1 where the denominator is not positive).
        """
        xp = namespace(s, c)
        b = self.beta
        d2 = b * (s * s) + c * c
        if not is_array(b) and b > 0:  # d² ≥ min(β, 1) for a unit ray
            d = xp.sqrt(d2)
        else:
            positive = d2 > 0  # d = 0 only for β = 0 at 90°
            d = xp.where(positive, xp.sqrt(xp.where(positive, d2, 1.0)), 0.0)
        den = self.alpha * d + (1.0 - self.alpha) * c
        positive = den > 0
        return d, positive, 1.0 / xp.where(positive, den, 1.0)

    @override
    def _scale(self, s: Array, c: Array) -> tuple[Array, BoolArray]:
        a = self.alpha
        d, positive, g = self._ellipsoid(s, c)
        return g, positive & ((1.0 - a) * d + a * c > 0)

    @override
    def _slope(self, s: Array, c: Array) -> tuple[Array, Array]:
        xp = namespace(s, c)
        a = self.alpha
        d, _, g = self._ellipsoid(s, c)
        cos_over_d = c / xp.where(d > 0, d, 1.0)
        return g, g * g * ((1.0 - a) - a * (self.beta - 1.0) * cos_over_d)

    @override
    def _lifted(self, r: Array) -> tuple[Array, Array, BoolArray, tuple[Array, Array, Array]]:
        """``cos θ``, ``g``, validity, and ``(r², m_z, n²)`` for ``h``, at radius ``r``."""
        xp = namespace(r)
        a, b = self.alpha, self.beta
        r2 = r * r
        radicand = 1.0 - ((2.0 * a - 1.0) * b) * r2
        valid = radicand > 0  # outside the image circle the operands below stay finite
        root = xp.sqrt(xp.where(valid, radicand, 1.0))
        mz = (1.0 - (a * a * b) * r2) / (a * root + (1.0 - a))
        n2 = r2 + mz * mz
        n = xp.sqrt(n2)  # > 0: mz = 1 at r = 0
        return mz / n, n, valid, (r2, mz, n2)

    @override
    def _lift(self, r: Array) -> tuple[Array, Array, Array, BoolArray]:
        xp = namespace(r)
        a, b = self.alpha, self.beta
        c, g, valid, (r2, mz, n2) = self._lifted(r)
        # h = n² ((1 − α) − α (β − 1) cos θ / d) with cos θ / d = mz / √(β r² + mz²)
        e2 = b * r2 + mz * mz
        cos_over_d = mz / xp.sqrt(xp.where(e2 > 0, e2, 1.0))
        h = ((1.0 - a) - (a * (b - 1.0)) * cos_over_d) * n2
        return c, g, h, valid

    @override
    def _grid_lift(self, r2: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``_lift``'s formulas in place, from ``r²`` (NumPy; values where valid)."""
        a, b = self.alpha, self.beta
        if not b > 0:  # cos θ / d needs its guard at 90° (d = 0 for β = 0)
            return super()._grid_lift(r2)
        root = r2 * (-(2.0 * a - 1.0) * b)
        root += 1.0
        np.sqrt(root, out=root)
        root *= a
        root += 1.0 - a
        mz = r2 * -(a * a * b)
        mz += 1.0
        mz /= root
        mz2 = mz * mz
        n2 = r2 + mz2
        g = np.sqrt(n2)
        c = mz / g
        if b == 1.0:  # the unified model: no cos θ / d term
            n2 *= 1.0 - a
            return c, g, n2
        # h = n² ((1 − α) − α (β − 1) m_z / √(β r² + m_z²)) (β > 0: the root is positive)
        e = r2 * b
        e += mz2
        np.sqrt(e, out=e)
        np.divide(mz, e, out=e)
        e *= -(a * (b - 1.0))
        e += 1.0 - a
        e *= n2
        return c, g, e
