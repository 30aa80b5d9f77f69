"""The unified spherical camera model (Mei / Barreto), a common fisheye model."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .._checks import check_finite, check_size
from ..errors import InvalidInputError
from ._base import Array, BoolArray, Camera, check_intrinsics, check_orientation, set_fields

__all__ = ["UnifiedSpherical"]


@dataclasses.dataclass(frozen=True)
class UnifiedSpherical(Camera):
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
    xi : float
        Mirror parameter ``ξ ≥ 0``.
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

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    xi: float
    roll: float = 0.0
    pitch: float = 0.0

    def __post_init__(self) -> None:
        w, h, fx, fy, cx, cy = check_intrinsics(
            self.width, self.height, self.fx, self.fy, self.cx, self.cy
        )
        xi = check_finite("xi", self.xi)
        if xi < 0:
            raise InvalidInputError(f"xi must be ≥ 0; got {xi:g}")
        roll, pitch = check_orientation(self.roll, self.pitch)
        set_fields(
            self, width=w, height=h, fx=fx, fy=fy, cx=cx, cy=cy, xi=xi, roll=roll, pitch=pitch
        )

    @classmethod
    def from_fov(
        cls,
        width: int,
        height: int,
        vfov: float,
        xi: float,
        *,
        roll: float = 0.0,
        pitch: float = 0.0,
        cx: float | None = None,
        cy: float | None = None,
    ) -> UnifiedSpherical:
        """Square-pixel unified camera whose centred vertical field of view is ``vfov``.

        Parameters
        ----------
        width, height : int
            Image size in pixels.
        vfov : float
            Angle in radians between the rays through ``(cx, 0)`` and ``(cx, H)`` of a
            centred camera, in ``(0, 2·θmax)`` where ``θmax`` is the largest angle off the
            axis the model reaches (``acos(−ξ)`` for ``ξ ≤ 1``, ``acos(−1/ξ)`` for ``ξ > 1``).
        xi : float
            ``ξ ≥ 0``.
        roll, pitch : float, optional
            Radians.
        cx, cy : float, optional
            Principal point in pixels; default the image centre.
        """
        h = check_size("height", height)
        w = check_size("width", width)
        v = check_finite("vfov", vfov)
        x = check_finite("xi", xi)
        if x < 0:
            raise InvalidInputError(f"xi must be ≥ 0; got {x:g}")
        theta_max = math.acos(-x) if x <= 1 else math.acos(-1.0 / x)
        if not 0.0 < v < 2 * theta_max:
            raise InvalidInputError(
                f"vfov must lie in (0, {2 * theta_max:.6g}) radians for xi={x:g}; got {v:g}"
            )
        half = v / 2.0
        f = (h / 2.0) * (math.cos(half) + x) / math.sin(half)
        return cls(
            w,
            h,
            f,
            f,
            w / 2.0 if cx is None else cx,
            h / 2.0 if cy is None else cy,
            x,
            roll=roll,
            pitch=pitch,
        )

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
        self, sx: Array, sy: Array, sz: Array, tx: Array, ty: Array, tz: Array
    ) -> tuple[Array, Array]:
        d = sz + self.xi
        inv = 1.0 / (d * d)
        return self.fx * (tx * d - sx * tz) * inv, self.fy * (ty * d - sy * tz) * inv
