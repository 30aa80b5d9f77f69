"""A camera seen through a planar homography: what warps make of any camera model."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._checks import check_homography, check_size
from ..errors import InvalidTypeError
from ._base import BoolArray, Camera, set_fields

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
        coordinates, in homogeneous form. It is stored scaled so that the homogeneous
        coordinate is positive at the base image centre; points whose homogeneous
        coordinate is ``≤ 0`` (beyond the line at infinity) are invalid.
    width, height : int
        Size of the warped image in pixels.

    Notes
    -----
    Roll and pitch are the base camera's; :meth:`replace` with ``roll`` or ``pitch``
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
        h = check_homography("homography", self.homography)
        centre = np.array([self.base.width / 2.0, self.base.height / 2.0, 1.0])
        if (h @ centre)[2] < 0:
            h = -h
        h.setflags(write=False)
        inverse = np.linalg.inv(h)
        inverse.setflags(write=False)
        set_fields(
            self,
            homography=h,
            width=check_size("width", self.width),
            height=check_size("height", self.height),
            _inverse=inverse,
        )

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
            changes["base"] = changes.get("base", self.base).replace(**orientation)
        return dataclasses.replace(self, **changes)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Warped):
            return NotImplemented
        return (
            self.base == other.base
            and (self.width, self.height) == (other.width, other.height)
            and bool(np.array_equal(self.homography, other.homography))
        )

    __hash__ = None  # type: ignore[assignment]

    def _parameters(self) -> dict[str, Any]:
        return {
            "base": self.base,
            "homography": self.homography.tolist(),
            "width": self.width,
            "height": self.height,
        }

    @staticmethod
    def _apply(
        h: NDArray[np.float64], xy: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        x, y = xy[..., 0], xy[..., 1]
        u = h[0, 0] * x + h[0, 1] * y + h[0, 2]
        v = h[1, 0] * x + h[1, 1] * y + h[1, 2]
        w = h[2, 0] * x + h[2, 1] * y + h[2, 2]
        return u, v, w, np.stack([u / w, v / w], axis=-1)

    def _project(self, s: NDArray[np.float64]) -> tuple[NDArray[np.float64], BoolArray]:
        xy_base, valid = self.base._project(s)
        _, _, w, xy = self._apply(self.homography, xy_base)
        return xy, valid & (w > 0)

    def _unproject(self, xy: NDArray[np.float64]) -> tuple[NDArray[np.float64], BoolArray]:
        inverse: NDArray[np.float64] = self._inverse  # type: ignore[attr-defined]
        _, _, w, xy_base = self._apply(inverse, xy)
        rays, valid = self.base._unproject(xy_base)
        return rays, valid & (w > 0)

    def _differential(self, s: NDArray[np.float64], t: NDArray[np.float64]) -> NDArray[np.float64]:
        h = self.homography
        xy_base, _ = self.base._project(s)
        d = self.base._differential(s, t)
        u, v, w, _ = self._apply(h, xy_base)
        # Jacobian of (u/w, v/w) with respect to the base pixel (x, y).
        j00 = (h[0, 0] * w - u * h[2, 0]) / (w * w)
        j01 = (h[0, 1] * w - u * h[2, 1]) / (w * w)
        j10 = (h[1, 0] * w - v * h[2, 0]) / (w * w)
        j11 = (h[1, 1] * w - v * h[2, 1]) / (w * w)
        dx, dy = d[..., 0], d[..., 1]
        return np.stack([j00 * dx + j01 * dy, j10 * dx + j11 * dy], axis=-1)

    @property
    def _has_differential(self) -> bool:
        return self.base._has_differential
