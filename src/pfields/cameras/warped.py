"""A camera seen through a planar homography: what warps make of any camera model."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._checks import check_homography, check_image_size
from ..errors import InvalidTypeError
from ._base import Array, BoolArray, Camera, FloatArray, replace_fields, set_fields
from ._projective import fill_projective

__all__ = ["Warped"]


@dataclasses.dataclass(frozen=True, eq=False)
class Warped(Camera):
    """The image of ``base`` mapped by a homography: ``project = H ∘ base.project``.

    Parameters
    ----------
    base : Camera
        Any camera model (including another ``Warped``).
    homography : array_like, shape (3, 3)
        Maps base pixel coordinates (centres at ``+0.5``) to this camera's pixel
        coordinates, in homogeneous form. Its condition number in image units must be at
        most ``HOMOGRAPHY_CONDITION_LIMIT`` (1e8, [`pfields.limits`][pfields.limits]). It is
        stored normalised: scaled so that ``|H[2, 2]| = 1`` (or its largest entry is ±1
        when ``H[2, 2]`` is nearly 0) and signed so that the centre of the warped image
        comes from a point in front of the map, so ``H`` and ``c·H`` make the same camera
        for every ``c ≠ 0`` (to rounding); base points whose homogeneous coordinate is
        ``≤ 0`` (beyond the line at infinity) are invalid.
    width, height : int
        Size of the warped image in pixels (as for every camera: each in
        ``[1, MAX_SIZE]``, ``width · height ≤ MAX_PIXELS``).

    Notes
    -----
    Roll and pitch are the base camera's; [`replace`][pfields.cameras.warped.Warped.replace] with
    ``roll`` or ``pitch``
    changes them on the base.
    """

    model = "warped"

    base: Camera
    homography: NDArray[np.float64]
    width: int
    height: int

    def __post_init__(self) -> None:
        if not isinstance(self.base, Camera):
            raise InvalidTypeError(f"base must be a pfields camera; got {type(self.base).__name__}")
        width, height = check_image_size(self.width, self.height)
        base_size = (self.base.width, self.base.height)
        h = check_homography("homography", self.homography, (width, height), base_size)
        h.setflags(write=False)
        inverse = np.linalg.inv(h)
        inverse.setflags(write=False)
        set_fields(self, homography=h, width=width, height=height, _inverse=inverse)

    @property
    def roll(self) -> float:
        """Roll of the base camera, radians."""
        return self.base.roll

    @property
    def pitch(self) -> float:
        """Pitch of the base camera, radians."""
        return self.base.pitch

    def replace(self, **changes: Any) -> Camera:
        """Copy with changes; ``roll`` and ``pitch`` are applied to the base camera."""
        orientation = {k: changes.pop(k) for k in ("roll", "pitch") if k in changes}
        if orientation:
            base = changes.get("base", self.base)
            if not isinstance(base, Camera):
                raise InvalidTypeError(f"base must be a pfields camera; got {type(base).__name__}")
            changes["base"] = base.replace(**orientation)
        out: Camera = replace_fields(self, changes)
        return out

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Warped):
            return NotImplemented
        return (
            self.base == other.base
            and (self.width, self.height) == (other.width, other.height)
            and bool(np.array_equal(self.homography, other.homography))
        )

    __hash__ = None  # type: ignore[assignment]

    def _warp(self, matrix: Array, width: int, height: int) -> Warped:
        # A homography of a Warped camera composes with its own.
        return Warped(self.base, matrix @ self.homography, width, height)

    def _parameters(self) -> dict[str, Any]:
        return {
            "base": self.base,
            "homography": self.homography.tolist(),
            "width": self.width,
            "height": self.height,
        }

    @staticmethod
    def _apply(h: Array, x: Array, y: Array) -> tuple[Array, Array, Array]:
        """Homogeneous image ``(u, v, w)`` of pixels ``(x, y)`` under ``h``."""
        u = h[0, 0] * x + h[0, 1] * y + h[0, 2]
        v = h[1, 0] * x + h[1, 1] * y + h[1, 2]
        w = h[2, 0] * x + h[2, 1] * y + h[2, 2]
        return u, v, w

    def _project_c(self, sx: Array, sy: Array, sz: Array) -> tuple[Array, Array, BoolArray]:
        xb, yb, valid = self.base._project_c(sx, sy, sz)
        u, v, w = self._apply(self.homography, xb, yb)
        inv = 1.0 / w
        return u * inv, v * inv, valid & (w > 0)

    def _unproject_c(self, x: Array, y: Array) -> tuple[Array, Array, Array, BoolArray]:
        inverse: Array = self._inverse  # type: ignore[attr-defined]
        u, v, w = self._apply(inverse, x, y)
        inv = 1.0 / w
        rx, ry, rz, valid = self.base._unproject_c(u * inv, v * inv)
        return rx, ry, rz, valid & (w > 0)

    def _base_pixel(self, x: Array, y: Array) -> tuple[Array, Array, Array]:
        """The base pixel under ``(x, y)`` and the homogeneous scale ``w`` of its image."""
        inverse: Array = self._inverse  # type: ignore[attr-defined]
        u, v, w_inv = self._apply(inverse, x, y)
        inv = 1.0 / w_inv
        return u * inv, v * inv, inv

    def _project_near_c(
        self, x: Array, y: Array, sx: Array, sy: Array, sz: Array
    ) -> tuple[Array, Array, BoolArray]:
        xr, yr, _ = self._base_pixel(x, y)
        xb, yb, valid = self.base._project_near_c(xr, yr, sx, sy, sz)
        u, v, w = self._apply(self.homography, xb, yb)
        inv = 1.0 / w
        return u * inv, v * inv, valid & (w > 0)

    def _differential_c(
        self, x: Array, y: Array, sx: Array, sy: Array, sz: Array, tx: Array, ty: Array, tz: Array
    ) -> tuple[Array, Array]:
        # The Jacobian of the homography at the base pixel b = H⁻¹(x, y), applied to the
        # base derivative: J d = (H[:2, :2] d − (x, y) · (H[2, :2] · d)) / w with
        # w = H[2] · (b, 1). Evaluated at the pixel itself, not at a re-projection of s,
        # which for a periodic base (equirectangular) may be another representative.
        h = self.homography
        xb, yb, w = self._base_pixel(x, y)
        dx, dy = self.base._differential_c(xb, yb, sx, sy, sz, tx, ty, tz)
        dw = h[2, 0] * dx + h[2, 1] * dy
        inv = 1.0 / w
        return (
            (h[0, 0] * dx + h[0, 1] * dy - x * dw) * inv,
            (h[1, 0] * dx + h[1, 1] * dy - y * dw) * inv,
        )

    @property
    def _has_differential(self) -> bool:
        return self.base._has_differential

    def _ray_matrix(self) -> NDArray[np.float64] | None:
        # The base pixel of (x, y) is H⁻¹ p̃ (valid where its w > 0): a base whose every
        # pixel is valid with ray N_b (x, y, 1) — last row (0, 0, 1) — makes this camera
        # projective with N = N_b H⁻¹, whose last row is that of H⁻¹ exactly.
        base = self.base._ray_matrix()
        if base is None or not np.array_equal(base[2], [0.0, 0.0, 1.0]):
            return None
        inverse: Array = self._inverse  # type: ignore[attr-defined]
        rays: NDArray[np.float64] = base @ inverse
        return rays

    def _fill_grid(
        self, up: FloatArray, latitude: FloatArray, valid: BoolArray
    ) -> bool | NDArray[np.intp]:
        """A homography of a projective base (a pinhole) is projective: its separable field.

        See ``pfields.cameras._projective``: the up vector points to the vertical vanishing
        point ``H K a`` (per-column and per-row terms), the latitude comes from the ray
        ``K⁻¹ H⁻¹ p̃``. Other bases, and homographies whose line at infinity comes near
        the image, take the generic route.
        """
        rays = self._ray_matrix()
        if rays is None:
            return False
        return fill_projective(rays, self.up_direction, up, latitude, valid)
