"""The double sphere camera (Usenko, Demmel and Cremers 2018)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from .._backend import namespace
from ._base import Array, BoolArray, FloatArray, override
from ._intrinsic import Parameter
from ._lens import SharedLift

__all__ = ["DoubleSphere"]


@dataclasses.dataclass(frozen=True)
class DoubleSphere(SharedLift):
    """Double sphere: a unit sphere, a second one shifted by ``ξ``, then a pinhole.

    A unit ray ``s`` lands at ``m = (sx, sy) / (α d₂ + (1 − α)(ξ + sz))`` with
    ``d₂ = √(sx² + sy² + (ξ + sz)²)``. ``α = 0`` is the unified spherical camera with the
    same ``ξ`` and focal lengths; ``ξ = α = 0`` the pinhole. Not in COLMAP (Basalt and
    Kalibr's ``ds``).

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    fx, fy : float
        Focal lengths in pixels, ``> 0``.
    cx, cy : float
        Principal point in pixels (pixel centres at ``+0.5``).
    xi : float, optional
        Shift of the second sphere ``ξ ∈ [−0.99, 0.99]`` (default 0; ``ξ = ±1`` are
        degenerate: at −1 the optical axis images at infinity, at 1 every pixel with
        ``m_z < 0`` lifts to the backward axis).
    alpha : float, optional
        ``α ∈ [0, 1]`` (default 0).
    roll, pitch : float, optional
        Orientation to gravity in radians.

    Notes
    -----
    The point ``p = s + ξ e_z`` is imaged by the EUCM with ``β = 1``, so a ray is valid
    where ``α |p| + (1 − α) p_z > 0`` and ``(1 − α)|p| + α p_z > 0``: exactly where the
    image radius still grows with the angle (``max_vfov`` gives the bound in closed form).
    The paper's bound ``sz > −w₂`` with ``w₂ = (w₁ + ξ)/√(2w₁ξ + ξ² + 1)`` agrees with it
    only at ``ξ = 0``; it admits rays beyond the fold for some ``(ξ, α)`` (e.g.
    ``ξ = −0.5, α = 0.9``: 68.6° against the fold's 66.6°). For ``α > 1/2`` the image is
    the disc ``r² < 1/(2α − 1)``. Projection and unprojection are closed-form.

    Pixels ``MAX_RADIUS`` (1000) focal lengths from the principal point or more (and a
    relative 1e-8 inside it, so that every valid pixel's ray projects inside it too) are
    invalid, and so are the rays imaged beyond it: for ``α ≤ 1/2`` the image is unbounded,
    and far out the rays crowd against the model's limit (``cos θ`` within ``~1/r²`` of
    its bound), where every route to the field loses ``~r²`` of its precision (at ``r =
    10⁴`` the grid and pointwise up vectors differed by 2e-9 rad; at 1000, by 2e-11).

    References
    ----------
    V. Usenko, N. Demmel and D. Cremers, "The Double Sphere Camera Model", 3DV 2018.
    """

    model = "double_sphere"
    #: Largest valid normalised image radius ``r = |m|`` (see Notes).
    MAX_RADIUS: ClassVar[float] = 1e3
    #: Pixels are valid below this radius, a hair inside ``MAX_RADIUS``: out there a ray's
    #: rounding moves its image by up to ~1e-10 of the radius, and the ray of every valid
    #: pixel must project inside ``MAX_RADIUS`` (as valid; issue 26).
    _LIFT_RADIUS: ClassVar[float] = MAX_RADIUS * (1.0 - 1e-8)
    parameters = (
        # ξ = −1 is degenerate (the optical axis images at infinity: the fields of the
        # grid, the pointwise and the finite-difference routes disagree near it), so the
        # domain stops at −0.99; calibrated lenses have ξ ≈ −0.35 … 0.
        # ξ = 1 is degenerate too: the lift of every pixel with m_z < 0 is the backward
        # axis (m_z ξ + |m_z| = 0), so the domain stops at 0.99 as well.
        Parameter("xi", low=-0.99, high=0.99, typical=(-0.35, -0.15), starts=(-0.25,)),
        Parameter("alpha", low=0.0, high=1.0, typical=(0.4, 0.7), starts=(0.5,)),
    )
    special_cases = ("pinhole", "unified")
    _f32_closed_form = True

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    xi: float = 0.0
    alpha: float = 0.0
    roll: float = 0.0
    pitch: float = 0.0

    @classmethod
    def max_vfov(cls, parameters: Mapping[str, Any] | None = None) -> float:
        """``2θmax``: ``cos θmax = −ξ(1 − w²) − w√(1 − ξ²(1 − w²))``, ``w = min(α,1−α)/max(α,1−α)``.

        The ray where ``p = s + ξ e_z`` reaches ``p_z = −w |p|``, the fold of the EUCM part;
        or, when the image reaches ``MAX_RADIUS`` before, the ray of the last valid pixel
        (``_LIFT_RADIUS``).
        """
        values = cls.parameter_values(parameters)
        xi, a = values["xi"], values["alpha"]
        w = min(a, 1 - a) / max(a, 1 - a)
        k = 1 - w * w
        c = -xi * k - w * math.sqrt(max(1 - xi * xi * k, 0.0))
        fold = math.acos(max(-1.0, min(1.0, c)))
        # Where the image is unbounded (or wider than MAX_RADIUS), the ray at MAX_RADIUS.
        # Its angle from atan2(sin θ = r/g, cos θ): acos would lose ~1e-4 of π − θ there.
        unit = cls._unit(xi=xi, alpha=a)
        far = cls._LIFT_RADIUS * (1.0 - 1e-12)
        with np.errstate(all="ignore"):
            c_far, g_far, _, ok = unit._lift(np.array([far]))
        if bool(ok[0]):
            fold = min(fold, math.atan2(far / float(g_far[0]), float(c_far[0])))
        return 2 * fold

    @override
    @property
    def _edge_radius(self) -> float:
        return min(super()._edge_radius, self.MAX_RADIUS)

    def _sphere(self, s: Array, c: Array) -> tuple[Array, Array, Array, BoolArray, Array]:
        """``z = ξ + cos θ``, ``d₂``, ``den = α d₂ + (1 − α) z``, ``den > 0`` and ``g``.

        ``d₂ = √(sin² θ + z²) > 0`` (``|ξ| < 1``); ``g = 1/den``, finite everywhere (1
        where ``den`` is not positive).
        """
        xp = namespace(s, c)
        a = self.alpha
        z = self.xi + c
        d = xp.sqrt(s * s + z * z)
        den = a * d + (1.0 - a) * z
        positive = den > 0
        return z, d, den, positive, 1.0 / xp.where(positive, den, 1.0)

    @override
    def _scale(self, s: Array, c: Array) -> tuple[Array, BoolArray]:
        a = self.alpha
        z, d, den, positive, g = self._sphere(s, c)
        inside = s < self.MAX_RADIUS * den  # the image radius s / den below MAX_RADIUS
        return g, positive & ((1.0 - a) * d + a * z > 0) & inside

    @override
    def _slope(self, s: Array, c: Array) -> tuple[Array, Array]:
        a = self.alpha
        _, d, _, _, g = self._sphere(s, c)
        return g, g * g * (1.0 - a + a * self.xi / d)

    @override
    def _lifted(self, r: Array) -> tuple[Array, Array, BoolArray, Array]:
        """``cos θ``, ``g``, validity, and ``q = m_z² + r²`` for ``h``, at radius ``r``."""
        xp = namespace(r)
        a, xi = self.alpha, self.xi
        r2 = r * r
        radicand = 1.0 - (2.0 * a - 1.0) * r2
        inside = radicand > 0  # outside the image circle the operands below stay finite
        valid = inside & (r2 < self._LIFT_RADIUS**2)
        root = xp.sqrt(xp.where(inside, radicand, 1.0))
        mz = (1.0 - (a * a) * r2) / (a * root + (1.0 - a))
        q = mz * mz + r2  # > 0: mz = 1 at r = 0
        k = (mz * xi + xp.sqrt(mz * mz + (1.0 - xi * xi) * r2)) / q  # > 0 for |ξ| < 1
        return k * mz - xi, 1.0 / k, valid, q

    @override
    def _lift(self, r: Array) -> tuple[Array, Array, Array, BoolArray]:
        xp = namespace(r)
        a = self.alpha
        c, g, valid, q = self._lifted(r)
        h = (1.0 - a) + (a * self.xi) * g / xp.sqrt(q)  # αξ/d₂ with d₂ = k √q
        return c, g, h * (g * g), valid

    @override
    def _grid_lift(self, r2: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``_lift``'s formulas in place, from ``r²`` (NumPy; values where valid)."""
        a, xi = self.alpha, self.xi
        root = r2 * -(2.0 * a - 1.0)
        root += 1.0
        np.sqrt(root, out=root)
        root *= a
        root += 1.0 - a
        mz = r2 * -(a * a)
        mz += 1.0
        mz /= root  # m_z
        mz2 = mz * mz
        q = mz2 + r2
        k = r2 * (1.0 - xi * xi)
        k += mz2
        np.sqrt(k, out=k)
        k += mz * xi
        k /= q
        c = k * mz
        c -= xi
        g = np.divide(1.0, k, out=k)
        # h = ((1 − α) + αξ g/√q) g²
        np.sqrt(q, out=q)
        np.divide(g, q, out=q)
        q *= a * xi
        q += 1.0 - a
        q *= g
        q *= g
        return c, g, q
