"""The equirectangular (longitude–latitude) camera: panoramas and their crops."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from .._checks import check_size
from ..conventions import ZENITH_TOLERANCE
from ._base import Array, BoolArray, FloatArray
from ._intrinsic import IntrinsicCamera

__all__ = ["Equirectangular"]

#: Pixels per block of the grid field.
_BLOCK = 1 << 14


@dataclasses.dataclass(frozen=True)
class Equirectangular(IntrinsicCamera):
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
    ``λ ∓ 2π``. A pixel is valid where ``|θ| ≤ π/2``. Flips, crops and resizes keep the
    model; a quarter turn does not (it becomes a [`Warped`][pfields.cameras.Warped]). A
    field does not determine ``cx`` (a shift of it is a turn about the vertical axis), so
    calibration holds it fixed.
    """

    model = "equirectangular"
    mirror_symmetric = True
    gauge_parameters = frozenset({"cx"})

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    roll: float = 0.0
    pitch: float = 0.0

    @classmethod
    def max_vfov(cls, parameters: Any = None) -> float:
        """π: the latitude span of a whole panorama."""
        return math.pi

    @classmethod
    def _focal_for_vfov(cls, height: int, vfov: float, parameters: dict[str, float]) -> float:
        return height / vfov

    @classmethod
    def sample(
        cls,
        width: int,
        height: int,
        *,
        vfov: float,
        roll: float,
        pitch: float,
        cx: float,
        cy: float,
        **parameters: float,
    ) -> Equirectangular:
        """A view spanning ``vfov`` vertically with square pixels and at most 360° across.

        The focal is ``max(H / vfov, (W/2 + |cx − W/2|)/π)``: pixels beyond ±180° of
        longitude would repeat directions.
        """
        camera = cls.from_fov(
            width, height, vfov, roll=roll, pitch=pitch, cx=cx, cy=cy, **parameters
        )
        across = (camera.width / 2 + abs(camera.cx - camera.width / 2)) / math.pi * (1 + 1e-9)
        if camera.fx >= across:
            return camera
        return camera.replace(fx=across, fy=across)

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
        self, x: Array, y: Array, sx: Array, sy: Array, sz: Array, tx: Array, ty: Array, tz: Array
    ) -> tuple[Array, Array]:
        h2 = sx * sx + sz * sz
        horizontal = np.sqrt(h2)
        d_longitude = (sz * tx - sx * tz) / h2
        d_latitude = sy * (sx * tx + sz * tz) / horizontal - ty * horizontal
        return self.fx * d_longitude, -self.fy * d_latitude

    def _project_near_c(
        self, x: Array, y: Array, sx: Array, sy: Array, sz: Array
    ) -> tuple[Array, Array, BoolArray]:
        px, py, valid = self._project_c(sx, sy, sz)
        period = 2 * math.pi * self.fx
        return px + period * np.round((x - px) / period), py, valid

    def _fill_grid(self, up: FloatArray, latitude: FloatArray, valid: BoolArray) -> bool:
        """Separable closed form of the equirectangular field, into preallocated outputs.

        With the longitude ``λ`` per column and the latitude ``θ`` per row,
        ``A = ax sin λ + az cos λ`` and ``B = ax cos λ − az sin λ`` per column and
        ``E = A sin θ + ay cos θ``, the field is ``sin φ = A cos θ − ay sin θ``,
        ``‖r × a‖ = √(B² + E²)`` and ``u ∝ (fx B, fy E cos θ)``: in the orthonormal frame
        ``(r, e_λ, e_θ)`` of each pixel, ``a·e_λ = B`` (per column) and ``a·e_θ = −E``.
        Computed in float64 (``E`` cancels near the zenith), stored in the outputs' dtype.
        """
        h, w = self.height, self.width
        ax, ay, az = (float(v) for v in self.up_direction)
        lon = (np.arange(w, dtype=np.float64) + 0.5 - self.cx) / self.fx
        lat_row = (self.cy - (np.arange(h, dtype=np.float64) + 0.5)) / self.fy
        rows_ok = np.abs(lat_row) <= math.pi / 2
        sin_l, cos_l = np.sin(lon), np.cos(lon)
        a_col = (ax * sin_l + az * cos_l)[None, :]
        b_col = (ax * cos_l - az * sin_l)[None, :]
        b2_col = b_col * b_col
        ux_col = self.fx * b_col
        ux2_col = ux_col * ux_col
        sin_t, cos_t = np.sin(lat_row)[:, None], np.cos(lat_row)[:, None]
        rows = max(1, _BLOCK // w)
        with np.errstate(all="ignore"):
            for i0 in range(0, h, rows):
                i1 = min(h, i0 + rows)
                s_t, c_t = sin_t[i0:i1], cos_t[i0:i1]
                dot = c_t * a_col - ay * s_t  # sin φ
                e = s_t * a_col + ay * c_t
                sine = np.sqrt(e * e + b2_col)  # ‖r × a‖
                valid[i0:i1] = sine > ZENITH_TOLERANCE
                latitude[i0:i1] = np.arctan2(dot, sine)
                e *= self.fy * c_t  # fy E cos θ
                inv = 1.0 / np.sqrt(e * e + ux2_col)
                up[i0:i1, :, 0] = ux_col * inv
                up[i0:i1, :, 1] = e * inv
        valid &= rows_ok[:, None]
        invalid = ~valid
        if invalid.any():
            up[invalid] = np.nan
            latitude[invalid] = np.nan
        return True
