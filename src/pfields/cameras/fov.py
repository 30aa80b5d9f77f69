"""The FOV camera (Devernay and Faugeras 2001): the ideal fisheye of a field of view ω."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

from .._backend import Array, is_array, namespace
from ._base import BoolArray, override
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

    def _constants(self) -> tuple[Any, Any, Any]:
        """``ω == 0`` (a bool for a number, else an array), and ``ω`` and ``2 tan(ω/2)``.

        Where ``ω = 0`` the pair is that of ``ω = 1`` (safe operands: the pinhole's
        formulas are chosen there, and the field is even in ``ω``, so its derivative at
        ``ω = 0`` is the pinhole branch's, 0).
        """
        omega = self.omega
        if not is_array(omega):
            w = float(omega) if omega != 0 else 1.0
            return omega == 0, w, 2.0 * math.tan(0.5 * w)
        xp = namespace(omega)
        zero = omega == 0
        w = xp.where(zero, 1.0, omega)
        return zero, w, 2.0 * xp.tan(0.5 * w)

    @staticmethod
    def _choose(zero: Array, pinhole: tuple[Any, ...], fov: tuple[Any, ...]) -> tuple[Any, ...]:
        """The pinhole's values where ``ω = 0`` (an array), the FOV model's elsewhere.

        For a number ``ω`` the kernels compute only the branch it takes.
        """
        xp = namespace(zero, *fov)
        return tuple(xp.where(zero, p, f) for p, f in zip(pinhole, fov, strict=True))

    def _g(self, s: Array, c: Array, w: Any, t: Any) -> Array:
        """``g = atan2(t s, c) / (ω s)`` (``t/ω`` on the axis)."""
        xp = namespace(s, c)
        return ratio(xp.atan2(t * s, c), w * s, t / w)

    @override
    def _scale(self, s: Array, c: Array) -> tuple[Array, BoolArray]:
        xp = namespace(s, c)
        zero, w, t = self._constants()
        if zero is True:
            return 1.0 / xp.where(c > 0, c, 1.0), c > 0
        fov = (self._g(s, c, w, t), (s > 0) | (c > 0))
        if zero is False:
            return fov
        pinhole = (1.0 / xp.where(c > 0, c, 1.0), c > 0)
        g, valid = self._choose(zero, pinhole, fov)
        return g, valid

    @override
    def _slope(self, s: Array, c: Array) -> tuple[Array, Array]:
        xp = namespace(s, c)
        zero, w, t = self._constants()
        front = c > 0
        inv = 1.0 / xp.where(front, c, 1.0)
        if zero is True:
            return inv, inv * inv
        g = self._g(s, c, w, t)
        x = t * s * inv  # t tan θ in front
        h = self._h(s, c, g, w, t, front, x, xp.atan(x))
        if zero is False:
            return g, h
        g, h = self._choose(zero, (inv, inv * inv), (g, h))
        return g, h

    @staticmethod
    def _h(
        s: Array, c: Array, g: Array, w: Any, t: Any, front: BoolArray, x: Array, atan_x: Array
    ) -> Array:
        """``h = (ρ' − g cos θ)/sin² θ``.

        In front (``c > 0``) from ``x = t tan θ`` and ``atan x`` in the stable form
        ``(t/ω)/c² · (1/(1 + x²) − t² E(x))``, ``E(x) = (atan x / x − 1/(1 + x²))/x²``
        (its series below ``|x| = _SERIES_BELOW``); behind, directly from
        ``ρ' = (t/ω)/(c² + t² s²)``. Both branches are finite everywhere.
        """
        xp = namespace(s, c, x)
        x2 = x * x
        inv1 = 1.0 / (1.0 + x2)
        small = xp.abs(x) < _SERIES_BELOW
        xs = xp.where(small, 1.0, x)
        e = xp.where(small, series(x2, _E_SERIES), (atan_x / xs - inv1) / (xs * xs))
        cf = xp.where(front, c, 1.0)
        h_front = (t / w) / (cf * cf) * (inv1 - t * t * e)
        slope = (t / w) / (c * c + t * t * (s * s))
        sb = xp.where(front | (s == 0), 1.0, s)
        h_back = (slope - g * c) / (sb * sb)
        return xp.where(front, h_front, h_back)

    @override
    def _lift(self, r: Array) -> tuple[Array, Array, Array, BoolArray]:
        c, g, h, valid = self._lifted(r, slope=True)
        return c, g, h, valid

    @override
    def _lift_ray(self, r: Array) -> tuple[Array, Array, BoolArray]:
        c, g, _, valid = self._lifted(r, slope=False)
        return c, g, valid

    def _lifted(self, r: Array, *, slope: bool) -> tuple[Array, Array, Array, BoolArray]:
        """``cos θ``, ``g``, ``h`` (unless ``slope`` is False: then ``r``) and validity at ``r``."""
        xp = namespace(r)
        zero, w, t = self._constants()

        def pinhole() -> tuple[Array, Array, Array, BoolArray]:
            r2 = r * r
            c0 = 1.0 / xp.sqrt(1.0 + r2)
            return c0, 1.0 / c0, 1.0 + r2 if slope else r, r == r

        if zero is True:
            return pinhole()
        half = (0.5 * w) * r
        valid = half < 0.5 * math.pi
        half = xp.where(valid, half, 0.0)
        # θ = atan2(sin ωr, t cos ωr) from q = tan(ωr/2): (sin θ, cos θ) ∝ (2q, t (1 − q²))
        q = xp.tan(half)
        a = 2.0 * q
        b = t * (1.0 - q * q)
        n = xp.sqrt(a * a + b * b)  # > 0: a = 0 only at q = 0, where b = t
        inv = 1.0 / n
        s, c = a * inv, b * inv
        g = n * ratio(half, q, 1.0) * (1.0 / w)  # r / sin θ
        h = r
        if slope:
            # in front: x = t tan θ = tan ωr and atan x = ωr (no arctangent needed)
            front = b > 0
            x = t * a / xp.where(front, b, 1.0)
            h = self._h(s, c, g, w, t, front, x, 2.0 * half)
        if zero is False:
            return c, g, h, valid
        c, g, h, valid = self._choose(zero, pinhole(), (c, g, h, valid))
        return c, g, h, valid
