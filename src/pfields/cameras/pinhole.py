"""The pinhole camera with a (possibly shifted) principal point."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._backend import namespace, requires_grad, to_numpy
from ._base import Array, BoolArray, FloatArray, override
from ._intrinsic import IntrinsicCamera
from ._projective import fill_projective
from .rotation import wrap_angle

__all__ = ["Pinhole"]


@dataclasses.dataclass(frozen=True)
class Pinhole(IntrinsicCamera):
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
        Orientation to gravity in radians (see [`pfields.conventions`][pfields.conventions]).

    Notes
    -----
    Valid rays are those in front of the camera (``sz > 0``); every pixel is valid.
    Flips, quarter turns, crops and resizes keep the model; an in-plane rotation keeps it
    when ``fx == fy``.

    Examples
    --------
    >>> import pfields as pf
    >>> cam = pf.Pinhole.from_degrees(640, 480, vfov_deg=60, pitch_deg=10)
    >>> round(cam.fy, 3)
    415.692
    """

    model = "pinhole"
    mirror_symmetric = True
    quarter_turn_symmetric = True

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
        """π: a pinhole sees less than a half-space."""
        return math.pi

    @override
    @classmethod
    def _focal_for_vfov(cls, height: int, vfov: float, parameters: dict[str, float]) -> float:
        return height / (2.0 * math.tan(vfov / 2.0))

    @property
    def vfov(self) -> float:
        """Vertical field of view ``2·atan(H / (2 fy))`` in radians (centred formula)."""
        return 2.0 * math.atan(self.height / (2.0 * self.fy))

    @property
    def intrinsic_matrix(self) -> NDArray[np.float64]:
        """``K``, shape (3, 3), in pfields pixel coordinates (centres at ``+0.5``)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    # -- kernels -------------------------------------------------------------------------------

    @override
    def _project_c(self, sx: Array, sy: Array, sz: Array) -> tuple[Array, Array, BoolArray]:
        xp = namespace(sx, sy, sz)
        valid = sz > 0
        inv = 1.0 / xp.where(valid, sz, 1.0)
        return self.fx * sx * inv + self.cx, self.fy * sy * inv + self.cy, valid

    @override
    def _unproject_c(self, x: Array, y: Array) -> tuple[Array, Array, Array, BoolArray]:
        xp = namespace(x, y)
        xn = (x - self.cx) * (1.0 / self.fx)
        yn = (y - self.cy) * (1.0 / self.fy)
        inv = 1.0 / xp.sqrt(xn * xn + yn * yn + 1.0)
        return xn * inv, yn * inv, inv, xp.ones_like(inv, dtype=xp.bool)

    @override
    def _differential_c(
        self, x: Array, y: Array, sx: Array, sy: Array, sz: Array, tx: Array, ty: Array, tz: Array
    ) -> tuple[Array, Array]:
        inv = 1.0 / (sz * sz)
        return self.fx * (tx * sz - sx * tz) * inv, self.fy * (ty * sz - sy * tz) * inv

    # -- hooks and fast paths ------------------------------------------------------------------

    @override
    def _rotate(self, angle: float, matrix: Array) -> Pinhole | None:
        # A batch keeps the model only when every camera has square pixels. The rule holds
        # at fx == fy only, so its derivative in fx or fy is not the rotation's: focal
        # lengths that record gradients take the Warped route (exact derivatives).
        if requires_grad(self.fx) or requires_grad(self.fy):
            return None
        if not bool(np.all(to_numpy(self.fx) == to_numpy(self.fy))):
            return None
        cx = matrix[0, 0] * self.cx + matrix[0, 1] * self.cy + matrix[0, 2]
        cy = matrix[1, 0] * self.cx + matrix[1, 1] * self.cy + matrix[1, 2]
        return self.replace(cx=cx, cy=cy, roll=wrap_angle(self.roll + angle))

    @override
    def _horizon_line(self) -> NDArray[np.float64]:
        # The horizon is the image of the plane a·r = 0: l = K⁻ᵀ a.
        ax, ay, az = self.up_direction
        return np.array(
            [ax / self.fx, ay / self.fy, az - self.cx * ax / self.fx - self.cy * ay / self.fy]
        )

    @override
    def _world_directions(
        self, rotation: Array, i0: int, i1: int
    ) -> tuple[Array, Array, Array, BoolArray | None]:
        # A pinhole ray is (xn, yn, 1) up to scale, so d = Rᵀ r is a per-column plus a
        # per-row term: one broadcast add per component.
        xn = ((np.arange(self.width) + 0.5) - self.cx) / self.fx
        yn = ((np.arange(i0, i1) + 0.5) - self.cy) / self.fy
        comps = tuple(
            np.add.outer(rotation[1, k] * yn + rotation[2, k], rotation[0, k] * xn)
            for k in range(3)
        )
        return comps[0], comps[1], comps[2], None

    @override
    def _ray_matrix(self) -> NDArray[np.float64]:
        # K⁻¹: the ray of pixel (x, y) is ((x − cx)/fx, (y − cy)/fy, 1).
        return np.array(
            [
                [1.0 / self.fx, 0.0, -self.cx / self.fx],
                [0.0, 1.0 / self.fy, -self.cy / self.fy],
                [0.0, 0.0, 1.0],
            ]
        )

    @override
    def _fill_grid(
        self, up: FloatArray, latitude: FloatArray, valid: BoolArray
    ) -> NDArray[np.intp] | None:
        """Separable closed form of the pinhole field, written into preallocated outputs.

        With ``xn = (x − cx)/fx``, ``yn = (y − cy)/fy``, ``u ∝ (fx (ax − xn az),
        fy (ay − yn az))`` — toward the vertical vanishing point ``K a`` — and
        ``φ = atan2(q·a, ‖q × a‖)`` with ``q = (xn, yn, 1)``. The ``x`` and ``y`` parts are
        per column and per row; only their combination is per pixel, in the output dtype
        (``pfields.cameras._projective``: the up vector is exact to the dtype's rounding,
        the latitude within ε times the condition of ``K⁻¹`` on the image). The (at most
        four) pixels around the vertical
        vanishing point are left to the generic kernel, which decides their validity.
        """
        return fill_projective(self._ray_matrix(), self.up_direction, up, latitude, valid)
