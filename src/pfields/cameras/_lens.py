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

import abc
import functools
import math
from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from .._backend import fill_invalid, namespace
from ..conventions import ZENITH_TOLERANCE
from ._base import Array, BoolArray, FloatArray, override
from ._grid import NO_PIXELS, row_blocks, working_dtype
from ._intrinsic import IntrinsicCamera
from ._lift_table import LIFT_NODES, from_table, table_for
from ._math import norm2
from .rotation import wrap_angle

__all__ = ["LensCamera", "RadialLens", "SharedLift", "near_zenith", "vectors"]

#: Within this angle (radians) of the zenith the grid field takes the cross-product latitude.
_NEAR_ZENITH = 1e-3
#: float32 grid path: pixels within this angle (rad) of the zenith or nadir, and those
#: within this relative distance of the model's limit radius, are computed in float64.
_F32_POLE = 0.2
_F32_EDGE = 0.01
#: ... and beyond the limit radius within this relative distance (where float32's ``r²``
#: might decide validity otherwise than float64's).
_F32_OUTSIDE = 1e-4
#: ... and at normalised radii beyond this (rays near the backward axis of lenses with no
#: limit, images far off the principal point): there the float32 lift's terms lose more
#: than the 1e-5 rad bound (up to 0.02 rad at r ~ 1e6, tests/test_limits.py's corners).
#: Realistic lenses image r < 10.
_F32_MAX_RADIUS = 32.0
#: ... and those pixels are computed in pieces of this many (one piece at most sizes).
_LEFT_BLOCK = 1 << 16
#: Flips and the counter-clockwise quarter turn as maps of the normalised image plane.
HFLIP = np.array([[-1.0, 0.0], [0.0, 1.0]])
VFLIP = np.array([[1.0, 0.0], [0.0, -1.0]])
QUARTER_TURN = np.array([[0.0, 1.0], [-1.0, 0.0]])


