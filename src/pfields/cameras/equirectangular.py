"""The equirectangular (longitude–latitude) camera: panoramas and their crops."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .._checks import check_size
from ._base import Array, BoolArray, Camera, check_intrinsics, check_orientation, set_fields

__all__ = ["Equirectangular"]


@dataclasses.dataclass(frozen=True)
class Equirectangular(Camera):
    """Equirectangular camera: pixel position linear in longitude and latitude.

    A unit ray ``s`` (camera frame) has longitude ``λ = atan2(sx, sz)`` and latitude
    ``θ = asin(−sy)``; it lands at ``(cx + fx·λ, cy − fy·θ)``.

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    fx, fy : float
        Pixels per radian of longitude and latitude, ``> 0``.
    cx, cy : float
        Pixel position of longitude 0, latitude 0 (the optical axis).
    roll, pitch : float, optional
        Orientation of the camera frame to gravity in radians. A level panorama
        (``roll = pitch = 0``) has its latitude equal to the field's latitude.

    Notes
    -----
    Longitude is periodic: pixels with ``|λ| > π`` look in the same direction as
    ``λ ∓ 2π``. A pixel is valid where ``|θ| ≤ π/2``.
    """

    model = "equirectangular"

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    roll: float = 0.0
    pitch: float = 0.0

    def __post_init__(self) -> None:
        w, h, fx, fy, cx, cy = check_intrinsics(
            self.width, self.height, self.fx, self.fy, self.cx, self.cy
        )
        roll, pitch = check_orientation(self.roll, self.pitch)
        set_fields(self, width=w, height=h, fx=fx, fy=fy, cx=cx, cy=cy, roll=roll, pitch=pitch)

    @classmethod
    def panorama(
        cls, width: int, height: int, *, roll: float = 0.0, pitch: float = 0.0
    ) -> Equirectangular:
        """A full 360° × 180° panorama: ``fx = W/2π``, ``fy = H/π``, centre ``(W/2, H/2)``.

        Parameters
        ----------
        width, height : int
            Image size in pixels (usually ``width = 2·height``).
        roll, pitch : float, optional
            Radians.
        """
        w = check_size("width", width)
        h = check_size("height", height)
        return cls(w, h, w / (2 * math.pi), h / math.pi, w / 2.0, h / 2.0, roll=roll, pitch=pitch)

    def _project_c(self, sx: Array, sy: Array, sz: Array) -> tuple[Array, Array, BoolArray]:
        horizontal = np.sqrt(sx * sx + sz * sz)
        longitude = np.arctan2(sx, sz)
        latitude = np.arctan2(-sy, horizontal)
        valid = (horizontal > 0) | (sy != 0)
        return self.cx + self.fx * longitude, self.cy - self.fy * latitude, valid

    def _unproject_c(self, x: Array, y: Array) -> tuple[Array, Array, Array, BoolArray]:
        longitude = (x - self.cx) * (1.0 / self.fx)
        latitude = (self.cy - y) * (1.0 / self.fy)
        valid = np.abs(latitude) <= math.pi / 2
        c = np.cos(latitude)
        return c * np.sin(longitude), -np.sin(latitude), c * np.cos(longitude), valid

    def _differential_c(
        self, sx: Array, sy: Array, sz: Array, tx: Array, ty: Array, tz: Array
    ) -> tuple[Array, Array]:
        h2 = sx * sx + sz * sz
        horizontal = np.sqrt(h2)
        d_longitude = (sz * tx - sx * tz) / h2
        d_latitude = sy * (sx * tx + sz * tz) / horizontal - ty * horizontal
        return self.fx * d_longitude, -self.fy * d_latitude

    def _wrap_c(self, dx: Array, dy: Array) -> tuple[Array, Array]:
        period = 2 * math.pi * self.fx
        return (dx + period / 2) % period - period / 2, dy
