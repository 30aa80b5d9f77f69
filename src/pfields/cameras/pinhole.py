"""The pinhole camera with a (possibly shifted) principal point."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import NDArray

from .._checks import check_angle, check_finite, check_size
from ..errors import InvalidInputError
from ._base import Array, BoolArray, Camera, check_intrinsics, check_orientation, set_fields

__all__ = ["Pinhole"]


@dataclasses.dataclass(frozen=True)
class Pinhole(Camera):
    """Pinhole camera: ``x = fx·sx/sz + cx``, ``y = fy·sy/sz + cy``.

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    fx, fy : float
        Focal lengths in pixels, ``> 0``.
    cx, cy : float
        Principal point in pixels (pixel centres at ``+0.5``; centred is ``(W/2, H/2)``).
        It may lie outside the image (crops).
    roll, pitch : float, optional
        Orientation to gravity in radians (see :mod:`pfields.conventions`).

    Examples
    --------
    >>> import pfields as pf
    >>> cam = pf.Pinhole.from_degrees(640, 480, vfov_deg=60, pitch_deg=10)
    >>> round(cam.fy, 3)
    415.692
    """

    model = "pinhole"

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
    def from_fov(
        cls,
        width: int,
        height: int,
        vfov: float,
        *,
        roll: float = 0.0,
        pitch: float = 0.0,
        cx: float | None = None,
        cy: float | None = None,
    ) -> Pinhole:
        """Square-pixel pinhole from its vertical field of view.

        Parameters
        ----------
        width, height : int
            Image size in pixels.
        vfov : float
            Vertical field of view in radians, in ``(0, π)``: ``fy = H / (2 tan(vfov/2))``.
        roll, pitch : float, optional
            Radians.
        cx, cy : float, optional
            Principal point in pixels; default the image centre ``(W/2, H/2)``.
        """
        h = check_size("height", height)
        w = check_size("width", width)
        v = check_finite("vfov", vfov)
        if not 0.0 < v < math.pi:
            hint = ""
            if 0.0 < v < 180.0:
                hint = f" — did you mean Pinhole.from_degrees(vfov_deg={v:g})?"
            raise InvalidInputError(f"vfov must lie in (0, π) radians; got {v:g}{hint}")
        f = h / (2.0 * math.tan(v / 2.0))
        return cls(
            w,
            h,
            f,
            f,
            w / 2.0 if cx is None else cx,
            h / 2.0 if cy is None else cy,
            roll=roll,
            pitch=pitch,
        )

    @classmethod
    def from_degrees(
        cls,
        width: int,
        height: int,
        *,
        vfov_deg: float,
        roll_deg: float = 0.0,
        pitch_deg: float = 0.0,
        cx: float | None = None,
        cy: float | None = None,
    ) -> Pinhole:
        """Square-pixel pinhole from angles in degrees (for people; the API is in radians).

        Parameters
        ----------
        width, height : int
            Image size in pixels.
        vfov_deg : float
            Vertical field of view in degrees, in ``(0, 180)``.
        roll_deg, pitch_deg : float, optional
            Degrees.
        cx, cy : float, optional
            Principal point in pixels; default the image centre.
        """
        v = check_angle("vfov_deg", vfov_deg, 0.0, 180.0, unit_hint=False)
        if not 0.0 < v < 180.0:
            raise InvalidInputError(f"vfov_deg must lie in (0, 180) degrees; got {v:g}")
        r = check_finite("roll_deg", roll_deg)
        p = check_finite("pitch_deg", pitch_deg)
        return cls.from_fov(
            width,
            height,
            math.radians(v),
            roll=math.radians(r),
            pitch=math.radians(p),
            cx=cx,
            cy=cy,
        )

    @property
    def vfov(self) -> float:
        """Vertical field of view ``2·atan(H / (2 fy))`` in radians (centred formula)."""
        return 2.0 * math.atan(self.height / (2.0 * self.fy))

    @property
    def intrinsic_matrix(self) -> NDArray[np.float64]:
        """``K``, shape (3, 3), in pfields pixel coordinates (centres at ``+0.5``)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def _project_c(self, sx: Array, sy: Array, sz: Array) -> tuple[Array, Array, BoolArray]:
        inv = 1.0 / sz
        return self.fx * sx * inv + self.cx, self.fy * sy * inv + self.cy, sz > 0

    def _unproject_c(self, x: Array, y: Array) -> tuple[Array, Array, Array, BoolArray]:
        xn = (x - self.cx) * (1.0 / self.fx)
        yn = (y - self.cy) * (1.0 / self.fy)
        inv = 1.0 / np.sqrt(xn * xn + yn * yn + 1.0)
        return xn * inv, yn * inv, inv, np.ones(x.shape, dtype=bool)

    def _differential_c(
        self, sx: Array, sy: Array, sz: Array, tx: Array, ty: Array, tz: Array
    ) -> tuple[Array, Array]:
        inv = 1.0 / (sz * sz)
        return self.fx * (tx * sz - sx * tz) * inv, self.fy * (ty * sz - sy * tz) * inv