def vectors(*arrays: Array) -> tuple[tuple[int, ...], tuple[Array, ...]]:
    """The common shape of NumPy inputs, and the inputs as arrays of at least 1-d.

    NumPy returns scalars from 0-d arrays; the NumPy fast paths index arrays with masks.
    Arrays of one shape (the common case) come back as they are.
    """
    first = arrays[0]
    if type(first) is np.ndarray and first.ndim:
        shape = first.shape
        if all(type(a) is np.ndarray and a.shape == shape for a in arrays):
            return shape, arrays
    shape = np.broadcast_shapes(*(np.shape(a) for a in arrays))
    return shape, tuple(np.atleast_1d(np.broadcast_to(a, shape)) for a in arrays)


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

    @functools.cached_property
    def max_angle(self) -> float:
        """Largest angle (radians) between the optical axis and a ray the model images.

        Rays at this angle or beyond are invalid (the fold, where the image radius stops
        growing with the angle, or the model's own limit). Computed once per camera.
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

    @override
    def _hflip(self) -> IntrinsicCamera | None:
        out = super()._hflip()
        return None if out is None else out.replace(**self._turned(HFLIP))

    @override
    def _vflip(self) -> IntrinsicCamera | None:
        out = super()._vflip()
        return None if out is None else out.replace(**self._turned(VFLIP))

    @override
    def _rot90(self) -> IntrinsicCamera | None:
        out = super()._rot90()
        return None if out is None else out.replace(**self._turned(QUARTER_TURN))

    @override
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

    #: The float32 grid path computes the pixels of rays beyond this angle (radians) in
    #: float64 (a model whose float32 field degrades toward its limit sets it).
    _f32_max_angle: ClassVar[float] = math.inf
    #: ``_lift`` is a closed form that keeps float32 accurate (to a few ε₃₂) up to
    #: ``_f32_radius``: the float32 grid path runs it in float32 instead of a table.
    _f32_closed_form: ClassVar[bool] = False

    def _scale(self, s: Array, c: Array) -> tuple[Array, BoolArray]:
        """``g`` of the unit rays with ``sin θ = s ≥ 0``, ``cos θ = c``, and their validity."""
        raise NotImplementedError

    def _slope(self, s: Array, c: Array) -> tuple[Array, Array]:
        """``g`` and ``h = g'(θ)/sin θ`` of valid unit rays."""
        raise NotImplementedError

    def _lift(self, r: Array) -> tuple[Array, Array, Array, BoolArray]:
        """``cos θ``, ``g``, ``h`` and validity of the rays imaged at normalised radius ``r``."""
        raise NotImplementedError

    def _grid_lift(self, r2: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``cos θ``, ``g`` and ``h`` at squared radii ``r2`` (NumPy, any float dtype).

        The float32 grid path's lift of a closed-form model (``_f32_closed_form``): the
        values of ``_lift(√r2)`` where it is valid (elsewhere anything; the grid path
        decides validity by radius). A model whose lift is a function of ``r²`` overrides
        it with the same formulas in place on NumPy (no square root and square, no guards,
        fewer temporaries).
        """
        c, g, h, _ = self._lift(np.sqrt(r2))
        return c, g, h

    def _lift_ray(self, r: Array) -> tuple[Array, Array, BoolArray]:
        """``cos θ``, ``g`` and validity at radius ``r``: the lift without ``h``.

        A model whose ``h`` is costly overrides it (the unprojection needs no ``h``).
        """
        c, g, _, valid = self._lift(r)
        return c, g, valid

    @override
    @functools.cached_property
    def _edge_radius(self) -> float:
        """``ρ`` just before ``max_angle`` (inf when the image radius grows without bound).

        Computed once per camera (the grid path asks for it on every field).
        """
        top = self.max_angle * (1.0 - 1e-9)
        s, c = np.array([math.sin(top)]), np.array([math.cos(top)])
        with np.errstate(all="ignore"):
            g, valid = self._scale(s, c)
        rho = float(g[0] * s[0])
        return rho if bool(valid[0]) and math.isfinite(rho) and rho < 1e6 else math.inf

    # -- kernels ---------------------------------------------------------------------------

    @override
    def _project_c(self, sx: Array, sy: Array, sz: Array) -> tuple[Array, Array, BoolArray]:
        xp = namespace(sx, sy, sz)
        planar = norm2(sx, sy)
        norm = xp.sqrt(planar * planar + sz * sz)
        positive = norm > 0
        inv = 1.0 / xp.where(positive, norm, 1.0)
        g, valid = self._scale(planar * inv, xp.where(positive, sz * inv, 1.0))
        k = g * inv
        return self.fx * k * sx + self.cx, self.fy * k * sy + self.cy, valid & positive

    @override
    def _unproject_c(self, x: Array, y: Array) -> tuple[Array, Array, Array, BoolArray]:
        xp = namespace(x, y)
        mx = (x - self.cx) * (1.0 / self.fx)
        my = (y - self.cy) * (1.0 / self.fy)
        c, g, valid = self._lift_ray(norm2(mx, my))
        inv = 1.0 / xp.where(valid, g, 1.0)
        return mx * inv, my * inv, c, valid

    @override
    def _differential_c(
        self, x: Array, y: Array, sx: Array, sy: Array, sz: Array, tx: Array, ty: Array, tz: Array
    ) -> tuple[Array, Array]:
        g, h = self._slope(norm2(sx, sy), sz)
        k = h * tz
        return self.fx * (g * tx - k * sx), self.fy * (g * ty - k * sy)

    @functools.cached_property
    def _f32_radius(self) -> float:
        """Largest radius the float32 grid path computes itself (inf: every pixel).

        ``1 − _F32_EDGE`` of the limit radius, at most ``_F32_MAX_RADIUS`` and at most the
        image radius of rays at ``_f32_max_angle``.
        """
        out = min((1.0 - _F32_EDGE) * self._edge_radius, _F32_MAX_RADIUS)
        angle = self._f32_max_angle
        if angle < self.max_angle:
            s, c = np.array([math.sin(angle)]), np.array([math.cos(angle)])
            g, _ = self._scale(s, c)
            out = min(out, float(g[0] * s[0]))
        return out

    @override
    def _fill_grid(
        self, up: FloatArray, latitude: FloatArray, valid: BoolArray
    ) -> NDArray[np.intp] | None:
        """The field of every pixel from the lift and the radial closed form.

        Per pixel: ``r² = |m|²`` from a per-column and a per-row term, the lift
        ``(cos θ, g, h)`` of ``r``, ``d = a·s = (a_xy·m)/g + az cos θ``, the latitude
        ``asin d`` and the up vector ``(fx (g ax − λ mx), fy (g ay − λ my))`` with
        ``λ = d + h (az − d cos θ)/g`` (``_radial_field``).

        float64: computed in float64 by ``_radial_field``. float32 (pixel aspect ≤
        ``MAX_ASPECT``): computed in float32 with the model's closed-form lift run in
        float32 (``_f32_closed_form``) or the lift's table (``_lift_table``: linear in
        ``r²``, within its ``_LIFT_ERROR`` of the float64 lift), every term a few ε of float32
        relative to its size; recomputed in float64 by ``_radial_field`` are
        the pixels within ``_F32_POLE`` rad of the zenith or nadir (``asin`` amplifies the
        error of ``d`` by ``1/cos φ``, and the up vector's terms cancel there; looked for
        only in the rows ``_rows_near_poles`` gives) and those
        with ``r`` from ``_f32_radius`` (``1 − _F32_EDGE`` of the model's limit
        ``_edge_radius``, where the lift is ill-conditioned at a fold; for the FOV model
        rays beyond ``_f32_max_angle``; or where the table is not trusted) to
        ``1 + _F32_OUTSIDE`` of the limit (only float64 decides validity there; beyond it
        every pixel is invalid). The float32 field is then within 1e-5 rad of the float64
        one and has the same validity (``tests/cameras/test_grid.py`` checks it over
        random lenses, the zenith and the limit in view). A table model's first float32
        field of a new camera's image of fewer than ``_lift_table._TABLE_PIXELS`` pixels is the
        float64 one rounded (``table_for``: the table would cost more than the field).
        """
        h_, w = self.height, self.width
        mx = (np.arange(w, dtype=np.float64) + 0.5 - self.cx) / self.fx
        my = (np.arange(h_, dtype=np.float64) + 0.5 - self.cy) / self.fy
        ax, ay, az = (float(v) for v in self.up_direction)
        a = (ax, ay, az)
        with np.errstate(all="ignore"):
            single = working_dtype(up.dtype, self.fx, self.fy) == np.float32
            if not (single and self._fill_float32(mx, my, a, up, latitude, valid)):
                for i0, i1 in row_blocks(h_, w):
                    ux, uy, lat, ok = self._radial_field(mx[None, :], my[i0:i1, None], a)
                    up[i0:i1, :, 0] = ux
                    up[i0:i1, :, 1] = uy
                    latitude[i0:i1] = lat
                    valid[i0:i1] = ok
        fill_invalid(up, latitude, valid)
        return NO_PIXELS

    def _radial_field(
        self, mx: Array, my: Array, a: tuple[float, float, float]
    ) -> tuple[Array, Array, Array, BoolArray]:
        """Unit up vector, latitude and validity at normalised points (float64).

        ``mx`` and ``my`` broadcast (a row and a column of a block, or flat points); ``a``
        is the up direction (``up_direction``, taken once per field).
        Within 1e-3 rad of the zenith or nadir the latitude is ``atan2(d, ‖s × a‖)``
        instead (the precise form there), as on the pointwise route.
        """
        ax, ay, az = a
        c, g, hh, ok = self._lift(np.sqrt(mx * mx + my * my))
        inv = 1.0 / g
        d = (ax * mx + ay * my) * inv
        d += az * c
        lat = np.arcsin(d)
        lam = az - d * c
        lam *= hh
        lam *= inv
        lam += d
        ux = (self.fx * ax) * g - lam * (self.fx * mx)
        uy = (self.fy * ay) * g - lam * (self.fy * my)
        norm = np.sqrt(ux * ux + uy * uy)
        ok &= (norm > 0) & (norm < np.inf)
        ux /= norm
        uy /= norm

        def rays(mask: BoolArray) -> tuple[Array, Array, Array]:
            k = inv[mask]
            xs = np.broadcast_to(mx, c.shape)[mask] * k
            ys = np.broadcast_to(my, c.shape)[mask] * k
            return xs, ys, c[mask]

        near_zenith(d, lat, ok, (ax, ay, az), rays)
        return ux, uy, lat, ok

    def _rows_near_poles(self, angle: float, up: tuple[float, float, float]) -> BoolArray:
        """Rows that may hold pixels within ``angle`` (rad) of the zenith or the nadir.

        The rows spanned (with a two-pixel margin) by the image of the circle at ``angle``
        around each pole (``up``: the up direction); every row when a point of a circle or
        a pole is not imaged.
        """
        rows = np.zeros(self.height, dtype=bool)
        a = np.array(up, dtype=np.float64)
        e1 = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(a, e1)
        phi = np.linspace(0.0, 2 * math.pi, 64, endpoint=False)[:, None]
        for p in (a, -a):
            ring = math.cos(angle) * p + math.sin(angle) * (np.cos(phi) * e1 + np.sin(phi) * e2)
            xy, ok = self._project(np.vstack([p, ring]))  # unit rays: the kernel itself
            if not (ok.all() and np.isfinite(xy).all()):
                rows[:] = True
                return rows
            y0 = max(0, math.floor(float(xy[:, 1].min()) - 2.0))
            y1 = min(self.height, math.ceil(float(xy[:, 1].max()) + 2.0))
            rows[y0:y1] = True
        return rows

    def _fill_float32(
        self,
        mx: Array,
        my: Array,
        a: tuple[float, float, float],
        up: FloatArray,
        latitude: FloatArray,
        valid: BoolArray,
    ) -> bool:
        """The float32 grid path (``_fill_grid``; ``a`` the up direction).

        False (nothing written) for a table model's small image whose table is not built
        yet (``table_for``): the float64 path is cheaper then.
        """
        h_, w = self.height, self.width
        dt = np.float32
        ax, ay, az = a

        def col(v: Array) -> FloatArray:
            return v.astype(dt)[None, :]

        def row(v: Array) -> FloatArray:
            return v.astype(dt)[:, None]

        mx2, my2 = col(mx * mx), row(my * my)
        axmx, aymy = col(ax * mx), row(ay * my)
        fmx, fmy = col(self.fx * mx), row(self.fy * my)
        fxax, fyay = self.fx * ax, self.fy * ay
        r2_image = float((mx * mx).max() + (my * my).max())
        top = min(r2_image, self._f32_radius**2)
        table = None
        if not self._f32_closed_form:  # one table for every orientation (the lift has none)
            table = table_for(self.replace(roll=0.0, pitch=0.0), top, h_ * w)
            if table is None:
                return False
        trusted = top if table is None else table[1]
        clamp = float(LIFT_NODES) if r2_image > top else None
        beyond = ((1.0 + _F32_OUTSIDE) * self._edge_radius) ** 2
        row_r2 = my * my + (mx * mx).max()
        cos_pole = math.cos(_F32_POLE)
        pole_rows = self._rows_near_poles(1.5 * _F32_POLE, a)
        flat_up = up.reshape(-1, 2)
        flat_latitude, flat_valid = latitude.reshape(-1), valid.reshape(-1)
        left: list[NDArray[np.intp]] = []
        for i0, i1 in row_blocks(h_, w):
            r2 = mx2 + my2[i0:i1]
            c: FloatArray
            g: FloatArray
            hh: FloatArray
            if table is None:
                c, g, hh = self._grid_lift(r2)
            else:
                c, g, hh = from_table(table, r2, clamp)
            inv = 1.0 / g
            d = axmx + aymy[i0:i1]
            d *= inv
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
            np.divide(ux, norm, out=up[i0:i1, :, 0])
            np.divide(uy, norm, out=up[i0:i1, :, 1])
            ok = valid[i0:i1]
            np.greater(norm, 0, out=ok)
            ok &= norm < np.inf
            if pole_rows[i0:i1].any():
                redo = np.abs(d) >= cos_pole
            else:
                redo = np.zeros(r2.shape, dtype=bool)
            if row_r2[i0:i1].max() >= trusted:  # beyond the trusted range: float64, or invalid
                inside = r2 < trusted
                redo &= inside
                redo |= ~inside & (r2 < beyond)
                ok &= inside
            if redo.any():
                left.append(np.flatnonzero(redo) + i0 * w)
        # the pixels left, together: few calls (the radial inverse's per-call and
        # per-iteration costs are paid once, not once per block)
        pixels = np.concatenate(left) if left else NO_PIXELS
        for j0 in range(0, pixels.size, _LEFT_BLOCK):
            k = pixels[j0 : j0 + _LEFT_BLOCK]
            ii, jj = np.divmod(k, w)
            ux64, uy64, lat64, ok64 = self._radial_field(mx[jj], my[ii], a)
            flat_up[k, 0] = ux64
            flat_up[k, 1] = uy64
            flat_latitude[k] = lat64
            flat_valid[k] = ok64
        return True


class SharedLift(RadialLens):
    """A radial lens whose lift of the ray and full lift share a first stage, ``_lifted``.

    ``_lifted(r)`` gives ``cos θ``, ``g``, the validity and the intermediates ``_lift``
    reuses for ``h``; the unprojection (``_lift_ray``) stops there. (The division, EUCM
    and double sphere models.)
    """

    @abc.abstractmethod
    def _lifted(self, r: Array) -> tuple[Array, Array, BoolArray, Any]:
        """``cos θ``, ``g``, validity at radius ``r``, and what ``_lift`` needs for ``h``."""

    @override
    def _lift_ray(self, r: Array) -> tuple[Array, Array, BoolArray]:
        c, g, valid, _ = self._lifted(r)
        return c, g, valid
