"""The division camera (Fitzgibbon 2001): the ray of a pixel divides by ``1 + k1 r²``."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from .._backend import is_array, namespace
from ._base import Array, BoolArray, FloatArray, override
from ._intrinsic import Parameter
from ._lens import SharedLift

__all__ = ["Division"]


@dataclasses.dataclass(frozen=True)
class Division(SharedLift):
    """Division model: pixel ``m`` (normalised, ``r = |m|``) sees the ray ``(m, 1 + k1 r²)``.

    The undistorted point is ``m / (1 + k1 r²)`` (``r_u = r_d / (1 + k1 r_d²)``), so the
    unprojection is closed-form; a ray ``(sin θ · e, cos θ)`` lands at
    ``m = 2 sin θ · e / (cos θ + √(cos² θ − 4 k1 sin² θ))``, the root before the fold.
    COLMAP's ``DIVISION`` (``fx, fy, cx, cy, k``) and ``SIMPLE_DIVISION`` (``f, cx, cy, k``)
    are this model with ``k1 = k``; ``k1 = 0`` is the pinhole.

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    fx, fy : float
        Focal lengths in pixels, ``> 0``.
    cx, cy : float
        Principal point in pixels (pixel centres at ``+0.5``).
    k1 : float, optional
        Distortion coefficient in normalised units (default 0; ``< 0`` barrel).
    roll, pitch : float, optional
        Orientation to gravity in radians.

    Notes
    -----
    The ray's angle ``atan2(r, 1 + k1 r²)`` grows with ``r`` while ``1 − k1 r² > 0``: for
    ``k1 ≤ 0`` every pixel is valid and rays up to ``θ < π`` are imaged (``1 + k1 r² < 0``:
    behind the camera, where COLMAP's ``cam_from_img`` flips the ray); for ``k1 > 0`` the
    image is the disc ``r < 1/√k1`` and rays are valid up to
    ``θ = atan(1 / (2√k1))``. At the fold ``dr/dθ = n²/(1 − k1 r²)`` (``n² = r² + (1 +
    k1 r²)²``) grows without bound, and so does the error of a pixel recomputed from its
    (rounded) ray: next to it (``k1 r² > 1/2``) a pixel is valid only while ``dr/dθ`` stays
    below ``MAX_AMPLIFICATION`` (1e6) times ``max(r, 1)``, a band of relative width
    ``5e-7 (1 + 4 k1)/max(√k1, k1)`` of the fold radius. Every valid pixel's ray then
    projects as valid, back to the pixel within ~1e-9 of ``max(r, 1)`` focal lengths.

    References
    ----------
    A. W. Fitzgibbon, "Simultaneous linear estimation of multiple view geometry and lens
    distortion", CVPR 2001.
    """

    model = "division"
    #: Next to the fold a pixel is valid while the ray-to-pixel derivative ``dr/dθ`` stays
    #: below this many image radii (at least one; see Notes).
    MAX_AMPLIFICATION: ClassVar[float] = 1e6
    parameters = (Parameter("k1", typical=(-0.3, 0.1), starts=(0.0, -0.2, 0.1)),)
    special_cases = ("pinhole",)
    _f32_closed_form = True
    #: With ``k1 < 0`` the rays reach the backward axis, where ``1 + cos θ`` cancels in
    #: float32 (6e-5 rad at ``k1 = −180``, found by the deep fuzz profile): the float32
    #: grid path computes rays beyond 150° in float64.
    _f32_max_angle = math.radians(150)

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    k1: float = 0.0
    roll: float = 0.0
    pitch: float = 0.0

    @classmethod
    def max_vfov(cls, parameters: Mapping[str, Any] | None = None) -> float:
        """``2π`` for ``k1 < 0``, π for ``k1 = 0``, ``2·atan(1/(2√k1))`` for ``k1 > 0``."""
        k = cls.parameter_values(parameters)["k1"]
        if k < 0:
            return 2 * math.pi
        return math.pi if k == 0 else 2 * math.atan(0.5 / math.sqrt(k))

    def _root(self, s: Array, c: Array) -> tuple[Array, Array, BoolArray]:
        """``g`` and ``w = √(c² − 4 k1 s²)`` of unit rays, and where the ray is imaged.

        In front (``c ≥ 0``) ``g = 2/(c + w)``; behind the camera (reached for ``k1 < 0``)
        ``c + w`` cancels and ``g = (w − c)/(−2 k1 s²)``, the same number. Every operand
        is finite also where the ray is not imaged (``w = 1`` there).
        """
        xp = namespace(s, c)
        k = self.k1
        w2 = c * c - (4.0 * k) * (s * s)
        real = w2 > 0
        w = xp.sqrt(xp.where(real, w2, 1.0))
        front_den = c + w
        imaged = real & (front_den > 0)
        g = 2.0 / xp.where(front_den > 0, front_den, 1.0)
        if not is_array(k) and k >= 0:  # nothing behind the camera is imaged
            return g, w, imaged
        back_den = (-2.0 * k) * (s * s)
        back = (c < 0) & (back_den > 0)
        g = xp.where(back, (w - c) / xp.where(back, back_den, 1.0), g)
        return g, w, imaged

    @override
    def _scale(self, s: Array, c: Array) -> tuple[Array, BoolArray]:
        g, _, valid = self._root(s, c)
        return g, valid

    @override
    def _slope(self, s: Array, c: Array) -> tuple[Array, Array]:
        g, w, _ = self._root(s, c)
        return g, 0.5 * g * g * (1.0 + c * (1.0 + 4.0 * self.k1) / w)

    @override
    def _lifted(self, r: Array) -> tuple[Array, Array, BoolArray, tuple[Array, Array, Array]]:
        """``cos θ``, ``g``, validity, and ``(q, n², fold)`` for ``h``, at radius ``r``."""
        xp = namespace(r)
        k = self.k1
        r2 = r * r
        kr2 = k * r2
        q = 1.0 + kr2
        n2 = r2 + q * q
        n = xp.sqrt(n2)  # > 0: q = 0 only at r > 0
        fold = 1.0 - kr2
        if not is_array(k) and k <= 0:  # no fold: every pixel (fold ≥ 1)
            return q / n, n, fold > 0, (q, n2, fold)
        # Before the fold, and, next to it (k1 r² > 1/2), only while the round trip's
        # amplification dr/dθ = n²/fold stays below MAX_AMPLIFICATION radii (at least one):
        # there the ray's rounding moves its pixel by < 1e-9 of its radius, and the
        # projection's test c² − 4 k1 s² = (fold/n)² > 0 cannot fail by rounding. (The
        # second test implies fold > 0; k1 r² < 1/2 implies fold > 1/2.)
        near = fold * (xp.maximum(r, 1.0) * self.MAX_AMPLIFICATION) > n2
        return q / n, n, (kr2 < 0.5) | near, (q, n2, fold)

    @override
    def _lift(self, r: Array) -> tuple[Array, Array, Array, BoolArray]:
        xp = namespace(r)
        c, g, valid, (q, n2, fold) = self._lifted(r)
        k = self.k1
        safe = fold if not is_array(k) and k <= 0 else xp.where(valid, fold, 1.0)
        h = 0.5 * n2 * (1.0 + q * (1.0 + 4.0 * k) / safe)
        return c, g, h, valid

    @override
    def _grid_lift(self, r2: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``_lift``'s formulas in place, from ``r²`` (NumPy; values where valid)."""
        k = self.k1
        q = r2 * k
        fold = 1.0 - q
        q += 1.0
        n2 = q * q
        n2 += r2
        g = np.sqrt(n2)
        c = q / g
        # h = n²/2 · (1 + q (1 + 4 k1)/fold)
        q *= 1.0 + 4.0 * k
        q /= fold
        q += 1.0
        q *= n2
        q *= 0.5
        return c, g, q
