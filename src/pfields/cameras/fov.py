"""The FOV camera (Devernay and Faugeras 2001): the ideal fisheye of a field of view ω."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ._base import Array, BoolArray
from ._intrinsic import Parameter
from ._lens import RadialLens
from ._math import ratio, series

__all__ = ["FieldOfView"]

#: Below this ``|x|`` the series of ``(atan x / x − 1/(1 + x²))/x²`` replaces the formula.
_SERIES_BELOW = 0.05
#: Its Taylor coefficients in ``x²`` (through ``x¹²``).
_E_SERIES = (2 / 3, -4 / 5, 6 / 7, -8 / 9, 10 / 11, -12 / 13, 14 / 15)


@dataclasses.dataclass(frozen=True)
class FieldOfView(RadialLens):
    """FOV model: ``r_d = atan(2 r_u tan(ω/2)) / ω`` of the undistorted radius ``r_u``.

    A unit ray at ``θ`` off the axis, azimuth ``e``, lands at
    ``(fx, fy)·ρ(θ)·e + (cx, cy)`` with ``ρ(θ) = atan2(2 tan(ω/2) sin θ, cos θ) / ω`` — for
    rays in front of the camera ``r_u = tan θ`` and this is the formula above. COLMAP's
    ``FOV`` (``fx, fy, cx, cy, omega``) is this model; ``ω = 0`` is the pinhole.

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    fx, fy : float
        Focal lengths in pixels, ``> 0`` (the central scale is ``2 tan(ω/2)/ω`` times
        larger).
    cx, cy : float
        Principal point in pixels (pixel centres at ``+0.5``).
    omega : float, optional
        ``ω ∈ [0, 3]`` radians (default 0: the pinhole).
    roll, pitch : float, optional
        Orientation to gravity in radians.

    Notes
    -----
    ``ρ`` is even in ``ω``: at ``ω = 0`` a field does not determine ``ω`` to first order
    (its ``typical`` range starts at 0.3). ``ρ`` increases on the whole of ``[0, π)``
    (``ρ' = 2 tan(ω/2) / (ω (cos² θ + 4 tan²(ω/2) sin² θ))``), so for ``ω > 0`` every ray
    but the backward axis is imaged,
    and the pixels with ``r < π/ω`` are valid: ``θ = atan2(sin ωr, 2 tan(ω/2) cos ωr)``.
    COLMAP's formulas stop at 90° (its ``cam_from_img`` flips the rays of
    ``ωr > π/2``) and use second-order series for ``ω < 0.01`` and within ``r < 0.01``
    of the centre (errors ~1e-8 there); these are exact.

    References
    ----------
    F. Devernay and O. Faugeras, "Straight lines have to be straight", Machine Vision and
    Applications, 2001.
    """

    model = "fov"
    parameters = (Parameter("omega", low=0.0, high=3.0, typical=(0.3, 1.2), starts=(0.5, 0.9)),)
    special_cases = ("pinhole",)
    #: Toward the backward axis ``g`` grows like ``1/sin θ`` and the up vector's two terms
    #: cancel: the float32 grid path computes rays beyond 150° in float64.
    _f32_max_angle = math.radians(150)

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    omega: float = 0.0
    roll: float = 0.0
    pitch: float = 0.0

    @classmethod
    def max_vfov(cls, parameters: Mapping[str, Any] | None = None) -> float:
        """``2π`` for ``ω > 0`` (every ray but the backward axis), π for the pinhole."""
        omega = cls.parameter_values(parameters)["omega"]
        return 2 * math.pi if omega > 0 else math.pi

    @property
    def _tan2(self) -> float:
        """``2 tan(ω/2)``."""
        return 2.0 * math.tan(0.5 * self.omega)

    def _scale(self, s: Array, c: Array) -> tuple[Array, BoolArray]:
        if self.omega == 0:
            return 1.0 / c, c > 0
        t, w = self._tan2, self.omega
        g = ratio(np.arctan2(t * s, c), w * s, (t / w) / c)
        return g, (s > 0) | (c > 0)

    def _slope(self, s: Array, c: Array) -> tuple[Array, Array]:
        if self.omega == 0:
            return 1.0 / c, 1.0 / (c * c)
        t, w = self._tan2, self.omega
        g = ratio(np.arctan2(t * s, c), w * s, (t / w) / c)
        return g, self._h(s, c, g)

    def _h(self, s: Array, c: Array, g: Array) -> Array:
        """``h = (ρ' − g cos θ)/sin² θ``, from its stable form in front of the camera."""
        t, w = self._tan2, self.omega
        front = c > 0
        with np.errstate(all="ignore"):
            x = t * s / c
            x2 = x * x
            e = (np.arctan(x) / x - 1.0 / (1.0 + x2)) / x2
            small = np.abs(x) < _SERIES_BELOW
            if small.any():
                e[small] = series(x2[small], _E_SERIES)
            h = (t / w) / (c * c) * (1.0 / (1.0 + x2) - t * t * e)
            if not front.all():
                slope = (t / w) / (c * c + t * t * s * s)
                h = np.where(front, h, (slope - g * c) / (s * s))
        return h

    def _lift(self, r: Array) -> tuple[Array, Array, Array, BoolArray]:
        if self.omega == 0:
            c = 1.0 / np.sqrt(1.0 + r * r)
            return c, 1.0 / c, 1.0 / (c * c), np.ones(r.shape, dtype=bool)
        t, w = self._tan2, self.omega
        half = (0.5 * w) * r
        valid = half < 0.5 * math.pi
        # θ = atan2(sin ωr, t cos ωr) from q = tan(ωr/2): (sin θ, cos θ) ∝ (2q, t (1 − q²))
        q = np.tan(half)
        a = 2.0 * q
        b = t * (1.0 - q * q)
        n = np.sqrt(a * a + b * b)
        inv = 1.0 / n
        s, c = a * inv, b * inv
        g = n * ratio(half, q, 1.0) * (1.0 / w)  # r / sin θ
        if not (c > 0).all():
            return c, g, self._h(s, c, g), valid
        # in front: x = t tan θ = tan ωr and atan x = ωr, so E(x) needs no arctangent
        x = t * a / b
        x2 = x * x
        inv1 = 1.0 / (1.0 + x2)
        with np.errstate(all="ignore"):
            e = ((2.0 * half) / x - inv1) / x2
        small = np.abs(x) < _SERIES_BELOW
        if small.any():
            e[small] = series(x2[small], _E_SERIES)
        h = (inv1 - t * t * e) * ((t / w) / (c * c))
        return c, g, h, valid
