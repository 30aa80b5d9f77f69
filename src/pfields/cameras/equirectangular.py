"""The equirectangular (longitude–latitude) camera: panoramas and their crops."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import NDArray

from .._checks import check_size
from ._base import BoolArray, Camera, check_intrinsics, check_orientation, set_fields, split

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

    def _project(self, s: NDArray[np.float64]) -> tuple[NDArray[np.float64], BoolArray]:
        sx, sy, sz = split(s)
        horizontal = np.hypot(sx, sz)
        longitude = np.arctan2(sx, sz)
        latitude = np.arctan2(-sy, horizontal)
        valid = (horizontal > 0) | (sy != 0)
        xy = np.stack([self.cx + self.fx * longitude, self.cy - self.fy * latitude], axis=-1)
        return xy, valid

    def _unproject(self, xy: NDArray[np.float64]) -> tuple[NDArray[np.float64], BoolArray]:
        longitude = (xy[..., 0] - self.cx) / self.fx
        latitude = (self.cy - xy[..., 1]) / self.fy
        valid = np.abs(latitude) <= math.pi / 2
        c = np.cos(latitude)
        rays = np.stack([c * np.sin(longitude), -np.sin(latitude), c * np.cos(longitude)], axis=-1)
        return rays, valid

    def _differential(self, s: NDArray[np.float64], t: NDArray[np.float64]) -> NDArray[np.float64]:
        sx, sy, sz = split(s)
        tx, ty, tz = split(t)
        h2 = sx * sx + sz * sz
        horizontal = np.sqrt(h2)
        d_longitude = (sz * tx - sx * tz) / h2
        d_latitude = -ty * horizontal + sy * (sx * tx + sz * tz) / horizontal
        return np.stack([self.fx * d_longitude, -self.fy * d_latitude], axis=-1)

    def _wrap_difference(self, d: NDArray[np.float64]) -> NDArray[np.float64]:
        period = 2 * math.pi * self.fx
        out: NDArray[np.float64] = d.copy()
        out[..., 0] = (d[..., 0] + period / 2) % period - period / 2
        return out
