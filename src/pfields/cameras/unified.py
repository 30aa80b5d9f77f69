"""The unified spherical camera model (Mei / Barreto), a common fisheye model."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from ._base import Array, BoolArray
from ._intrinsic import IntrinsicCamera, Parameter

__all__ = ["UnifiedSpherical"]


#: Mirror parameters calibration starts from.
_XI_STARTS = (0.0, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0)


@dataclasses.dataclass(frozen=True)
class UnifiedSpherical(IntrinsicCamera):
    """Unified spherical camera: a unit sphere, then a pinhole shifted back by ``ξ``.

    A unit ray ``s`` projects to ``(fx·sx/(sz + ξ) + cx, fy·sy/(sz + ξ) + cy)``.
    ``ξ = 0`` is the pinhole; ``ξ ≈ 1`` a typical fisheye.

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    fx, fy : float
        Generalised focal lengths in pixels, ``> 0``.
    cx, cy : float
        Principal point in pixels (pixel centres at ``+0.5``).
    xi : float, optional
        Mirror parameter ``ξ ≥ 0`` (default 0: the pinhole).
    roll, pitch : float, optional
        Orientation to gravity in radians.

    Notes
    -----
    Unprojection is the closed-form lift: with ``m = ((x − cx)/fx, (y − cy)/fy)`` and
    ``r² = |m|²``, ``λ = (ξ + √(1 + (1 − ξ²) r²)) / (1 + r²)`` and ``s = (λ m, λ − ξ)``.
    A pixel is valid where the square root is real (for ``ξ > 1`` the image is a disc)
    and a ray is valid before the fold: ``sz > −1/ξ`` for ``ξ > 1``, ``sz + ξ > 0``
    otherwise.

    References
    ----------
    C. Mei and P. Rives, "Single View Point Omnidirectional Camera Calibration from
    Planar Grids", ICRA 2007.
    """

    model = "unified"
    parameters = (Parameter("xi", low=0.0, typical=(0.0, 1.0), starts=_XI_STARTS),)
    mirror_symmetric = True
    quarter_turn_symmetric = True
    special_cases = ("pinhole",)

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    xi: float = 0.0
    roll: float = 0.0
    pitch: float = 0.0

    @classmethod
    def max_vfov(cls, parameters: Any = None) -> float:
        """``2·θmax``: ``θmax = acos(−ξ)`` for ``ξ ≤ 1``, ``acos(−1/ξ)`` for ``ξ > 1``."""
        xi = cls.parameter_values({} if parameters is None else parameters)["xi"]
        return 2 * (math.acos(-xi) if xi <= 1 else math.acos(-1.0 / xi))

    @classmethod
    def _focal_for_vfov(cls, height: int, vfov: float, parameters: dict[str, float]) -> float:
        half = vfov / 2.0
        return (height / 2.0) * (math.cos(half) + parameters["xi"]) / math.sin(half)

    def _project_c(self, sx: Array, sy: Array, sz: Array) -> tuple[Array, Array, BoolArray]:
        norm = np.sqrt(sx * sx + sy * sy + sz * sz)
        z = sz / norm
        valid = z > -1.0 / self.xi if self.xi > 1 else z + self.xi > 0
        inv = 1.0 / (sz + self.xi * norm)
        return self.fx * sx * inv + self.cx, self.fy * sy * inv + self.cy, valid

    def _unproject_c(self, x: Array, y: Array) -> tuple[Array, Array, Array, BoolArray]:
        mx = (x - self.cx) * (1.0 / self.fx)
        my = (y - self.cy) * (1.0 / self.fy)
        r2 = mx * mx + my * my
        disc = 1.0 + (1.0 - self.xi * self.xi) * r2
        valid = disc > 0
        lam = (self.xi + np.sqrt(np.where(valid, disc, np.nan))) / (1.0 + r2)
        return lam * mx, lam * my, lam - self.xi, valid

    def _differential_c(
        self, x: Array, y: Array, sx: Array, sy: Array, sz: Array, tx: Array, ty: Array, tz: Array
    ) -> tuple[Array, Array]:
        d = sz + self.xi
        inv = 1.0 / (d * d)
        return self.fx * (tx * d - sx * tz) * inv, self.fy * (ty * d - sy * tz) * inv
