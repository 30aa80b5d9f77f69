"""The equirectangular (longitude–latitude) camera: panoramas and their crops."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._backend import NUMPY, namespace
from .._checks import check_size
from .._fastmath import atan2
from ._base import Array, BoolArray, FloatArray, override
from ._grid import BLOCK, pixels_around, row_blocks, working_dtype
from ._intrinsic import IntrinsicCamera
from ._math import norm2

__all__ = ["Equirectangular"]

#: Rows this close (rad) to latitude ±π/2 are left to the generic kernel by the grid path.
_POLE_ROWS = 1e-6
#: The grid path handles views spanning at most this many turns of longitude.
_MAX_TURNS = 64
#: Rounding slack of a pole's pixel, in units of the dtype's ε (``_latitude``).
_POLE_SLACK = 8.0


def _latitude(xp: Any, y: Array, cy: Any, fy: Any) -> tuple[Array, BoolArray]:
    """The latitude ``(cy − y)/fy`` of pixel rows ``y``, clamped to ``[−π/2, π/2]``, and valid.

    A row is valid where ``|θ| ≤ π/2`` up to the rounding of the projection that put a
    pole there (``cy − fy·(±π/2)``) and of this division: ``_POLE_SLACK`` ε (the dtype's)
    times ``π/2 + (|y| + |cy|)/fy``. So the pixel of the straight-up and straight-down
    rays unprojects (to the pole) whatever ``cy`` and ``fy``.
    """
    latitude = (cy - y) * (1.0 / fy)
    eps = float(xp.finfo(latitude.dtype).eps) if hasattr(latitude, "dtype") else 2.0**-52
    slack = _POLE_SLACK * eps * (math.pi / 2 + (xp.abs(y) + abs(cy)) * (1.0 / fy))
    valid = xp.abs(latitude) <= math.pi / 2 + slack
    return xp.clip(latitude, -math.pi / 2, math.pi / 2), valid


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

    @override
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

    @override
    def _project_c(self, sx: Array, sy: Array, sz: Array) -> tuple[Array, Array, BoolArray]:
        xp = namespace(sx, sy, sz)
        horizontal = norm2(sx, sz)
        # Straight up or down (no horizontal part): longitude 0 by convention; safe
        # operands keep atan2's gradient finite there.
        level = horizontal > 0
        longitude = xp.atan2(xp.where(level, sx, 0.0), xp.where(level, sz, 1.0))
        valid = level | (sy != 0)
        latitude = xp.atan2(-sy, xp.where(valid, horizontal, 1.0))
        return self.cx + self.fx * longitude, self.cy - self.fy * latitude, valid

    @override
    def _unproject_c(self, x: Array, y: Array) -> tuple[Array, Array, Array, BoolArray]:
        xp = namespace(x, y)
        longitude = (x - self.cx) * (1.0 / self.fx)
        latitude, valid = _latitude(xp, y, self.cy, self.fy)
        c = xp.cos(latitude)
        return c * xp.sin(longitude), -xp.sin(latitude), c * xp.cos(longitude), valid

    @override
    def _differential_c(
        self, x: Array, y: Array, sx: Array, sy: Array, sz: Array, tx: Array, ty: Array, tz: Array
    ) -> tuple[Array, Array]:
        # Undefined on the model's poles (no horizontal part): NaN there, so that the field
        # marks those pixels invalid (safe operands keep the gradients finite).
        xp = namespace(sx, sy, sz)
        h2 = sx * sx + sz * sz
        level = h2 > 0
        safe = xp.where(level, h2, 1.0)
        horizontal = xp.sqrt(safe)
        d_longitude = (sz * tx - sx * tz) / safe
        d_latitude = sy * (sx * tx + sz * tz) / horizontal - ty * horizontal
        return (
            xp.where(level, self.fx * d_longitude, xp.nan),
            xp.where(level, -self.fy * d_latitude, xp.nan),
        )

    @override
    def _project_near_c(
        self, x: Array, y: Array, sx: Array, sy: Array, sz: Array
    ) -> tuple[Array, Array, BoolArray]:
        xp = namespace(x, sx)
        px, py, valid = self._project_c(sx, sy, sz)
        period = 2 * math.pi * self.fx
        return px + period * xp.round((x - px) / period), py, valid

    @override
    def _fill_grid(
        self, up: FloatArray, latitude: FloatArray, valid: BoolArray
    ) -> NDArray[np.intp] | None:
        """Separable closed form of the equirectangular field, in the outputs' dtype.

        With the longitude ``λ`` per column, the latitude ``θ`` per row and the zenith at
        ``(λa, θa)`` (``cos θa = |a_xz|``), let ``Δ = λ − λa``, ``A = cos θa cos Δ`` and
        ``B = −cos θa sin Δ`` (per column). Then ``sin φ = A cos θ + sin θa sin θ``,
        ``‖r × a‖ = √(B² + E²)`` and ``u ∝ (fx B, fy E cos θ)`` with
        ``E = A sin θ − sin θa cos θ``: in the frame ``(r, e_λ, e_θ)`` of each pixel,
        ``a·e_λ = B`` and ``a·e_θ = −E``. ``E`` is written so that nothing cancels next
        to the poles: ``sin(θ − θa) − 2 cos θa sin²(Δ/2) sin θ`` in the columns facing the
        zenith (``cos Δ ≥ 0``) and ``−sin(θ + θa) + 2 cos θa cos²(Δ/2) sin θ`` in those
        facing the nadir — a per-row plus a per-column × per-row term, accurate to a few
        ε of the dtype relative to its size. The pixels around the images of the zenith
        and the nadir, and rows within ``_POLE_ROWS`` rad of the model's own poles (where
        a level camera's whole row looks at the zenith), are left to the generic kernel.
        Float32 fields are within 1e-6 rad of float64; cameras with
        ``max(fx/fy, fy/fx) > MAX_ASPECT`` are computed in float64 (``E``'s absolute error
        is scaled by ``fy/fx`` in the up vector).
        """
        h, w = self.height, self.width
        dt = working_dtype(up.dtype, self.fx, self.fy)
        ax, ay, az = (float(v) for v in self.up_direction)
        lon = (np.arange(w, dtype=np.float64) + 0.5 - self.cx) * (1.0 / self.fx)
        lat_row, rows_ok = _latitude(NUMPY, np.arange(h, dtype=np.float64) + 0.5, self.cy, self.fy)
        ca = math.hypot(ax, az)
        zenith_lat, zenith_lon = math.atan2(-ay, ca), math.atan2(ax, az)
        delta = lon - zenith_lon
        facing = np.cos(delta) >= 0  # columns facing the zenith
        left = self._pole_pixels(zenith_lon, zenith_lat)
        if left is None:
            return None
        sin_t, cos_t = np.sin(lat_row), np.cos(lat_row)

        def col(v: NDArray[np.float64]) -> FloatArray:
            return v.astype(dt)[None, :]

        def row(v: NDArray[np.float64]) -> FloatArray:
            return v.astype(dt)[:, None]

        a_c = col(ca * np.cos(delta))
        b = -ca * np.sin(delta)
        ux = self.fx * b
        ux_c, ux2_c, b2_c = col(ux), col(ux * ux), col(b * b)
        k_c = col(
            np.where(facing, -2.0 * ca * np.sin(delta / 2) ** 2, 2.0 * ca * np.cos(delta / 2) ** 2)
        )
        e_zenith, e_nadir = row(np.sin(lat_row - zenith_lat)), row(-np.sin(lat_row + zenith_lat))
        s_r, c_r, t_r = row(sin_t), row(cos_t), row(-ay * sin_t)
        uy = self.fy * cos_t
        uy_r, uy2_r = row(uy), row(uy * uy)
        edges = np.flatnonzero(np.diff(facing)) + 1
        runs = [
            (int(j0), int(j1), e_zenith if facing[j0] else e_nadir)
            for j0, j1 in zip(np.r_[0, edges], np.r_[edges, w], strict=True)
        ]
        rows = min(h, max(1, BLOCK // w))
        ef, t2f, t3f = (np.empty((rows, w), dtype=dt) for _ in range(3))
        with np.errstate(all="ignore"):
            for i0, i1 in row_blocks(h, w):
                n = i1 - i0
                e, t2, t3 = ef[:n], t2f[:n], t3f[:n]
                lat = latitude[i0:i1]
                for j0, j1, e_row in runs:
                    np.multiply(k_c[:, j0:j1], s_r[i0:i1], out=e[:, j0:j1])
                    e[:, j0:j1] += e_row[i0:i1]
                np.multiply(e, e, out=t2)
                np.add(t2, b2_c, out=t3)
                np.sqrt(t3, out=t3)  # ‖r × a‖
                np.multiply(c_r[i0:i1], a_c, out=lat)
                lat += t_r[i0:i1]  # sin φ
                atan2(lat, t3, lat, x_nonnegative=True)  # t3 = ‖r × a‖ ≥ +0
                t2 *= uy2_r[i0:i1]
                t2 += ux2_c
                np.sqrt(t2, out=t2)
                np.divide(ux_c, t2, out=up[i0:i1, :, 0])
                e *= uy_r[i0:i1]
                np.divide(e, t2, out=up[i0:i1, :, 1])
        valid[...] = rows_ok[:, None]
        if not rows_ok.all():
            up[~rows_ok] = np.nan
            latitude[~rows_ok] = np.nan
        near = np.flatnonzero(rows_ok & (np.abs(lat_row) > math.pi / 2 - _POLE_ROWS))
        if near.size:
            left = np.concatenate([left, (near[:, None] * w + np.arange(w)).ravel()])
        return left

    def _pole_pixels(self, zenith_lon: float, zenith_lat: float) -> NDArray[np.intp] | None:
        """The pixels around every image of the zenith and the nadir (None: too many)."""
        w, h = self.width, self.height
        points = []
        for lon, lat in ((zenith_lon, zenith_lat), (zenith_lon + math.pi, -zenith_lat)):
            # Longitudes repeat every 2π: every representative whose pixel may be in view.
            k0 = math.floor(((-1.0 - self.cx) / self.fx - lon) / (2 * math.pi))
            k1 = math.ceil(((w + 1.0 - self.cx) / self.fx - lon) / (2 * math.pi))
            if k1 - k0 > _MAX_TURNS:
                return None
            y = self.cy - self.fy * lat
            points += [(self.cx + self.fx * (lon + 2 * math.pi * k), y) for k in range(k0, k1 + 1)]
        return pixels_around(points, w, h)
