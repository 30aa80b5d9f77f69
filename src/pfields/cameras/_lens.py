"""What the lens models share: the flips and turns, radial symmetry, stable small-angle forms.

A **lens model** ([`LensCamera`][pfields.cameras._lens.LensCamera]) keeps its model under every
flip, quarter turn and (with square pixels) in-plane rotation of the image: a flip or turn
of the image is an orthogonal map ``Q`` of the normalised image plane, and a model whose
distortion has a preferred direction (tangential and thin-prism terms) turns those
parameters with ``Q`` (``_turned``).

A **radial model** ([`RadialLens`][pfields.cameras._lens.RadialLens]) images a unit ray
``s = (sin θ · e, cos θ)`` (``e`` the unit azimuth) at ``m = ρ(θ) · e`` in normalised
coordinates. It describes itself by three kernels in ``g = ρ(θ) / sin θ`` (so that
``m = g · (sx, sy)``, smooth through the optical axis):

- ``_scale(s, c)`` → ``g`` and the validity of the ray with ``sin θ = s``, ``cos θ = c``;
- ``_slope(s, c)`` → ``g`` and ``h = g'(θ) / sin θ`` (smooth too), the derivative;
- ``_lift(r)`` → ``cos θ``, ``g``, ``h`` and validity of the ray imaged at radius ``r``.

From them the base class builds the projection, the unprojection, the analytic
differential ``dm = g (tx, ty) − h tz (sx, sy)`` along a tangent ``t ⊥ s``, and a whole-grid
field (``_fill_grid``): with ``d = a·s`` and ``λ = d + h (az − d cos θ) / g`` the up vector is
``u ∝ (fx (g ax − λ mx), fy (g ay − λ my))`` — the pinhole's closed form is the case
``g = 1/cos θ``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..conventions import ZENITH_TOLERANCE
from ._base import Array, BoolArray, FloatArray
from ._intrinsic import IntrinsicCamera
from .rotation import wrap_angle

__all__ = [
    "LensCamera",
    "RadialLens",
    "near_zenith",
    "ratio",
    "series",
    "sin_cos",
    "sin_minus_x_cos",
    "vectors",
    "x_over_sin",
]

#: Pixels per block of the grid field (bounds temporary memory, keeps the work in cache).
_BLOCK = 1 << 14
#: Within this angle (radians) of the zenith the grid field takes the cross-product latitude.
_NEAR_ZENITH = 1e-3
#: Below this angle the small-angle series replace the direct formulas (radians).
_SERIES_BELOW = 0.1
#: Taylor coefficients of ``(sin x − x cos x) / sin³ x`` in ``x²`` (through ``x¹²``).
_SIN_MINUS_X_COS = (1 / 3, 2 / 15, 2 / 63, 4 / 675, 2 / 2079, 2764 / 19348875, 4 / 200475)
#: Flips and the counter-clockwise quarter turn as maps of the normalised image plane.
HFLIP = np.array([[-1.0, 0.0], [0.0, 1.0]])
VFLIP = np.array([[1.0, 0.0], [0.0, -1.0]])
QUARTER_TURN = np.array([[0.0, 1.0], [-1.0, 0.0]])


def series(x2: Array, coefficients: tuple[float, ...]) -> Array:
    """``Σ c_k x2^k`` (Horner)."""
    out = np.full_like(x2, coefficients[-1])
    for c in coefficients[-2::-1]:
        out *= x2
        out += c
    return out


def vectors(*arrays: Array) -> tuple[tuple[int, ...], tuple[Array, ...]]:
    """The common shape of the kernels' inputs, and the inputs as arrays of at least 1-d.

    NumPy returns scalars from 0-d arrays; the kernels index their arrays with masks.
    """
    shape = np.broadcast_shapes(*(np.shape(a) for a in arrays))
    return shape, tuple(np.atleast_1d(np.broadcast_to(a, shape)) for a in arrays)


def ratio(num: Array, den: Array, limit: Array | float) -> Array:
    """``num / den``, and ``limit`` where ``den == 0`` (a removable 0/0)."""
    out = np.empty(np.broadcast(num, den).shape)
    out[...] = limit
    np.divide(num, den, out=out, where=den != 0)
    return out


def x_over_sin(x: Array, s: Array) -> Array:
    """``x / sin x`` for ``x ∈ [0, π)`` given ``s = sin x`` (1 at 0)."""
    return ratio(x, s, 1.0)


def sin_minus_x_cos(x: Array, s: Array, c: Array) -> Array:
    """``(sin x − x cos x) / sin³ x`` given ``s = sin x``, ``c = cos x`` (1/3 at 0).

    The direct formula cancels for small ``x``; there the Taylor series (error < 1e-17).
    """
    with np.errstate(all="ignore"):
        out = (s - x * c) / (s * s * s)
    small = x < _SERIES_BELOW
    if small.any():
        out[small] = series(x[small] ** 2, _SIN_MINUS_X_COS)
    return out


def sin_cos(x: Array) -> tuple[Array, Array]:
    """``sin x`` and ``cos x`` from one tangent of the half angle (``|x| < π``)."""
    t = np.tan(0.5 * x)
    t2 = t * t
    inv = 1.0 / (1.0 + t2)
    return 2.0 * t * inv, (1.0 - t2) * inv


def _grid_rays(
    mx: Array, my: Array, inv: Array, c: Array
) -> Callable[[BoolArray], tuple[Array, Array, Array]]:
    """The rays ``(m/g, cos θ)`` of the masked pixels of a block of rows."""

    def rays(mask: BoolArray) -> tuple[Array, Array, Array]:
        k = inv[mask]
        xs = np.broadcast_to(mx, c.shape)[mask] * k
        ys = np.broadcast_to(my[:, None], c.shape)[mask] * k
        return xs, ys, c[mask]

    return rays


def near_zenith(
    d: Array,
    latitude: FloatArray,
    valid: BoolArray,
    a: tuple[float, float, float],
    rays: Callable[[BoolArray], tuple[Array, Array, Array]],
) -> None:
    """Within ``_NEAR_ZENITH`` of the zenith or nadir: the precise latitude and the zenith test.

    ``latitude`` holds ``asin d`` (``d = a·s``); there it becomes ``atan2(d, ‖s × a‖)``,
    the pointwise route's form, and pixels with ``‖s × a‖ ≤ ZENITH_TOLERANCE`` become
    invalid. ``rays(mask)`` gives the rays of the masked pixels.
    """
    near = ~(d * d < 1.0 - _NEAR_ZENITH**2)
    if not near.any():
        return
    ax, ay, az = a
    rx, ry, rz = rays(near)
    sine = np.sqrt((ry * az - rz * ay) ** 2 + (rz * ax - rx * az) ** 2 + (rx * ay - ry * ax) ** 2)
    latitude[near] = np.arctan2(d[near], sine)
    valid[near] &= sine > ZENITH_TOLERANCE


class LensCamera(IntrinsicCamera):
    """Base of the lens models: flips, quarter turns and rotations keep the model.

    A flip or turn of the image is an orthogonal map ``Q`` of the normalised plane
    (``m' = Q m``); ``_turned(Q)`` gives the model's own parameters of the transformed
    camera (none change for a radially symmetric model). In-plane rotations keep the model
    when ``fx == fy``.
    """

    mirror_symmetric = True
    quarter_turn_symmetric = True

    def _turned(self, q: Array) -> dict[str, float]:
        """The own parameters after the orthogonal map ``q`` (2×2) of the normalised plane."""
        return {}

    @property
    def max_angle(self) -> float:
        """Largest angle (radians) between the optical axis and a ray the model images.

        Rays at this angle or beyond are invalid (the fold, where the image radius stops
        growing with the angle, or the model's own limit).
        """
        return 0.5 * type(self).max_vfov(self._own())

    @property
    def _edge_radius(self) -> float:
        """Normalised image radius of the model's limit (inf when rays reach infinity)."""
        return math.inf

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
    ) -> LensCamera:
        """``from_fov``, narrowed so that the image stays inside the model's limit.

        A lens is not used beyond the fold of its model (or, for the FOV model, near the
        image of the backward axis): when a corner of the image lies beyond 0.9 of that
        radius, both focal lengths grow until it does not (the drawn ``vfov`` then
        shrinks). The field is singular at the fold, where no resampling bound holds.
        """
        camera = cls.from_fov(
            width, height, vfov, roll=roll, pitch=pitch, cx=cx, cy=cy, **parameters
        )
        top = 0.9 * camera._edge_radius
        corner = max(
            math.hypot((x - camera.cx) / camera.fx, (y - camera.cy) / camera.fy)
            for x in (0.0, float(width))
            for y in (0.0, float(height))
        )
        if not corner > top:
            return camera
        k = corner / top
        return camera.replace(fx=camera.fx * k, fy=camera.fy * k)

    def _own(self) -> dict[str, float]:
        return {p.name: float(getattr(self, p.name)) for p in self.parameters}

    def _hflip(self) -> IntrinsicCamera | None:
        out = super()._hflip()
        return None if out is None else out.replace(**self._turned(HFLIP))

    def _vflip(self) -> IntrinsicCamera | None:
        out = super()._vflip()
        return None if out is None else out.replace(**self._turned(VFLIP))

    def _rot90(self) -> IntrinsicCamera | None:
        out = super()._rot90()
        return None if out is None else out.replace(**self._turned(QUARTER_TURN))

    def _rotate(self, angle: float, matrix: Array) -> IntrinsicCamera | None:
        if self.fx != self.fy:
            return None
        cx, cy = matrix[:2, :2] @ np.array([self.cx, self.cy]) + matrix[:2, 2]
        return self.replace(
            cx=float(cx),
            cy=float(cy),
            roll=wrap_angle(self.roll + angle),
            **self._turned(matrix[:2, :2]),
        )


class RadialLens(LensCamera):
    """Base of the radially symmetric models: ``m = g(θ) · (sx, sy)`` for a unit ray.

    Subclasses implement ``_scale``, ``_slope`` and ``_lift`` (module docstring) and
    ``max_vfov``.
    """

    def _scale(self, s: Array, c: Array) -> tuple[Array, BoolArray]:
        """``g`` of the unit rays with ``sin θ = s ≥ 0``, ``cos θ = c``, and their validity."""
        raise NotImplementedError

    def _slope(self, s: Array, c: Array) -> tuple[Array, Array]:
        """``g`` and ``h = g'(θ)/sin θ`` of valid unit rays."""
        raise NotImplementedError

    def _lift(self, r: Array) -> tuple[Array, Array, Array, BoolArray]:
        """``cos θ``, ``g``, ``h`` and validity of the rays imaged at normalised radius ``r``."""
        raise NotImplementedError

    @property
    def _edge_radius(self) -> float:
        """``ρ`` just before ``max_angle`` (inf when the image radius grows without bound)."""
        top = self.max_angle * (1.0 - 1e-9)
        s, c = np.array([math.sin(top)]), np.array([math.cos(top)])
        with np.errstate(all="ignore"):
            g, valid = self._scale(s, c)
        rho = float(g[0] * s[0])
        return rho if bool(valid[0]) and math.isfinite(rho) and rho < 1e6 else math.inf

    # -- kernels ---------------------------------------------------------------------------

    def _project_c(self, sx: Array, sy: Array, sz: Array) -> tuple[Array, Array, BoolArray]:
        shape, (sx, sy, sz) = vectors(sx, sy, sz)
        norm = np.sqrt(sx * sx + sy * sy + sz * sz)
        inv = 1.0 / norm
        g, valid = self._scale(np.hypot(sx, sy) * inv, sz * inv)
        k = g * inv
        x, y = self.fx * k * sx + self.cx, self.fy * k * sy + self.cy
        return x.reshape(shape), y.reshape(shape), (valid & (norm > 0)).reshape(shape)

    def _unproject_c(self, x: Array, y: Array) -> tuple[Array, Array, Array, BoolArray]:
        shape, (x, y) = vectors(x, y)
        mx = (x - self.cx) * (1.0 / self.fx)
        my = (y - self.cy) * (1.0 / self.fy)
        c, g, _, valid = self._lift(np.hypot(mx, my))
        inv = 1.0 / g
        rx, ry = (mx * inv).reshape(shape), (my * inv).reshape(shape)
        return rx, ry, c.reshape(shape), valid.reshape(shape)

    def _differential_c(
        self, x: Array, y: Array, sx: Array, sy: Array, sz: Array, tx: Array, ty: Array, tz: Array
    ) -> tuple[Array, Array]:
        shape, (sx, sy, sz, tx, ty, tz) = vectors(sx, sy, sz, tx, ty, tz)
        g, h = self._slope(np.hypot(sx, sy), sz)
        k = h * tz
        dx, dy = self.fx * (g * tx - k * sx), self.fy * (g * ty - k * sy)
        return dx.reshape(shape), dy.reshape(shape)

    def _fill_grid(self, up: FloatArray, latitude: FloatArray, valid: BoolArray) -> bool:
        """The field of every pixel from ``_lift`` and the radial closed form.

        Per pixel: the lift ``(cos θ, g, h)`` of ``r = |m|``, the ray ``(m/g, cos θ)``,
        ``d = a·s``, the latitude ``asin d`` and the up vector
        ``(fx (g ax − λ mx), fy (g ay − λ my))`` with ``λ = d + h (az − d cos θ)/g``, in
        float64, stored in the outputs' dtype. Within 1e-3 rad of the zenith or nadir the
        latitude is ``atan2(d, ‖s × a‖)`` instead (the precise form there), as on the
        pointwise route.
        """
        h_, w = self.height, self.width
        ax, ay, az = (float(v) for v in self.up_direction)
        mx = (np.arange(w, dtype=np.float64) + 0.5 - self.cx) / self.fx
        my = (np.arange(h_, dtype=np.float64) + 0.5 - self.cy) / self.fy
        mx2, my2 = mx * mx, (my * my)[:, None]
        axmx, aymy = ax * mx, (ay * my)[:, None]
        fmx, fmy = self.fx * mx, (self.fy * my)[:, None]
        fxax, fyay = self.fx * ax, self.fy * ay
        rows = max(1, _BLOCK // w)
        with np.errstate(all="ignore"):
            for i0 in range(0, h_, rows):
                i1 = min(h_, i0 + rows)
                r = np.sqrt(mx2 + my2[i0:i1])
                c, g, hh, ok = self._lift(r)
                inv = 1.0 / g
                d = (axmx + aymy[i0:i1]) * inv
                d += az * c
                lat = latitude[i0:i1]
                np.arcsin(d, out=lat)
                lam = az - d * c
                lam *= hh
                lam *= inv
                lam += d
                ux = fxax * g
                ux -= lam * fmx
                uy = fyay * g
                uy -= lam * fmy[i0:i1]
                norm = ux * ux
                norm += uy * uy
                np.sqrt(norm, out=norm)
                ok &= (norm > 0) & (norm < np.inf)
                np.divide(ux, norm, out=up[i0:i1, :, 0])
                np.divide(uy, norm, out=up[i0:i1, :, 1])
                near_zenith(d, lat, ok, (ax, ay, az), _grid_rays(mx, my[i0:i1], inv, c))
                valid[i0:i1] = ok
        invalid = ~valid
        if invalid.any():
            up[invalid] = np.nan
            latitude[invalid] = np.nan
        return True
